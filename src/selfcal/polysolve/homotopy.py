"""All roots of square quadratic systems by homotopy continuation, every path of every system tracked as one
numpy batch.

The homotopy is the total-degree one with the "gamma trick" (Sommese & Wampler, *The Numerical Solution of
Systems of Polynomials*, 2005, ch. 8; the tutorial the Luong–Faugeras paper cites is Wampler et al. 1988):

    H(z, t) = (1 - t) * gamma * G(z) + t * F(z),   G_i(z) = z_i^2 - z_0^2,   i = 1..n,

in homogeneous coordinates ``z = (z_0, x)`` restricted to a random complex affine patch ``a . z = 1``, so that paths
whose affine coordinates diverge (roots at infinity, ``z_0 = 0``) stay bounded. ``gamma`` is a random unit complex
number: with probability one no path meets a singularity for ``t`` in ``[0, 1)``. The ``2^n`` start points are
``x_i = +-1``.

Tracking: a fourth-order Runge–Kutta predictor on the Davidenko equation ``H_z dz/dt = -H_t``, two Newton
corrector steps, and an adaptive step per path from the size of the first correction (RK4's error ~ h^5).
Only the paths still moving are evaluated, so the batch shrinks as paths finish.
End game: from ``t = 1 - s0`` the paths are sampled at ``s_k = 1 - t = s0 q^k``; at each sample Newton's method on
the target system is tried from the tangent's extrapolation to ``t = 1``, and a path whose Newton iterates
converge quadratically is finished. A path that never does (a singular endpoint: a multiple root, or a positive-dimensional solution
set) gets the geometric-series extrapolation of its samples, valid for any winding number ``c`` since
``z(s) - z(0) ~ s^(1/c)``, and is flagged ``SINGULAR``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .._validate import as_rng
from ..errors import InputError
from .system import as_coefficients

__all__ = ["PathStatus", "HomotopyResult", "solve"]

MAX_UNKNOWNS = 12  # 4096 paths: beyond this total-degree homotopy is the wrong tool
# Step control: the first Newton correction after the predictor must be below _PREDICTOR_TOL |z| (guards
# against path jumping), the second below _CONTRACTION times the first (quadratic convergence).
_PREDICTOR_TOL = 3e-3
_CONTRACTION = 0.1
_HMAX = 0.5


class PathStatus(IntEnum):
    """Where a path ended."""

    FINITE = 0  # a nonsingular affine root, polished by Newton's method to full precision
    INFINITE = 1  # a root at infinity (z_0 = 0 on the patch)
    SINGULAR = 2  # a singular affine endpoint, estimated by the end game (less accurate)
    FAILED = 3  # the step size underflowed before the end game


@dataclass(frozen=True)
class HomotopyResult:
    """Endpoints of the ``2^n`` paths of each system.

    Shapes: for one system, ``points`` is ``(P, n+1)`` and the per-path arrays ``(P,)``; for a batch of ``S``
    systems a leading ``S`` axis is added. ``points`` are homogeneous, on the patch ``patch . z = 1``.
    """

    points: np.ndarray
    status: np.ndarray
    residual: np.ndarray  # |F(z)| / (|Q| |z|^2), relative
    cond: np.ndarray  # condition number of the Jacobian (with the patch row) at the endpoint
    gamma: complex
    patch: np.ndarray
    iterations: int

    def finite_roots(self) -> np.ndarray | list[np.ndarray]:
        """Affine coordinates ``(M, n)`` (complex) of the nonsingular finite roots; a list of them for a batch."""
        if self.status.ndim == 1:
            ok = self.status == PathStatus.FINITE
            return self.points[ok, 1:] / self.points[ok, :1]
        return [
            p[s == PathStatus.FINITE, 1:] / p[s == PathStatus.FINITE, :1]
            for p, s in zip(self.points, self.status, strict=True)
        ]

    def real_roots(self, tol: float = 1e-8) -> np.ndarray | list[np.ndarray]:
        """The finite roots whose imaginary parts are below ``tol`` relative to their norm, as real ``(M, n)``."""

        def real(x):
            keep = np.abs(x.imag).max(axis=-1, initial=0.0) <= tol * np.maximum(
                1.0, np.abs(x).max(axis=-1, initial=0)
            )
            return x[keep].real

        roots = self.finite_roots()
        return real(roots) if isinstance(roots, np.ndarray) else [real(x) for x in roots]


def _solve(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Batched ``M x = b``; an exactly singular matrix (probability zero) gets a least-squares answer instead of
    aborting the whole batch."""
    try:
        return np.linalg.solve(M, b[..., None])[..., 0]
    except np.linalg.LinAlgError:
        out = np.empty_like(b)
        for idx in np.ndindex(M.shape[:-2]):
            out[idx] = np.linalg.lstsq(M[idx], b[idx], rcond=None)[0]
        return out


class _Homotopy:
    """``H``, its Jacobian (with the patch row) and ``dH/dt`` for any subset of the flattened paths.

    Path ``b`` belongs to system ``b // P``; every method takes the indices ``idx`` of the paths it is given,
    so that finished paths cost nothing (the batch shrinks as paths end).
    """

    def __init__(self, Q: np.ndarray, P: int, gamma: complex, patch: np.ndarray):
        S, self.n = Q.shape[:2]
        N = self.n + 1
        self.QT = Q.reshape(S, self.n * N, N).transpose(0, 2, 1).astype(np.complex128)
        self.P = P
        self.gamma = gamma
        self.patch = patch
        self.diag = (np.arange(self.n), np.arange(1, N))

    def rows(self, idx: np.ndarray) -> np.ndarray:
        """The coefficient rows of the given paths, (b, n+1, n(n+1)), or one shared (n+1, n(n+1)) block."""
        return self.QT[0] if len(self.QT) == 1 else self.QT[idx // self.P]

    def _parts(self, z, t, Qa):
        n = self.n
        b = len(z)
        Qz = (z @ Qa if Qa.ndim == 2 else (z[:, None, :] @ Qa)[:, 0, :]).reshape(b, n, n + 1)  # rows Q_i z
        F = np.einsum("bij,bj->bi", Qz, z)
        G = z[:, 1:] ** 2 - z[:, :1] ** 2
        wg = ((1.0 - t) * self.gamma)[:, None]
        M = np.empty((b, n + 1, n + 1), dtype=np.complex128)
        np.multiply((2.0 * t)[:, None, None], Qz, out=M[:, :n, :])
        M[:, self.diag[0], self.diag[1]] += 2.0 * wg * z[:, 1:]
        M[:, :n, 0] -= 2.0 * wg * z[:, :1]
        M[:, n, :] = self.patch
        return F, G, wg, M

    def __call__(self, z: np.ndarray, t: np.ndarray, idx: np.ndarray):
        F, G, wg, M = self._parts(z, t, self.rows(idx))
        H = np.empty((len(z), self.n + 1), dtype=np.complex128)
        H[:, :-1] = wg * G + t[:, None] * F
        H[:, -1] = z @ self.patch - 1.0
        return H, M

    def tangent(self, z, t, Qa):
        """``dz/dt`` from ``H_z dz/dt = -H_t`` (the patch row keeps ``a . dz = 0``)."""
        F, G, _, M = self._parts(z, t, Qa)
        rhs = np.zeros((len(z), self.n + 1), dtype=np.complex128)
        rhs[:, :-1] = self.gamma * G - F
        return _solve(M, rhs)

    def newton(self, z, t, Qa, iterations):
        """``iterations`` Newton steps at fixed ``t``; returns the iterate and the norm of every correction."""
        norms = []
        for _ in range(iterations):
            F, G, wg, M = self._parts(z, t, Qa)
            r = np.empty((len(z), self.n + 1), dtype=np.complex128)
            r[:, :-1] = wg * G + t[:, None] * F
            r[:, -1] = z @ self.patch - 1.0
            dz = _solve(M, -r)
            z = z + dz
            norms.append(np.linalg.norm(dz, axis=-1))
        return z, norms


def _track(hom: _Homotopy, z, t, h, pending, t_end, hmin, hmax, max_steps, counter):
    """Advance the ``pending`` paths to ``t_end`` (adaptive RK4 + Newton), in place on the flat arrays
    ``z (B, n+1)``, ``t``, ``h``; returns the mask of paths that failed and the iteration count."""
    failed = np.zeros(t.shape, dtype=bool)
    active = pending & (t < t_end)
    while np.any(active) and counter < max_steps:
        counter += 1
        a = np.flatnonzero(active)
        za, ta, Qa = z[a], t[a], hom.rows(a)
        step = np.minimum(h[a], t_end - ta)
        hs = step[:, None]
        k1 = hom.tangent(za, ta, Qa)
        k2 = hom.tangent(za + 0.5 * hs * k1, ta + 0.5 * step, Qa)
        k3 = hom.tangent(za + 0.5 * hs * k2, ta + 0.5 * step, Qa)
        k4 = hom.tangent(za + hs * k3, ta + step, Qa)
        # Snap to the target so that rounding never leaves a path an ulp short of it.
        t_new = np.where(t_end - (ta + step) < 1e-14, t_end, ta + step)
        z_new, (d1, d2) = hom.newton(za + hs / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), t_new, Qa, 2)
        nz = np.linalg.norm(z_new, axis=-1)
        # A predictor already within 1e-9 of the path needs no contraction test (its corrections are rounding).
        ok = np.isfinite(nz) & (d1 <= _PREDICTOR_TOL * nz) & ((d2 <= _CONTRACTION * d1) | (d1 <= 1e-9 * nz))
        z[a[ok]] = z_new[ok]
        t[a[ok]] = t_new[ok]
        # RK4's error grows like h^5: aim the next predictor error at a fraction of the tolerance.
        ratio = 0.6 * (_PREDICTOR_TOL * nz / np.maximum(d1, 1e-300)) ** 0.2
        ratio = np.where(np.isfinite(ratio), ratio, 0.5)
        h[a] = np.where(
            ok, np.minimum(step * np.clip(ratio, 0.3, 2.0), hmax), step * np.clip(ratio, 0.1, 0.5)
        )
        failed[a] = h[a] < hmin
        active = pending & (t < t_end) & ~failed
    failed |= active  # out of steps
    return failed, counter


def solve(
    Q,
    *,
    rng=None,
    gamma: complex | None = None,
    tol: float = 1e-10,
    endgame_start: float = 0.01,
    endgame_ratio: float = 0.25,
    endgame_samples: int = 10,
    max_steps: int = 5000,
) -> HomotopyResult:
    """All ``2^n`` roots (in projective space) of a square quadratic system, or of a batch of them at once.

    Parameters
    ----------
    Q : (n, n+1, n+1) or (S, n, n+1, n+1) array, ``QuadraticSystem`` or sequence of them
        Coefficients: equation ``i`` is ``z^T Q_i z`` with ``z = (1, x)`` (see :class:`QuadraticSystem`).
        Batched systems share one set of start paths and are tracked together.
    rng : numpy.random.Generator, int or None
        Draws ``gamma`` and the affine patch (``None``: a fixed seed, reproducible).
    gamma : complex, optional
        Override the random ``gamma`` (tests).
    tol : float
        Relative size of the last Newton correction for an endpoint to count as converged, default ``1e-10``.
    endgame_start, endgame_ratio, endgame_samples
        The end game samples ``1 - t = endgame_start * endgame_ratio^k``, ``k = 0..endgame_samples``.
    max_steps : int
        Cap on batched predictor-corrector steps.

    Returns
    -------
    HomotopyResult
        ``points``, ``status`` (:class:`PathStatus`), ``residual``, ``cond`` per path.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.polysolve import QuadraticSystem, solve
    >>> # (x - 1)(x - 2) = 0, y^2 - 4 = 0: four roots
    >>> A = np.zeros((2, 2, 2)); A[0, 0, 0] = 1.0; A[1, 1, 1] = 1.0
    >>> sys = QuadraticSystem.from_affine(A, np.array([[-3.0, 0.0], [0.0, 0.0]]), np.array([2.0, -4.0]))
    >>> roots = solve(sys).real_roots()
    >>> sorted(map(tuple, np.round(roots, 8).tolist()))
    [(1.0, -2.0), (1.0, 2.0), (2.0, -2.0), (2.0, 2.0)]
    """
    Q = as_coefficients(Q)
    single = Q.ndim == 3
    if single:
        Q = Q[None]
    S, n = Q.shape[:2]
    if n > MAX_UNKNOWNS:
        raise InputError(
            f"total-degree homotopy on {n} unknowns would track {2**n} paths; at most {MAX_UNKNOWNS}"
        )
    rng = as_rng(rng)
    if gamma is None:
        gamma = complex(np.exp(2j * np.pi * rng.uniform()))
    patch = (rng.normal(size=n + 1) + 1j * rng.normal(size=n + 1)) / np.sqrt(2 * (n + 1))
    signs = np.array(list(itertools.product((1.0, -1.0), repeat=n)))
    z0 = np.hstack([np.ones((len(signs), 1)), signs]).astype(np.complex128)
    z0 /= (z0 @ patch)[:, None]
    P = len(z0)
    B = S * P
    z = np.tile(z0, (S, 1))
    hom = _Homotopy(Q, P, gamma, patch)
    t = np.zeros(B)
    h = np.full(B, 0.05)
    hmin, hmax = 1e-12, _HMAX
    everything = np.ones(B, dtype=bool)
    failed, count = _track(hom, z, t, h, everything, 1.0 - endgame_start, hmin, hmax, max_steps, 0)
    done = np.zeros(B, dtype=bool)
    final = z.copy()
    samples = [z.copy()]
    for k in range(endgame_samples + 1):
        if k:
            s_k = endgame_start * endgame_ratio**k
            h = np.minimum(h, s_k * (1.0 / endgame_ratio - 1.0))
            fail_k, count = _track(hom, z, t, h, ~(done | failed), 1.0 - s_k, hmin, hmax, max_steps, count)
            failed |= fail_k
            samples = (samples + [z.copy()])[-3:]
        a = np.flatnonzero(~(done | failed))
        Qa = hom.rows(a)
        # Newton on the target from the Euler extrapolation to t = 1 (error O(s^2) for a nonsingular root).
        zn, norms = hom.newton(
            z[a] + (1.0 - t[a])[:, None] * hom.tangent(z[a], t[a], Qa), np.ones(len(a)), Qa, 4
        )
        nz = np.linalg.norm(zn, axis=-1)
        # Converged: the last correction is tiny and either contracted quadratically or was already at the
        # rounding floor one step earlier (a singular root only creeps linearly, so it passes neither).
        conv = (
            np.isfinite(nz)
            & (norms[-1] <= tol * nz)
            & ((norms[-1] <= 0.1 * norms[-2]) | (norms[-2] <= tol * nz))
        )
        final[a[conv]] = zn[conv]
        done[a[conv]] = True
        if np.all(done | failed):
            break
    status = np.full(B, PathStatus.FINITE, dtype=np.int8)
    rest = ~done
    if np.any(rest) and len(samples) == 3:
        # Geometric-series extrapolation: successive differences shrink by the ratio rho = q^(1/c).
        d1 = samples[1] - samples[0]
        d2 = samples[2] - samples[1]
        rho = np.clip(
            np.linalg.norm(d2, axis=-1) / np.maximum(np.linalg.norm(d1, axis=-1), 1e-300), 0.0, 0.99
        )
        est = samples[2] + d2 * (rho / (1.0 - rho))[:, None]
        final[rest] = est[rest]
    elif np.any(rest):
        final[rest] = z[rest]
    status[rest] = PathStatus.SINGULAR
    status[failed & rest] = PathStatus.FAILED
    nz = np.linalg.norm(final, axis=-1)
    at_inf = np.abs(final[:, 0]) <= 1e-8 * nz
    status[at_inf & (status != PathStatus.FAILED)] = PathStatus.INFINITE
    H, M = hom(final, np.ones(B), np.arange(B))
    qnorm = np.repeat(np.linalg.norm(Q.reshape(S, -1), axis=-1), P)
    residual = np.linalg.norm(H[:, :-1], axis=-1) / (qnorm * nz**2)
    cond = np.linalg.cond(M)
    final, status, residual, cond = (a.reshape((S, P) + a.shape[1:]) for a in (final, status, residual, cond))
    if single:
        final, status, residual, cond = final[0], status[0], residual[0], cond[0]
    return HomotopyResult(final, status, residual, cond, gamma, patch, count)
