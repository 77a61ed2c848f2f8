"""The exceptions selfcal raises: every failure a user can act on is a ``SelfCalError``.

A :class:`DegenerateError` carries, beside its message, a reason code (:class:`selfcal.reasons.Reason`) and the
parameters concerned, so that callers decide on data, not on the words.
"""

from __future__ import annotations

from .reasons import Reason

__all__ = ["SelfCalError", "InputError", "DegenerateError"]


class SelfCalError(Exception):
    """Base class of every error selfcal raises on purpose."""


class InputError(SelfCalError, ValueError):
    """The input is malformed: wrong shape, NaN/inf, too few points, mismatched lengths, unreadable file."""


class DegenerateError(SelfCalError):
    """The input is well formed but cannot determine the answer; the message names the degeneracy.

    Parameters
    ----------
    message : str
        For people: what cannot be determined and why, and what to do where there is something to do.
    code : Reason, default Reason.OTHER
        For code: the kind of degeneracy.
    parameters : tuple of str, default ()
        The parameters left undetermined, where the reason concerns parameters.

    Examples
    --------
    >>> from selfcal.reasons import Reason
    >>> e = DegenerateError("pure translation", code=Reason.PURE_TRANSLATION)
    >>> e.code is Reason.PURE_TRANSLATION, str(e)
    (True, 'pure translation')
    """

    def __init__(self, message: str = "", *, code: Reason = Reason.OTHER, parameters: tuple[str, ...] = ()):
        super().__init__(message)
        if not isinstance(code, Reason):
            raise TypeError(f"code must be a selfcal.reasons.Reason, got {code!r}")
        self.code = code
        self.parameters = tuple(parameters)

    def __reduce__(self):  # keeps code and parameters across pickling (process pools)
        return (_rebuild, (type(self), str(self), self.code, self.parameters))


def _rebuild(cls, message, code, parameters):
    return cls(message, code=code, parameters=parameters)
