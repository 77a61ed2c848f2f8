"""The recursive filter of section 3.3 of Luong & Faugeras (1997): an iterated extended Kalman filter (IEKF)
with state ``a = (alpha_u, alpha_v, u0, v0)`` (zero skew: the paper drops the orthogonality factor), the nine
entries of each ``F`` as the measurement ``x`` with its covariance, and two Kruppa equations ``f(x, a) = 0`` as
the implicit measurement equation. One ``F`` at a time: :meth:`KruppaFilter.update`.

Implicit-measurement IEKF (Faugeras 1993, ch. 5; Zhang & Faugeras 1992): at iterate ``a_i`` linearise
``f(x, a) ~ f(x^, a_i) + f_x (x - x^) + f_a (a - a_i)``, i.e. a linear measurement ``y_i = f_a a + noise`` with
``y_i = f_a a_i - f(x^, a_i)`` and noise covariance ``W = f_x Lambda_F f_x^T``; then
``a_{i+1} = a^- + G (y_i - f_a a^-)``, ``G = P^- f_a^T (W + f_a P^- f_a^T)^-1``, until ``a_i`` settles;
``P = (I - G f_a) P^-``.

The two equations are two components of the proportionality error ``k/|k| - k'/|k'|``: the component dropped
is the one along which ``k/|k| + k'/|k'|`` is largest, since the error is orthogonal to that sum and is then
fixed by the two kept. Everything runs in normalised image coordinates.
"""

from __future__ import annotations

import numpy as np

from .._validate import as_matrix
from ..camera import Intrinsics
from ..errors import InputError
from .equations import kruppa_coefficients, proportionality_error
from .fundamentals import validate_fundamentals
from .models import Model
from .normalization import Normalization, normalization
from .optimize import error_jacobian_F, fundamental_covariance

__all__ = ["KruppaFilter"]

_MODEL = Model(zero_skew=True)


class KruppaFilter:
    """Incremental estimate of ``alpha_u, alpha_v, u0, v0`` from a stream of fundamental matrices.

    Parameters
    ----------
    init : Intrinsics
        Prior mean (the paper initialises from the minimisation over the first displacements).
    covariance : (4, 4) array, optional
        Prior covariance of ``(alpha_u, alpha_v, u0, v0)`` in pixels^2; default a standard deviation of 20 % of
        the focal lengths on every parameter.
    image_size : (width, height), optional
        For the normalisation; otherwise it follows the prior (scale = its mean focal length, no shift).
    max_iterations : int
        IEKF iterations per update (default 10).
    fundamental_std : float
        When :meth:`update` is given no covariance, that of ``vec(F / |F|)`` is taken isotropic with this
        standard deviation (default ``1e-3``).

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal import Intrinsics
    >>> from selfcal.simulate import displacements
    >>> from selfcal.kruppa import KruppaFilter
    >>> kf = KruppaFilter(Intrinsics(700, 900, 240, 250), image_size=(512, 512))
    >>> for s in displacements(np.random.default_rng(1), 8):
    ...     _ = kf.update(s.F)
    >>> round(kf.intrinsics.fx), round(kf.intrinsics.fy)
    (640, 944)
    """

    def __init__(
        self,
        init: Intrinsics,
        covariance=None,
        *,
        image_size=None,
        max_iterations: int = 10,
        fundamental_std: float = 1e-3,
    ):
        if not isinstance(init, Intrinsics):
            raise InputError(f"init must be an Intrinsics, got {type(init).__name__}")
        if not (fundamental_std > 0 and np.isfinite(fundamental_std)):
            raise InputError(f"fundamental_std must be positive, got {fundamental_std}")
        if image_size is None:
            self._norm = Normalization(float(0.5 * (init.fx + init.fy)))
        else:
            self._norm = normalization([], image_size)
        self._a = _MODEL.params(self._norm.to_normalized(Intrinsics(init.fx, init.fy, init.cx, init.cy)))
        D = self._norm.parameter_jacobian(4)
        if covariance is None:
            P = np.diag(np.full(4, (0.2 * 0.5 * (init.fx + init.fy)) ** 2))
        else:
            P = as_matrix(covariance, "covariance", (4, 4))
            if np.any(np.linalg.eigvalsh(0.5 * (P + P.T)) <= 0):
                raise InputError("the prior covariance must be positive definite")
        Di = np.linalg.inv(D)
        self._P = Di @ (0.5 * (P + P.T)) @ Di.T
        self.max_iterations = int(max_iterations)
        self.fundamental_std = float(fundamental_std)
        self.n_updates = 0

    @property
    def intrinsics(self) -> Intrinsics:
        """The current estimate (zero skew)."""
        return self._norm.to_pixels(_MODEL.intrinsics(self._a))

    @property
    def covariance(self) -> np.ndarray:
        """Covariance of ``(alpha_u, alpha_v, u0, v0)``, pixels^2."""
        D = self._norm.parameter_jacobian(4)
        return D @ self._P @ D.T

    def _measure(self, F, a, keep):
        return proportionality_error(F, _MODEL.intrinsics(a).kruppa)[keep]

    def update(self, F, cov=None) -> KruppaFilter:
        """Fuse one fundamental matrix (``x2^T F x1 = 0``) with the 9x9 covariance ``cov`` of its row-major
        entries (for ``F`` as given). Returns ``self``.

        Raises ``InputError``/``DegenerateError`` for a malformed or degenerate ``F`` as
        :func:`selfcal.kruppa.calibrate` does.
        """
        (F,), (C,) = validate_fundamentals([F], None if cov is None else [cov])
        Fn = self._norm.fundamental(F)
        if C is None:
            Cn = np.eye(9) * self.fundamental_std**2
        else:
            Cn = fundamental_covariance(self._norm, F, C)
        a_prior, P = self._a, self._P
        k, kp = kruppa_coefficients(Fn, _MODEL.intrinsics(a_prior).kruppa)
        drop = int(np.argmax(np.abs(k / np.linalg.norm(k) + kp / np.linalg.norm(kp))))
        keep = [i for i in range(3) if i != drop]
        a = a_prior.copy()
        h = 1e-7
        for _ in range(self.max_iterations):
            f = self._measure(Fn, a, keep)
            Fa = np.empty((2, 4))
            for j in range(4):
                d = np.zeros(4)
                d[j] = h
                Fa[:, j] = (self._measure(Fn, a + d, keep) - self._measure(Fn, a - d, keep)) / (2 * h)
            Fx = error_jacobian_F(Fn, _MODEL.intrinsics(a).kruppa)[keep]
            W = Fx @ Cn @ Fx.T
            G = P @ Fa.T @ np.linalg.inv(W + Fa @ P @ Fa.T)
            a_new = a_prior + G @ (-f - Fa @ (a_prior - a))
            a_new[:2] = np.maximum(a_new[:2], 1e-3 * np.abs(a_prior[:2]))  # focal lengths stay positive
            converged = np.linalg.norm(a_new - a) <= 1e-12 * (1 + np.linalg.norm(a))
            a = a_new
            if converged:
                break
        self._a = a
        P = (np.eye(4) - G @ Fa) @ P
        self._P = 0.5 * (P + P.T)
        self.n_updates += 1
        return self
