"""Camera intrinsics: ``Intrinsics`` (fx, fy, cx, cy, skew), the 3x3 ``K``, the Luong–Faugeras parameters
(alpha_u, alpha_v, u0, v0, theta) of eq. (3), and the Kruppa matrix ``K K^T`` of eq. (14) and back."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validate import as_matrix
from .errors import DegenerateError, InputError
from .reasons import Reason

__all__ = ["Intrinsics"]

_EXCHANGE = np.eye(3)[::-1]


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics, ``K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]``, pixels.

    Pixel coordinates follow OpenCV: the centre of the top-left pixel is ``(0, 0)``.

    Examples
    --------
    >>> from selfcal import Intrinsics
    >>> cam = Intrinsics(fx=800.0, fy=780.0, cx=320.0, cy=240.0)
    >>> float(cam.K[0, 0]), float(cam.K[1, 2])
    (800.0, 240.0)
    >>> Intrinsics.from_kruppa(cam.kruppa) == cam
    True
    """

    fx: float
    fy: float
    cx: float
    cy: float
    skew: float = 0.0

    def __post_init__(self):
        for name in ("fx", "fy", "cx", "cy", "skew"):
            v = getattr(self, name)
            try:
                v = float(v)
            except (TypeError, ValueError):
                raise InputError(f"Intrinsics.{name} must be a number, got {v!r}") from None
            if not np.isfinite(v):
                raise InputError(f"Intrinsics.{name} must be finite, got {v}")
            object.__setattr__(self, name, v)
        if self.fx == 0 or self.fy == 0:
            raise InputError(f"Intrinsics focal lengths must be non-zero, got fx={self.fx}, fy={self.fy}")

    # ----------------------------------------------------------------- matrices
    @property
    def K(self) -> np.ndarray:
        """The 3x3 calibration matrix (the paper's ``A``)."""
        return np.array([[self.fx, self.skew, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def K_inv(self) -> np.ndarray:
        """Inverse of ``K``."""
        return np.linalg.inv(self.K)

    @property
    def params(self) -> np.ndarray:
        """Flat parameter vector ``[fx, fy, cx, cy, skew]``."""
        return np.array([self.fx, self.fy, self.cx, self.cy, self.skew])

    @classmethod
    def from_params(cls, p) -> Intrinsics:
        """Inverse of :attr:`params` (4 entries mean zero skew)."""
        p = np.asarray(p, dtype=np.float64).ravel()
        if p.size not in (4, 5):
            raise InputError(f"intrinsic parameter vector must have 4 or 5 entries, got {p.size}")
        return cls(*p)

    @classmethod
    def from_K(cls, K) -> Intrinsics:
        """From a 3x3 upper-triangular calibration matrix, normalised so that ``K[2, 2] == 1``.

        Raises ``InputError`` for a non-finite matrix, a non-upper-triangular one, ``K[2, 2] == 0``, or
        non-positive focal entries (making them positive would change the camera, not its scale).
        """
        K = as_matrix(K, "K")
        scale = np.abs(K).max()
        if scale == 0 or abs(K[2, 2]) <= 1e-12 * scale:
            raise InputError("K[2, 2] must be non-zero")
        K = K / K[2, 2]
        tol = 1e-9 * np.abs(K).max()
        if abs(K[1, 0]) > tol or abs(K[2, 0]) > tol or abs(K[2, 1]) > tol:
            raise InputError(f"K must be upper triangular, got lower entries {K[1, 0]}, {K[2, 0]}, {K[2, 1]}")
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise InputError(f"K must have positive focal entries, got fx={K[0, 0]}, fy={K[1, 1]}")
        return cls(K[0, 0], K[1, 1], K[0, 2], K[1, 2], K[0, 1])

    # -------------------------------------------------- Luong–Faugeras parameters
    @property
    def theta(self) -> float:
        """Angle between the retinal axes, radians (pi/2 for zero skew); eq. (3): ``skew = -alpha_u cot(theta)``."""
        return float(np.arctan2(self.fx, -self.skew))

    @property
    def alpha_u(self) -> float:
        return self.fx

    @property
    def alpha_v(self) -> float:
        """``alpha_v = fy sin(theta)`` since eq. (3) has ``K[1, 1] = alpha_v / sin(theta)``."""
        return float(self.fy * np.sin(self.theta))

    def to_paper(self) -> dict:
        """The paper's parameters ``alpha_u, alpha_v, u0, v0, theta`` (eq. 3)."""
        return {
            "alpha_u": self.alpha_u,
            "alpha_v": self.alpha_v,
            "u0": self.cx,
            "v0": self.cy,
            "theta": self.theta,
        }

    @classmethod
    def from_paper(cls, alpha_u, alpha_v, u0, v0, theta=np.pi / 2) -> Intrinsics:
        """Inverse of :meth:`to_paper`: ``K = [[a_u, -a_u cot(t), u0], [0, a_v / sin(t), v0], [0, 0, 1]]``."""
        if not (0 < theta < np.pi):
            raise InputError(f"theta must lie in (0, pi), got {theta}")
        return cls(alpha_u, alpha_v / np.sin(theta), u0, v0, -alpha_u * np.cos(theta) / np.sin(theta))

    # ------------------------------------------------------------ Kruppa matrix
    @property
    def kruppa(self) -> np.ndarray:
        """``K K^T`` normalised so that its (3, 3) entry is 1 (eq. 14: the dual of the image of the absolute conic)."""
        M = self.K @ self.K.T
        return M / M[2, 2]

    @classmethod
    def from_kruppa(cls, M) -> Intrinsics:
        """Recover ``K`` from the Kruppa matrix ``M ~ K K^T`` by Cholesky (any positive scale of ``M``).

        Raises ``DegenerateError`` (``Reason.IMPLAUSIBLE``) when ``M`` (after fixing its sign by ``M[2, 2]``) is
        not positive definite: such a matrix is not the image of the absolute conic of any real camera.
        """
        M = as_matrix(M, "M")
        if not np.allclose(M, M.T, rtol=1e-8, atol=1e-12 * np.abs(M).max()):
            raise InputError("the Kruppa matrix must be symmetric")
        if M[2, 2] == 0:
            raise DegenerateError(
                "the Kruppa matrix has M[2, 2] = 0: the camera would be at infinity", code=Reason.IMPLAUSIBLE
            )
        M = 0.5 * (M + M.T) / M[2, 2]
        try:
            # M = K K^T with K upper triangular; the exchange matrix P makes P K P lower triangular.
            L = np.linalg.cholesky(_EXCHANGE @ M @ _EXCHANGE)
        except np.linalg.LinAlgError:
            raise DegenerateError(
                f"the Kruppa matrix is not positive definite (eigenvalues {np.linalg.eigvalsh(M)}): "
                "no real camera has it",
                code=Reason.IMPLAUSIBLE,
            ) from None
        return cls.from_K(_EXCHANGE @ L @ _EXCHANGE)

    # ----------------------------------------------------------------- helpers
    def project(self, X_cam: np.ndarray) -> np.ndarray:
        """Pixel positions ``(N, 2)`` of camera-frame points ``(N, 3)``."""
        x = np.asarray(X_cam, dtype=np.float64) @ self.K.T
        return x[:, :2] / x[:, 2:3]

    def normalize(self, x: np.ndarray) -> np.ndarray:
        """Pixels ``(N, 2)`` -> normalised image coordinates ``K^-1 x`` ``(N, 2)``."""
        x = np.asarray(x, dtype=np.float64)
        y = np.hstack([x, np.ones((len(x), 1))]) @ self.K_inv.T
        return y[:, :2] / y[:, 2:3]

    def relative_error(self, other: Intrinsics) -> dict:
        """Relative errors of fx, fy, cx, cy (by ``other``'s value) and absolute skew error, against ``other``."""
        return {
            "fx": abs(self.fx - other.fx) / abs(other.fx),
            "fy": abs(self.fy - other.fy) / abs(other.fy),
            "cx": abs(self.cx - other.cx) / abs(other.cx) if other.cx else abs(self.cx),
            "cy": abs(self.cy - other.cy) / abs(other.cy) if other.cy else abs(self.cy),
            "skew": abs(self.skew - other.skew),
        }

    def to_dict(self) -> dict:
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy, "skew": self.skew}
