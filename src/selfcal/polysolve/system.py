"""Square systems of quadratic polynomials as coefficient tensors: ``QuadraticSystem`` (n equations in n unknowns,
homogenised so that evaluation and Jacobian are a matrix product), the representation the homotopy tracker of
:mod:`selfcal.polysolve.homotopy` works on.

Equation ``i`` is ``f_i(x) = z^T Q_i z`` with ``z = (z_0, x_1, ..., x_n)`` and ``z_0 = 1`` on the affine chart; points
with ``z_0 = 0`` are the roots at infinity. ``Q`` has shape ``(n, n+1, n+1)`` and is kept symmetric.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["QuadraticSystem", "as_coefficients"]


@dataclass(frozen=True, eq=False)
class QuadraticSystem:
    """``n`` quadratic equations in ``n`` unknowns, ``f_i(x) = z^T Q_i z`` with ``z = (1, x)``.

    Parameters
    ----------
    Q : (n, n+1, n+1) array, real or complex
        Coefficient tensor; it is symmetrised (``(Q + Q^T) / 2`` per equation), which does not change the forms.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.polysolve import QuadraticSystem
    >>> # x^2 - 1 = 0, x * y - 2 = 0
    >>> A = np.array([[[1.0, 0.0], [0.0, 0.0]], [[0.0, 0.5], [0.5, 0.0]]])
    >>> sys = QuadraticSystem.from_affine(A, np.zeros((2, 2)), np.array([-1.0, -2.0]))
    >>> sys(np.array([1.0, 2.0])).tolist()
    [0.0, 0.0]
    """

    Q: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "Q", as_coefficients(self.Q))

    @property
    def n(self) -> int:
        """Number of equations (= unknowns)."""
        return self.Q.shape[0]

    @classmethod
    def from_affine(cls, A, b, c) -> QuadraticSystem:
        """From ``f_i(x) = x^T A_i x + b_i^T x + c_i`` with ``A`` (n, n, n), ``b`` (n, n), ``c`` (n,)."""
        A = np.asarray(A)
        b = np.asarray(b)
        c = np.asarray(c)
        n = c.shape[0] if c.ndim == 1 else -1
        if A.shape != (n, n, n) or b.shape != (n, n) or c.shape != (n,):
            raise InputError(f"need A (n, n, n), b (n, n), c (n,), got {A.shape}, {b.shape}, {c.shape}")
        dtype = np.result_type(A, b, c, np.float64)
        Q = np.zeros((n, n + 1, n + 1), dtype=dtype)
        Q[:, 0, 0] = c
        Q[:, 0, 1:] = 0.5 * b
        Q[:, 1:, 0] = 0.5 * b
        Q[:, 1:, 1:] = A
        return cls(Q)

    def homogeneous(self, z: np.ndarray) -> np.ndarray:
        """``z^T Q_i z`` for homogeneous points ``z`` of shape ``(..., n+1)`` -> ``(..., n)``."""
        z = np.asarray(z)
        return np.einsum("ijk,...j,...k->...i", self.Q, z, z)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Values at affine points ``x`` of shape ``(..., n)`` -> ``(..., n)``."""
        x = np.asarray(x)
        return self.homogeneous(np.concatenate([np.ones(x.shape[:-1] + (1,), dtype=x.dtype), x], axis=-1))

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """Jacobian ``df_i / dx_j`` at affine points ``x`` ``(..., n)`` -> ``(..., n, n)``."""
        x = np.asarray(x)
        z = np.concatenate([np.ones(x.shape[:-1] + (1,), dtype=x.dtype), x], axis=-1)
        return 2.0 * np.einsum("ijk,...k->...ij", self.Q, z)[..., 1:]


def as_coefficients(Q) -> np.ndarray:
    """Validate a coefficient tensor ``(n, n+1, n+1)`` or a batch ``(S, n, n+1, n+1)``; return it symmetrised.

    A ``QuadraticSystem`` or a sequence of them is accepted too. Raises ``InputError`` for a wrong shape or
    non-finite coefficients.
    """
    if isinstance(Q, QuadraticSystem):
        return Q.Q
    if isinstance(Q, (list, tuple)) and Q and all(isinstance(q, QuadraticSystem) for q in Q):
        Q = np.stack([q.Q for q in Q])
    try:
        Q = np.asarray(Q)
        if not np.issubdtype(Q.dtype, np.number):
            raise TypeError(f"dtype {Q.dtype}")
        Q = Q.astype(np.result_type(Q.dtype, np.float64))
    except (TypeError, ValueError) as exc:
        raise InputError(f"the coefficient tensor must be numeric: {exc}") from None
    if (
        Q.ndim not in (3, 4)
        or Q.shape[-1] != Q.shape[-2]
        or Q.shape[-3] != Q.shape[-1] - 1
        or Q.shape[-3] < 1
    ):
        raise InputError(
            f"the coefficient tensor must have shape (n, n+1, n+1) or (S, n, n+1, n+1), got {Q.shape}"
        )
    if not np.all(np.isfinite(Q)):
        raise InputError("the coefficient tensor contains NaN or infinite values")
    return 0.5 * (Q + np.swapaxes(Q, -1, -2))
