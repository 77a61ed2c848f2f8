"""All roots of square quadratic systems by homotopy continuation, every path of every system tracked as one
numpy batch.

The default homotopy is the total-degree one with the "gamma trick" (Sommese & Wampler, *The Numerical Solution
of Systems of Polynomials*, 2005, ch. 8; the tutorial the Luong–Faugeras paper cites is Wampler et al. 1988):

    H(z, t) = (1 - t) * gamma * G(z) + t * F(z),   G_i(z) = z_i^2 - z_0^2,   i = 1..n,

in homogeneous coordinates ``z = (z_0, x)`` restricted to a random complex affine patch ``a . z = 1``, so that paths
whose affine coordinates diverge (roots at infinity, ``z_0 = 0``) stay bounded. ``gamma`` is a random unit complex
number: with probability one no path meets a singularity for ``t`` in ``[0, 1)``. The ``2^n`` start points are
``x_i = +-1``. ``method="parameter"`` replaces ``G`` by a generic complex system solved once and cached (a
coefficient-parameter homotopy, Morgan & Sommese 1989), re-solving by total degree any system on which it loses
a path. Both are ``z^T ((1 - t) gamma Q0 + t Q1) z``: one stacked coefficient tensor, one matrix product per
evaluation.

Tracking: a fourth-order Runge–Kutta predictor on the Davidenko equation ``H_z dz/dt = -H_t``, one Newton
corrector step solved together with the tangent at the new point (two right-hand sides of one factorisation;
that tangent is the next step's first stage), accepted when the correction is small and the residual
contracted; an adaptive step per path from the size of the correction (RK4's error ~ h^5). Only the paths still
moving are evaluated, so the batch shrinks as paths finish.
End game: the paths are tracked on from ``t = 1 - s0`` to ``t = 1`` and polished by Newton's method; a path whose
Newton iterates do not converge quadratically there (a singular endpoint: a multiple root, or a
positive-dimensional solution set) is sampled from ``1 - s0`` at ``s_k = 1 - t = s0 q^k``, Newton on the target
being tried at each sample from an RK4 step to ``t = 1``; if it never converges it gets the geometric-series
extrapolation of its samples, valid for any winding number ``c`` since ``z(s) - z(0) ~ s^(1/c)``, and is flagged
``SINGULAR``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, fields, replace
from enum import IntEnum

import numpy as np

from .._validate import as_rng
from ..errors import InputError
from .system import as_coefficients

__all__ = ["PathStatus", "HomotopyResult", "TrackerOptions", "solve", "generic_start"]

MAX_UNKNOWNS = 12  # 4096 paths: beyond this total-degree homotopy is the wrong tool
# Step control: the first Newton correction after the predictor must be below _PREDICTOR_TOL |z| (guards
# against path jumping), the second below _CONTRACTION times the first (quadratic convergence).
_PREDICTOR_TOL = 3e-3
_CONTRACTION = 0.1
_HMAX = 0.5
_SAFETY = 0.6  # next step aims the predictor error at _SAFETY^5 of the tolerance
_GROWTH = 2.0  # largest step growth after a success
_STRAIGHT_STEPS = 40  # batched steps allowed from 1 - endgame_start straight to t = 1 before the end game


@dataclass(frozen=True)
class TrackerOptions:
    """How the paths are tracked and their endpoints decided (the defaults suit the Kruppa systems).

    Attributes
    ----------
    tol : float, default 1e-10
        Relative size of the last Newton correction for an endpoint to count as converged, in (0, 1).
    endgame_start : float, default 0.01
        The end game starts at ``1 - t = endgame_start``, in (0, 1).
    endgame_ratio : float, default 0.25
        Its samples are at ``1 - t = endgame_start * endgame_ratio^k``, ratio in (0, 1).
    endgame_samples : int, default 10
        ``k = 0..endgame_samples``, at least 0 (the geometric extrapolation of a singular endpoint needs 2).
    max_steps : int, default 5000
        Cap on batched predictor-corrector steps, at least 1.

    Examples
    --------
    >>> TrackerOptions(tol=1e-12).check().tol
    1e-12
    >>> TrackerOptions(endgame_ratio=1.5).check()
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: TrackerOptions.endgame_ratio must lie in (0, 1), got 1.5
    """

    tol: float = 1e-10
    endgame_start: float = 0.01
    endgame_ratio: float = 0.25
    endgame_samples: int = 10
    max_steps: int = 5000

    def check(self) -> TrackerOptions:
        """Raise ``InputError`` naming the first bad value; return ``self`` (to chain)."""
        for name in ("tol", "endgame_start", "endgame_ratio"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.floating, np.integer)) and 0.0 < float(v) < 1.0):
                raise InputError(f"TrackerOptions.{name} must lie in (0, 1), got {v!r}")
        for name, least in (("endgame_samples", 0), ("max_steps", 1)):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= least):
                raise InputError(f"TrackerOptions.{name} must be an integer >= {least}, got {v!r}")
        return self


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
    iterations: int  # batched predictor-corrector steps, both runs counted
    total_degree: np.ndarray | bool  # per system: solved (or re-solved after a failure) by total degree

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
    """Batched ``M x = b`` for ``b`` (..., m) or several right-hand sides (..., m, k); an exactly singular
    matrix (probability zero) gets a least-squares answer instead of aborting the whole batch."""
    vec = b.ndim == M.ndim - 1
    rhs = b[..., None] if vec else b
    try:
        x = np.linalg.solve(M, rhs)
    except np.linalg.LinAlgError:
        x = np.empty_like(rhs)
        for idx in np.ndindex(M.shape[:-2]):
            x[idx] = np.linalg.lstsq(M[idx], rhs[idx], rcond=None)[0]
    return x[..., 0] if vec else x


def _norm(v: np.ndarray) -> np.ndarray:
    """Row norms of a complex (b, m) array (a real dot product on the float view: no conjugate copy)."""
    w = np.ascontiguousarray(v).view(np.float64)
    return np.sqrt(np.einsum("ij,ij->i", w, w))


class _Homotopy:
    """``H(z, t) = z^T C_i(t) z`` with ``C(t) = t Q1 + (1 - t) gamma Q0`` and the patch row ``a . z - 1``; its
    Jacobian (with the patch row) and ``dH/dt`` for any subset of the flattened paths.

    Path ``b`` belongs to system ``b // P``; every method takes the coefficient block of the paths it is given
    (:meth:`rows`), so that finished paths cost nothing (the batch shrinks as paths end). The target ``Q1`` and
    the start ``gamma Q0`` are one stacked tensor, so that the Jacobian and ``dH/dt`` come from a single matrix
    product.
    """

    def __init__(self, target: np.ndarray, start: np.ndarray, P: int, gamma: complex, patch: np.ndarray):
        S, self.n = target.shape[:2]
        N = self.n + 1
        start = gamma * np.broadcast_to(start, target.shape)
        # z @ E[s] = (-D_1 z, ..., -D_n z, 2 gamma Q0_1 z, ...) flattened (the forms are symmetric), with
        # D = Q1 - gamma Q0 = dC/dt: then the Jacobian rows are 2 C z = 2 gamma Q0 z - 2 t (-D z) and
        # -dH/dt = (-D z) . z, with no further products.
        E = np.concatenate([start - target, 2.0 * start], axis=1)
        self.E = np.ascontiguousarray(E.reshape(S, 2 * self.n * N, N).transpose(0, 2, 1), dtype=np.complex128)
        self.P = P
        self.patch = patch

    def rows(self, idx: np.ndarray) -> np.ndarray | None:
        """The coefficient block of the given paths, (b, n+1, 2n(n+1)), or one shared (n+1, 2n(n+1)) block;
        ``None`` when every path of a batch is given (then no per-path copy of the blocks is made)."""
        if len(self.E) == 1:
            return self.E[0]
        return None if len(idx) == len(self.E) * self.P else self.E[idx // self.P]

    def _parts(self, z, t, Ea):
        """``-D z`` rows (b, n, n+1) and the Jacobian with the patch row (b, n+1, n+1)."""
        n = self.n
        # A stacked (b, 1, N) product: one small gemv per path, never a multithreaded gemm (slow under load).
        if Ea is None:  # the whole batch, path-major within each system
            W = np.matmul(z.reshape(len(self.E), self.P, n + 1), self.E).reshape(len(z), 2, n, n + 1)
        else:
            W = np.matmul(z[:, None, :], Ea).reshape(len(z), 2, n, n + 1)
        M = np.empty((len(z), n + 1, n + 1), dtype=np.complex128)
        np.multiply(W[:, 0], (-2.0 * t)[:, None, None], out=M[:, :n])
        M[:, :n] += W[:, 1]
        M[:, n] = self.patch
        return W[:, 0], M

    def _residual(self, z, M):
        """``(H(z, t); a . z - 1)`` from the Jacobian (``H_i = (2 C_i z) . z / 2``)."""
        r = np.einsum("bij,bj->bi", M, z)
        r[:, :-1] *= 0.5
        r[:, -1] -= 1.0
        return r

    def __call__(self, z: np.ndarray, t: np.ndarray, idx: np.ndarray):
        M = self._parts(z, t, self.rows(idx))[1]
        return self._residual(z, M), M

    def tangent(self, z, t, Ea):
        """``dz/dt`` from ``H_z dz/dt = -H_t`` (the patch row keeps ``a . dz = 0``)."""
        Dz, M = self._parts(z, t, Ea)
        return _solve(M, self._minus_ht(z, Dz))

    def _minus_ht(self, z, Dz):
        rhs = np.zeros((len(z), self.n + 1), dtype=np.complex128)
        np.einsum("bij,bj->bi", Dz, z, out=rhs[:, :-1])
        return rhs

    def correct(self, z, t, Ea):
        """One Newton step at fixed ``t``, solved together with the tangent there (two right-hand sides, one
        factorisation); returns the iterate, the tangent, the correction's norm and the residual norms before
        and after (the second costs an evaluation, not a solve)."""
        Dz, M = self._parts(z, t, Ea)
        r0 = self._residual(z, M)
        sol = _solve(M, np.stack([-r0, self._minus_ht(z, Dz)], axis=-1))
        dz, k = sol[..., 0], sol[..., 1]
        z = z + dz
        r1 = self._residual(z, self._parts(z, t, Ea)[1])
        return z, k, _norm(dz), _norm(r0), _norm(r1)

    def newton(self, z, t, Ea, iterations):
        """``iterations`` Newton steps at fixed ``t``; returns the iterate and the norm of every correction."""
        norms = []
        for _ in range(iterations):
            M = self._parts(z, t, Ea)[1]
            dz = _solve(M, -self._residual(z, M))
            z = z + dz
            norms.append(_norm(dz))
        return z, norms


def _rk4(hom: _Homotopy, z, t, step, Qa, k1=None):
    """One fourth-order Runge-Kutta step of ``dz/dt`` from ``(z, t)`` to ``t + step`` (``k1``: the tangent at
    the start, when known)."""
    hs = step[:, None]
    if k1 is None:
        k1 = hom.tangent(z, t, Qa)
    k2 = hom.tangent(z + 0.5 * hs * k1, t + 0.5 * step, Qa)
    k3 = hom.tangent(z + 0.5 * hs * k2, t + 0.5 * step, Qa)
    k4 = hom.tangent(z + hs * k3, t + step, Qa)
    return z + hs / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def _track(hom: _Homotopy, z, t, h, pending, t_end, hmin, hmax, max_steps, counter):
    """Advance the ``pending`` paths to ``t_end`` (adaptive RK4 + Newton), in place on the flat arrays
    ``z (B, n+1)``, ``t``, ``h``; returns the mask of paths that failed and the iteration count."""
    failed = np.zeros(t.shape, dtype=bool)
    active = pending & (t < t_end)
    K1 = np.zeros_like(z)
    a = np.flatnonzero(active)
    K1[a] = hom.tangent(z[a], t[a], hom.rows(a))
    while np.any(active) and counter < max_steps:
        counter += 1
        a = np.flatnonzero(active)
        za, ta, Qa = z[a], t[a], hom.rows(a)
        step = np.minimum(h[a], t_end - ta)
        # Snap to the target so that rounding never leaves a path an ulp short of it.
        t_new = np.where(t_end - (ta + step) < 1e-14, t_end, ta + step)
        z_new, k_new, d1, r0, r1 = hom.correct(_rk4(hom, za, ta, step, Qa, K1[a]), t_new, Qa)
        nz = _norm(z_new)
        # Accept: a small correction whose residual contracted (quadratic convergence: the predictor was in
        # the basin of this path); below 1e-9 the residuals are rounding and need no contraction test.
        ok = np.isfinite(nz) & (d1 <= _PREDICTOR_TOL * nz) & ((r1 <= _CONTRACTION * r0) | (d1 <= 1e-9 * nz))
        z[a[ok]] = z_new[ok]
        t[a[ok]] = t_new[ok]
        # The tangent at the predicted point serves as the next step's first stage (one solve fewer per step).
        K1[a[ok]] = k_new[ok]
        # RK4's error grows like h^5: aim the next predictor error at a fraction of the tolerance.
        ratio = _SAFETY * (_PREDICTOR_TOL * nz / np.maximum(d1, 1e-300)) ** 0.2
        ratio = np.where(np.isfinite(ratio), ratio, 0.5)
        h[a] = np.where(
            ok, np.minimum(step * np.clip(ratio, 0.3, _GROWTH), hmax), step * np.clip(ratio, 0.1, 0.5)
        )
        failed[a] = h[a] < hmin
        active = pending & (t < t_end) & ~failed
    failed |= active  # out of steps
    return failed, counter


def _total_degree_start(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``G_i(z) = z_i^2 - z_0^2`` as a (1, n, n+1, n+1) tensor and its ``2^n`` roots ``(1, +-1, ..., +-1)``."""
    G = np.zeros((1, n, n + 1, n + 1))
    G[0, :, 0, 0] = -1.0
    G[0, np.arange(n), np.arange(1, n + 1), np.arange(1, n + 1)] = 1.0
    signs = np.array(list(itertools.product((1.0, -1.0), repeat=n)))
    return G, np.hstack([np.ones((len(signs), 1)), signs]).astype(np.complex128)


def _converged(z, norms, tol):
    """Newton converged: the last correction is tiny and either contracted quadratically or was already at the
    rounding floor one step earlier (a singular root only creeps linearly, so it passes neither)."""
    nz = np.linalg.norm(z, axis=-1)
    return (
        np.isfinite(nz) & (norms[-1] <= tol * nz) & ((norms[-1] <= 0.1 * norms[-2]) | (norms[-2] <= tol * nz))
    )


def _run(target, start, z0, gamma, patch, options: TrackerOptions):
    """Track the paths from the start points ``z0`` (S, P, n+1) of ``start`` to ``target`` (S, n, n+1, n+1) and
    classify their endpoints; returns ``(points, status, residual, cond, iterations)`` flattened to ``S P``."""
    tol, max_steps = options.tol, options.max_steps
    endgame_start, endgame_ratio, endgame_samples = (
        options.endgame_start,
        options.endgame_ratio,
        options.endgame_samples,
    )
    S, P = z0.shape[:2]
    B = S * P
    z = (z0 / np.einsum("spj,j->sp", z0, patch)[..., None]).reshape(B, -1)
    hom = _Homotopy(target, start, P, gamma, patch)
    t = np.zeros(B)
    h = np.full(B, 0.05)
    hmin, hmax = 1e-12, _HMAX
    everything = np.ones(B, dtype=bool)
    failed, count = _track(hom, z, t, h, everything, 1.0 - endgame_start, hmin, hmax, max_steps, 0)
    # Nonsingular endpoints need no end game: track them on to t = 1 and polish. A singular one makes the step
    # collapse (or exhausts a few dozen steps) and is handed to the end game from its state at 1 - endgame_start.
    zt, tt, ht = z.copy(), t.copy(), h.copy()
    cap = min(max_steps, count + _STRAIGHT_STEPS)
    stuck, count = _track(hom, zt, tt, ht, ~failed, 1.0, 1e-3 * endgame_start, hmax, cap, count)
    a = np.flatnonzero(~(failed | stuck))
    zn, norms = hom.newton(zt[a], np.ones(len(a)), hom.rows(a), 3)
    done = np.zeros(B, dtype=bool)
    final = z.copy()
    conv = _converged(zn, norms, tol)
    final[a[conv]] = zn[conv]
    done[a[conv]] = True
    samples = [z.copy()]
    for k in range(endgame_samples + 1):
        if np.all(done | failed):
            break
        if k:
            s_k = endgame_start * endgame_ratio**k
            h = np.minimum(h, s_k * (1.0 / endgame_ratio - 1.0))
            fail_k, count = _track(hom, z, t, h, ~(done | failed), 1.0 - s_k, hmin, hmax, max_steps, count)
            failed |= fail_k
            samples = (samples + [z.copy()])[-3:]
        a = np.flatnonzero(~(done | failed))
        Qa = hom.rows(a)
        # Newton on the target from one RK4 step to t = 1 (error O(s^5) for a nonsingular root).
        zn, norms = hom.newton(_rk4(hom, z[a], t[a], 1.0 - t[a], Qa), np.ones(len(a)), Qa, 4)
        conv = _converged(zn, norms, tol)
        final[a[conv]] = zn[conv]
        done[a[conv]] = True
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
    qnorm = np.repeat(np.linalg.norm(target.reshape(S, -1), axis=-1), P)
    residual = np.linalg.norm(H[:, :-1], axis=-1) / (qnorm * nz**2)
    cond = np.linalg.cond(M)
    return final, status, residual, cond, count


_GENERIC: dict[int, tuple[np.ndarray, np.ndarray]] = {}
# The generic start system's roots are polished tighter than the default: every later solve starts from them.
_GENERIC_OPTIONS = TrackerOptions(tol=1e-12)


def generic_start(n: int) -> tuple[np.ndarray, np.ndarray]:
    """A generic system of ``n`` quadrics with random complex coefficients and its ``2^n`` roots (homogeneous,
    unit norm): the start system of the parameter homotopy, solved once by total degree and cached.

    A fixed seed makes it reproducible; a draw whose roots are not all finite, nonsingular and distinct
    (probability zero) is replaced by the next seed's.
    """
    if n not in _GENERIC:
        for seed in itertools.count(20260101):
            rng = np.random.default_rng(seed)
            Q0 = as_coefficients(rng.normal(size=(n, n + 1, n + 1)) + 1j * rng.normal(size=(n, n + 1, n + 1)))
            Q0 /= np.linalg.norm(Q0.reshape(n, -1), axis=1)[:, None, None]
            res = _total_degree(Q0[None], *_patch_gamma(rng, n, None), _GENERIC_OPTIONS)
            if np.all(res[1] == PathStatus.FINITE) and not np.any(_duplicates(res[0], res[1])):
                roots = res[0][0] / np.linalg.norm(res[0][0], axis=-1, keepdims=True)
                _GENERIC[n] = (Q0, roots)
                break
    return _GENERIC[n]


def _patch_gamma(rng, n, gamma):
    if gamma is None:
        gamma = complex(np.exp(2j * np.pi * rng.uniform()))
    patch = (rng.normal(size=n + 1) + 1j * rng.normal(size=n + 1)) / np.sqrt(2 * (n + 1))
    return gamma, patch


def _total_degree(Q, gamma, patch, options: TrackerOptions):
    """``_run`` from the total-degree start system; points, status, residual, cond shaped (S, P, ...), steps."""
    G, z0 = _total_degree_start(Q.shape[1])
    out = _run(Q, G, np.broadcast_to(z0, (len(Q),) + z0.shape), gamma, patch, options)
    return tuple(a.reshape((len(Q), len(z0)) + a.shape[1:]) for a in out[:4]) + (out[4],)


def _duplicates(points: np.ndarray, status: np.ndarray) -> np.ndarray:
    """Per system (S,): whether two FINITE endpoints coincide (two paths that jumped onto one root)."""
    x = points[..., 1:] / np.where(status[..., None] == PathStatus.FINITE, points[..., :1], 1.0)
    d = np.abs(x[:, :, None, :] - x[:, None, :, :]).max(axis=-1)
    scale = 1.0 + np.maximum(np.abs(x).max(axis=-1)[:, :, None], np.abs(x).max(axis=-1)[:, None, :])
    fin = status == PathStatus.FINITE
    close = (d <= 1e-7 * scale) & fin[:, :, None] & fin[:, None, :]
    close &= ~np.eye(points.shape[1], dtype=bool)
    return close.any(axis=(1, 2))


def solve(
    Q,
    *,
    rng=None,
    method: str = "total-degree",
    gamma: complex | None = None,
    options: TrackerOptions | None = None,
    **overrides,
) -> HomotopyResult:
    """All ``2^n`` roots (in projective space) of a square quadratic system, or of a batch of them at once.

    Parameters
    ----------
    Q : (n, n+1, n+1) or (S, n, n+1, n+1) array, ``QuadraticSystem`` or sequence of them
        Coefficients: equation ``i`` is ``z^T Q_i z`` with ``z = (1, x)`` (see :class:`QuadraticSystem`).
        Batched systems are tracked together.
    rng : numpy.random.Generator, int or None
        Draws ``gamma`` and the affine patch (``None``: a fixed seed, reproducible).
    method : {"total-degree", "parameter"}
        ``"total-degree"`` (default): from ``z_i^2 - z_0^2 = 0``. ``"parameter"``: a coefficient-parameter
        homotopy from the cached generic complex system of :func:`generic_start`; every system with a failed,
        singular, infinite or duplicated endpoint is then re-solved by total degree (``total_degree`` in the
        result says which were). On the Kruppa systems it took as many steps as total degree (measured), so it
        is not the default.
    gamma : complex, optional
        Override the random ``gamma`` (tests).
    options : TrackerOptions, optional
        Tolerance, end game and step cap (default ``TrackerOptions()``).
    **overrides
        Fields of :class:`TrackerOptions` given directly (``tol=1e-12``, ``max_steps=200``, ...), a convenience
        applied over ``options``.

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

    Options out of range are refused before any path is tracked:

    >>> solve(sys, max_steps=0)
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: TrackerOptions.max_steps must be an integer >= 1, got 0
    """
    Q = as_coefficients(Q)
    if method not in ("parameter", "total-degree"):
        raise InputError(f"method must be 'total-degree' or 'parameter', got {method!r}")
    unknown = sorted(set(overrides) - {f.name for f in fields(TrackerOptions)})
    if unknown:
        raise InputError(
            f"unknown tracker option(s) {', '.join(unknown)}: see selfcal.polysolve.TrackerOptions"
        )
    options = replace(TrackerOptions() if options is None else options, **overrides).check()
    single = Q.ndim == 3
    if single:
        Q = Q[None]
    S, n = Q.shape[:2]
    if n > MAX_UNKNOWNS:
        raise InputError(
            f"homotopy continuation on {n} unknowns would track {2**n} paths; at most {MAX_UNKNOWNS}"
        )
    rng = as_rng(rng)
    fallback = np.zeros(S, dtype=bool)
    gamma, patch = _patch_gamma(rng, n, gamma)
    if method == "total-degree":
        points, status, residual, cond, count = _total_degree(Q, gamma, patch, options)
        fallback[:] = True
    else:
        Q0, roots = generic_start(n)
        out = _run(Q, Q0[None], np.broadcast_to(roots, (S,) + roots.shape), gamma, patch, options)
        points, status, residual, cond = (a.reshape((S, len(roots)) + a.shape[1:]) for a in out[:4])
        count = out[4]
        fallback = np.any(status != PathStatus.FINITE, axis=1) | _duplicates(points, status)
        if np.any(fallback):
            redo = _total_degree(Q[fallback], gamma, patch, options)
            points[fallback], status[fallback], residual[fallback], cond[fallback] = redo[:4]
            count += redo[4]
    if single:
        points, status, residual, cond, fallback = points[0], status[0], residual[0], cond[0], fallback[0]
    return HomotopyResult(points, status, residual, cond, gamma, patch, count, fallback)
