"""The exceptions selfcal raises: every failure a user can act on is a ``SelfCalError``."""

from __future__ import annotations

__all__ = ["SelfCalError", "InputError", "DegenerateError"]


class SelfCalError(Exception):
    """Base class of every error selfcal raises on purpose."""


class InputError(SelfCalError, ValueError):
    """The input is malformed: wrong shape, NaN/inf, too few points, mismatched lengths, unreadable file."""


class DegenerateError(SelfCalError):
    """The input is well formed but cannot determine the answer; the message names the degeneracy."""
