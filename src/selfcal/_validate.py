"""Input checks shared by every public function: they raise ``InputError`` with a message naming the argument."""

from __future__ import annotations

import numpy as np

from .errors import InputError

__all__ = [
    "as_points",
    "as_point_pairs",
    "as_matrix",
    "as_matrices",
    "as_rng",
    "as_image_size",
    "check_choice",
]


def as_points(x, name: str = "x", *, min_count: int = 1, dim: int = 2) -> np.ndarray:
    """Return ``x`` as a finite float64 ``(N, dim)`` array, or raise ``InputError``."""
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a numeric array of shape (N, {dim}): {exc}") from None
    if a.ndim != 2 or a.shape[1] != dim:
        raise InputError(f"{name} must have shape (N, {dim}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} contains NaN or infinite values")
    if a.shape[0] < min_count:
        raise InputError(f"{name} has {a.shape[0]} points, at least {min_count} are needed")
    return a


def as_point_pairs(x1, x2, *, min_count: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Validate two matched ``(N, 2)`` pixel arrays of equal length."""
    a = as_points(x1, "x1")
    b = as_points(x2, "x2")
    if a.shape[0] != b.shape[0]:
        raise InputError(f"x1 and x2 must have the same number of points, got {a.shape[0]} and {b.shape[0]}")
    if a.shape[0] < min_count:
        raise InputError(f"{a.shape[0]} point matches given, at least {min_count} are needed")
    return a, b


def as_matrix(M, name: str = "M", shape: tuple[int, ...] = (3, 3)) -> np.ndarray:
    """Return ``M`` as a finite float64 array of the given shape, or raise ``InputError``."""
    try:
        a = np.asarray(M, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a numeric array of shape {shape}: {exc}") from None
    if a.shape != tuple(shape):
        raise InputError(f"{name} must have shape {tuple(shape)}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} contains NaN or infinite values")
    return a


def as_matrices(Ms, name: str, what: str, shape: tuple[int, ...] = (3, 3)) -> list[np.ndarray]:
    """A sequence of matrices (or a single one) as a list of finite float64 arrays of ``shape``; ``what`` names
    them in the error, e.g. ``"fundamental matrices"``."""
    if isinstance(Ms, np.ndarray) and Ms.ndim == len(shape):
        Ms = [Ms]
    try:
        items = list(Ms)
    except TypeError:
        raise InputError(f"{name} must be a sequence of {'x'.join(map(str, shape))} {what}") from None
    return [as_matrix(M, f"{name}[{i}]", shape) for i, M in enumerate(items)]


def check_choice(value, choices, name: str) -> None:
    """Raise ``InputError`` unless ``value`` is one of ``choices``."""
    if value not in choices:
        raise InputError(f"{name} must be one of {choices}, got {value!r}")


def as_rng(rng) -> np.random.Generator:
    """``None`` -> a fixed-seed generator (results are reproducible by default); an int -> its generator."""
    if rng is None:
        return np.random.default_rng(0)
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, (int, np.integer)):
        return np.random.default_rng(int(rng))
    raise InputError(f"rng must be a numpy.random.Generator, an int seed or None, got {type(rng).__name__}")


def as_image_size(image_size, name: str = "image_size") -> tuple[float, float]:
    """``(width, height)`` as two positive finite floats, or raise ``InputError``."""
    try:
        w, h = (float(v) for v in image_size)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be (width, height), got {image_size!r}") from None
    if not (w > 0 and h > 0 and np.isfinite(w) and np.isfinite(h)):
        raise InputError(f"{name} must be positive, got {image_size!r}")
    return w, h
