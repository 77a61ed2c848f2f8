"""The distortion centre (Tardif–Sturm–Roy, section 4.2): the geometric cost (sum over lines of the squared
angles between the rays and the best plane through the optical centre), the exhaustive grid search (vectorised
over centres with the polynomial f), the alternation of f (eq. 4) with the linearised centre update (eq. 6) on a
coarse-step discrete f or the even polynomial (a few compass moves where eq. 6 stalls; a step is accepted when it
lowers the Sampson image cost, :meth:`_Problem.cost`, which unlike the angles does not fall as the centre drifts
away), the optional non-linear refinement of the
polynomial model (:mod:`.refine`), and the centre's uncertainty from the curvature of the cost, for the refined
model at least the delete-a-group jackknife over the lines (:meth:`_Problem.jackknife`), judged by
:mod:`selfcal.determinacy` (the centre is a length: refused when its standard deviation exceeds 10 % of the
image's longer side).

All arithmetic is in normalised units (pixels divided by the scale ``s`` of :mod:`.plumbline`). Builds on
:mod:`.lines` and :mod:`.refine`; :mod:`.plumbline` builds on it.

Examples
--------
>>> from selfcal.distortion.lines import prepare_lines
>>> from selfcal.simulate import random_lines
>>> s = random_lines("3.5mm-fisheye", 11, 60, rng=0)
>>> m = search_centre(prepare_lines(s.lines), np.array([500.0, 500.0]), model="polynomial", degree=6,
...                   search="alternate", grid_radius=60, grid_step=10, smoothness=1e2, max_iter=50, tol=1e-3,
...                   image_size=(1000, 1000))
>>> bool(np.hypot(*(m.centre - s.camera.centre)) < 0.1), m.verdict
(True, <Verdict.GOOD: 'good'>)
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..determinacy import Determinacy, parameters_at, require_determined
from ..errors import DegenerateError
from ..reasons import Note, Reason
from ..records import Verdict, stddev_from
from .lines import LineSet, solve_discrete, solve_polynomial, triplet_cofactors
from .model import RadialModel
from .refine import refine as refine_nonlinear
from .refine import sampson_distances

__all__ = ["line_angles", "centre_update", "search_centre", "CENTRE_NAMES", "UNCERTAINTIES"]

#: The parameter names of the distortion centre (lengths for :mod:`selfcal.determinacy`).
CENTRE_NAMES = ("cx", "cy")
#: Smallest noise (radians of ray angle) assumed when the lines fit exactly: with noise-free line images the
#: cost's curvature alone cannot say whether the centre is determined (0 / 0), this floor keeps a flat cost flat.
_ANGLE_NOISE_FLOOR = 1e-6
_WHY = "the line images show no measurable distortion, or are all radial"
#: Groups of lines the jackknife leaves out in turn (:meth:`_Problem.jackknife`).
_JACKKNIFE_GROUPS = 8
#: The choices of plumbline's ``uncertainty``: the jackknife over the lines (at least), or the curvature only.
UNCERTAINTIES = ("jackknife", "curvature")


def line_angles(d: np.ndarray, fv: np.ndarray, starts: np.ndarray, line_of_point: np.ndarray) -> np.ndarray:
    """Angles (radians, ``(..., M)``) between each ray ``[d, f]`` and the plane through the optical centre that
    best fits its line's rays (least squares on the sines, the smallest eigenvector of the rays' scatter).

    ``d`` ``(..., M, 2)`` centred points and ``fv`` ``(..., M)`` the distortion function at them; batched over
    any leading axes (e.g. candidate centres)."""
    q = np.concatenate([d, fv[..., None]], axis=-1)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    S = np.add.reduceat(q[..., :, None] * q[..., None, :], starts, axis=-3)
    n = np.linalg.eigh(S)[1][..., :, 0]  # (..., L, 3)
    c = np.abs(np.sum(q * n[..., line_of_point, :], axis=-1))
    return np.arcsin(np.minimum(c, 1.0))


def centre_update(d: np.ndarray, fv: np.ndarray, triplets: np.ndarray) -> tuple[np.ndarray, float]:
    """Eq. (6): with ``f`` frozen at the current radii, ``det[x - cx; y - cy; f] = 0`` is linear in the centre
    offset ``(cx, cy)``: ``cx det[1; y; f] + cy det[x; 1; f] = det[x; y; f]`` per triplet; least squares.

    Returns the offset (normalised units, relative to the current centre) and the ratio of the smallest to the
    largest singular value of the 2-column system (0 when the centre is not constrained)."""
    X, Y, F = (np.take(a, triplets) for a in (d[:, 0], d[:, 1], fv))  # (T, 3) each

    def det3(c0, c1, c2):  # determinants of the (T, 3, 3) matrices with these columns, by cofactors
        return (
            c0[:, 0] * (c1[:, 1] * c2[:, 2] - c1[:, 2] * c2[:, 1])
            - c0[:, 1] * (c1[:, 0] * c2[:, 2] - c1[:, 2] * c2[:, 0])
            + c0[:, 2] * (c1[:, 0] * c2[:, 1] - c1[:, 1] * c2[:, 0])
        )

    one = np.ones_like(X)
    b = det3(X, Y, F)
    B = np.column_stack([det3(one, Y, F), det3(X, one, F)])
    sv = np.linalg.svd(B, compute_uv=False)
    if sv[0] == 0:
        return np.zeros(2), 0.0
    return np.linalg.lstsq(B, b, rcond=None)[0], float(sv[1] / sv[0])


def _rescale(d: np.ndarray, fv: np.ndarray) -> np.ndarray:
    """``f`` scaled to the RMS radius of the data (``(..., M)``). Angles depend on the unknown global scale of
    ``f`` (large f, all rays near the axis, small angles), so costs are compared at this fixed, data-defined
    scale rather than at ``f(0) = 1``, which extrapolates to a radius without data."""
    rr = np.sqrt(np.mean(np.sum(d**2, axis=-1), axis=-1, keepdims=True))
    rf = np.sqrt(np.mean(fv**2, axis=-1, keepdims=True))
    return fv * rr / rf


class _Problem:
    """One plumbline problem in normalised units: fit f at a centre and score it."""

    def __init__(
        self, ls: LineSet, c0: np.ndarray, model: str, degree: int, smoothness: float, image_size=None
    ):
        self.ls, self.model, self.degree, self.smoothness = ls, model, degree, smoothness
        # the determinacy policy's scale; without an image size the points' bounding box stands in for it
        extent = ls.points.max(axis=0) - ls.points.min(axis=0) + 1
        self.image_size = tuple(float(v) for v in (extent if image_size is None else image_size))
        self.scale = float(np.hypot(*(ls.points - c0).T).max())
        self.line_of_point = ls.line_of_point
        self.even = False  # the polynomial f of even powers only (model "even")
        self.step = 1.0  # px between the samples of the discrete f (coarser while searching the centre)

    def centred(self, c: np.ndarray) -> np.ndarray:
        return (self.ls.points - c) / self.scale

    def _check_radial(self, d: np.ndarray) -> np.ndarray:
        """The triplet cofactors of eq. (4) at ``d``; raise if they all vanish (every line through the centre)."""
        a = triplet_cofactors(d, self.ls.triplets)
        if np.abs(a).max() < 1e-10:
            raise DegenerateError(
                "all line images pass through the distortion centre (radial lines): they constrain neither "
                "the distortion function nor the centre",
                code=Reason.DEGENERATE_GEOMETRY,
            )
        return a

    def fit(self, c: np.ndarray, model: str | None = None):
        """``(params, f at the points)`` for centre ``c`` (pixels)."""
        d = self.centred(c)
        a = self._check_radial(d)
        r = np.hypot(d[:, 0], d[:, 1])
        if (model or self.model) != "discrete":
            mu = solve_polynomial(d, self.ls.triplets, self.degree, even=self.even)[0]
            return mu, np.polynomial.polynomial.polyval(r, mu)
        # the same smoothness prior at any sample step: |D2 v|^2 grows as step^3, trace(N) / K as step
        h = self.step
        v = solve_discrete(d, self.ls.triplets, h / self.scale, self.smoothness / h**4, cofactors=a)
        return v, np.interp(r * self.scale, h * np.arange(v.size), v)

    def cost(self, c: np.ndarray, params: np.ndarray) -> float:
        """The search's cost at centre ``c`` for the fitted ``params``: the sum of squared Sampson image distances
        (normalised units) of the points to their lines' curves (:func:`.refine.sampson_distances`). Unlike
        the angles of :func:`line_angles` it does not depend on the scale of f, which moves with the centre:
        measured on edge chains of a rendered fisheye, the angle cost fell 160-fold as the centre drifted 1700
        px away from the truth, the image cost rose 2000-fold."""
        d = self.centred(c)
        r = np.hypot(d[:, 0], d[:, 1])
        if self.model != "discrete":
            P = np.polynomial.polynomial
            fv, dfv = P.polyval(r, params), P.polyval(r, P.polyder(params))
        else:
            h = self.step / self.scale
            i = np.clip(np.floor(r / h).astype(np.int64), 0, params.size - 2)
            fv = np.interp(r, h * np.arange(params.size), params)
            dfv = (params[i + 1] - params[i]) / h
        res = sampson_distances(d, fv, dfv, self.ls.starts, self.line_of_point)[0]
        return float(np.sum(res**2))

    def grid_costs(self, centres: np.ndarray, chunk: int = 32) -> np.ndarray:
        """Geometric cost of the polynomial fit at each of ``centres`` (``(G, 2)`` pixels), vectorised."""
        out = []
        for k in range(0, len(centres), chunk):
            d = (self.ls.points[None] - centres[k : k + chunk, None]) / self.scale
            mu = solve_polynomial(d, self.ls.triplets, self.degree, even=self.even)[0]
            r = np.hypot(d[..., 0], d[..., 1])
            fv = np.sum(mu[:, None, :] * r[..., None] ** np.arange(self.degree + 1), axis=-1)
            out.append(
                np.sum(line_angles(d, _rescale(d, fv), self.ls.starts, self.line_of_point) ** 2, axis=-1)
            )
        return np.concatenate(out)

    def compass(self, c: np.ndarray, C: float, radius: float, stop: float):
        """One compass move of the discrete-f cost: the best of 8 centres at ``radius`` px that beats ``C``,
        halving the radius down to ``stop``; ``(None, C)`` if none does."""
        ang = np.arange(8) * np.pi / 4
        while radius >= stop:
            for p in c + radius * np.column_stack([np.cos(ang), np.sin(ang)]):
                params, fv = self.fit(p)
                Cp = self.cost(p, params)
                if Cp < C:
                    return (p, params, fv), Cp
            radius /= 2
        return None, C

    def refine(self, c: np.ndarray, params: np.ndarray):
        """Non-linear refinement (:mod:`.refine`) of the centre and the polynomial f from the linear solution
        at ``c``, the centre kept within 10 px of it (far from it the odd powers absorb the offset)."""
        s = self.scale
        free = np.arange(2, params.size, 2) if self.even else None
        cn, mu = refine_nonlinear(self.ls, self.ls.points / s, c / s, params, trust=10.0 / s, free=free)
        d = self.centred(cn * s)
        return cn * s, mu, np.polynomial.polynomial.polyval(np.hypot(d[:, 0], d[:, 1]), mu)

    def centre_covariance(self, c: np.ndarray) -> np.ndarray:
        """Covariance (px^2, ``(2, 2)``) of the centre at ``c``: ``2 sigma^2 H^-1`` with ``H`` the Hessian of the
        profile cost (f refitted at each centre) from a quadratic fitted to it on a ring of 8 centres at 1 % of
        the scale, and ``sigma^2`` the cost per degree of freedom (points less planes, f and centre), floored at
        :data:`_ANGLE_NOISE_FLOOR`. Off the optimum (the search's start) the cost of the polynomial f may curve
        down along some direction: each direction counts by the magnitude of its curvature. Infinite where the
        cost does not curve at all (straight or radial lines)."""
        h = 0.01
        ang = np.arange(8) * np.pi / 4
        offs = np.vstack([[0.0, 0.0], h * np.column_stack([np.cos(ang), np.sin(ang)])])
        C = self.grid_costs(c + offs * self.scale)
        dx, dy = offs.T
        coef = np.linalg.lstsq(np.column_stack([np.ones(9), dx, dy, dx**2, dx * dy, dy**2]), C, rcond=None)[0]
        H = np.array([[2 * coef[3], coef[4]], [coef[4], 2 * coef[5]]])
        M, L = self.ls.points.shape[0], self.ls.n_lines
        dof = max(M - 2 * L - self.degree - 2, 1)
        sigma2 = max(C[0] / dof, _ANGLE_NOISE_FLOOR**2)
        w, V = np.linalg.eigh(H)
        w = np.abs(w)
        if not w.min() > 1e-12 * w.max():
            return np.diag([np.inf, np.inf])
        return 2 * sigma2 * (V / w) @ V.T * self.scale**2

    def jackknife(
        self, c: np.ndarray, params: np.ndarray, groups: int = _JACKKNIFE_GROUPS
    ) -> np.ndarray | None:
        """Delete-a-group jackknife covariance (px^2, ``(2, 2)``) of the refined centre over the lines: the lines
        dealt into ``groups`` groups, the centre and f refined again without each (from ``c``, ``params``, the
        centre within 10 % of the image's longer side, beyond which it is undetermined anyway), and
        ``(G - 1) / G`` times the scatter of the ``G`` centres. Unlike the curvature, which takes every point's
        residual as independent noise, it measures what the lines' own misfit does to the centre: the points of
        one edge chain share their errors, and a chain that is not quite a line image pulls the centre its own
        way. ``None`` with too few lines to leave a group out (3 must stay)."""
        L = self.ls.n_lines
        G = min(groups, L)
        if L - int(np.ceil(L / G)) < 3:
            return None
        s = self.scale
        free = np.arange(2, params.size, 2) if self.even else None
        trust = 0.1 * max(self.image_size) / s
        est = []
        for g in range(G):
            sub = self.ls.subset(np.flatnonzero(np.arange(L) % G != g))
            est.append(refine_nonlinear(sub, sub.points / s, c / s, params, trust=trust, free=free)[0] * s)
        dev = np.array(est) - np.mean(est, axis=0)
        return (G - 1) / G * dev.T @ dev

    def check_determined(
        self, c: np.ndarray, at_least: Determinacy = Determinacy.UNDETERMINED, floor: np.ndarray | None = None
    ):
        """The centre's ``(covariance, stddev, determinacy)`` at ``c``; ``DegenerateError``
        (``Reason.UNDETERMINED_PARAMETER``, naming ``cx, cy``) when either is ``at_least`` that undetermined:
        straight (or radial) line images are explained by a constant f wherever the centre is. ``floor``: a
        second covariance (the jackknife's) the result is at least as large as, in every direction."""
        cov = self.centre_covariance(c)
        if floor is not None:
            cov = _at_least(cov, floor)
        sd = stddev_from(cov, CENTRE_NAMES)
        values = dict(zip(CENTRE_NAMES, (float(v) for v in c), strict=True))
        levels = require_determined(sd, values, self.image_size, at_least=at_least, why=_WHY)
        return cov, sd, levels

    def to_model(self, c, params, **info) -> RadialModel:
        s = self.scale
        r_max = float(np.hypot(*(self.ls.points - c).T).max())
        if self.model != "discrete":
            coeffs = s * params / s ** np.arange(params.size)
            return RadialModel.polynomial(c, coeffs, max_radius=r_max, **info)
        return RadialModel.discrete(c, s * params, step=self.step, **info)


def search_centre(
    ls: LineSet,
    c0: np.ndarray,
    *,
    model: str,
    degree: int,
    search: str,
    grid_radius: float,
    grid_step: float,
    smoothness: float,
    max_iter: int,
    tol: float,
    refine: bool = True,
    search_step: float = 4.0,
    image_size=None,
    uncertainty: str = "jackknife",
) -> RadialModel:
    """Distortion function and centre from prepared lines (see :func:`selfcal.distortion.plumbline`, which
    defines the result's fields)."""
    # the alternation runs on the discrete f, or on the even polynomial itself (it has no odd powers to absorb
    # the centre's offset; measured on OcamCalib's image: fit RMS 0.31 px against 1.75 px through the discrete f)
    search_model = "even" if model == "even" else "discrete"
    pb = _Problem(ls, np.asarray(c0, dtype=np.float64), search_model, degree, smoothness, image_size)
    c = np.asarray(c0, dtype=np.float64)
    pb.step, pb.even = search_step, model == "even"
    path = [c.copy()]
    if search == "grid":
        g = np.arange(-grid_radius, grid_radius + 1e-9, grid_step)
        gx, gy = np.meshgrid(g, g)
        offs = np.column_stack([gx.ravel(), gy.ravel()])
        nodes = c + offs[np.hypot(*offs.T) <= grid_radius + 1e-9]
        c = nodes[int(np.argmin(pb.grid_costs(nodes)))]
        path.append(c.copy())
    history = []
    status, converged = "fixed centre", True
    if search != "none":
        # fail fast on straight line images, before any search (a start off the optimum only overstates the
        # noise, so only a cost that does not curve at all is refused here)
        pb.check_determined(c, at_least=Determinacy.UNCONSTRAINED)
        # The alternation runs on the smoothed discrete f: the odd powers of eq. (1) let a polynomial absorb
        # part of a centre offset, which makes its eq. (6) steps unreliable far from the optimum.
        params, fv = pb.fit(c)
        C = pb.cost(c, params)
        history.append(C)
        status, converged = f"{search}: stopped after {max_iter} iterations", False
        compass_left = 20
        for it in range(max_iter):
            delta = centre_update(pb.centred(c), fv, ls.triplets)[0] * pb.scale
            best = None
            for t in (1.0, 0.5, 0.25, 0.125, 0.0625):  # backtrack until the geometric cost goes down
                cand = (c + t * delta, *pb.fit(c + t * delta))
                Cn = pb.cost(cand[0], cand[1])
                if Cn < C:
                    best, C = cand, Cn
                    if t == 1.0:  # eq. (6) tends to undershoot: extend the step while it keeps paying
                        for t2 in (2.0, 4.0):
                            cand2 = (c + t2 * delta, *pb.fit(c + t2 * delta))
                            C2 = pb.cost(cand2[0], cand2[1])
                            if C2 >= C:
                                break
                            best, C, t = cand2, C2, t2
                    break
            if best is None and compass_left > 0:
                # eq. (6) stalls in narrow valleys of the cost (e.g. tracks sharing one vanishing point): try a
                # few compass moves of the centre before declaring convergence
                compass_left -= 1
                radius = float(np.clip(np.hypot(*delta), 1.0, 8.0))
                best, C = pb.compass(c, C, radius=radius, stop=max(tol, 0.5))
            if best is None:
                status, converged = f"{search}: converged in {it} iterations (no step lowers the cost)", True
                break
            moved = np.hypot(*(best[0] - c))
            c, params, fv = best
            path.append(c.copy())
            history.append(C)
            if moved < tol:
                status, converged = f"{search}: converged in {it + 1} iterations", True
                break
    pb.model, pb.step = model, 1.0
    params, fv = pb.fit(c)
    if search != "none" and refine and model != "discrete":
        c, params, fv = pb.refine(c, params)
        path.append(c.copy())
        status += ", refined"
    core = {}
    if search != "none":
        jack = None
        if uncertainty == "jackknife" and refine and model != "discrete":
            jack = pb.jackknife(c, params)
            status += (
                f", jackknife over {min(_JACKKNIFE_GROUPS, ls.n_lines)} groups of lines"
                if jack is not None
                else ""
            )
        cov, sd, levels = pb.check_determined(c, floor=jack)
        core = {"covariance": cov, "parameter_names": CENTRE_NAMES, "stddev": sd, "determinacy": levels}
    history.append(pb.cost(c, params))
    ang = line_angles(pb.centred(c), _rescale(pb.centred(c), fv), ls.starts, pb.line_of_point)
    warnings = _notes(core, converged, max_iter)
    model = pb.to_model(c, params)
    return replace(
        model,
        line_residuals=tuple(np.split(ang, ls.starts[1:])),
        cost=float(np.sum(ang**2)),
        cost_history=tuple(history),
        centre_path=np.array(path),
        source=status,
        rms=image_rms(model, ls),
        verdict=Verdict.WEAK if any(n.code is Reason.WEAK_PARAMETER for n in warnings) else Verdict.GOOD,
        warnings=warnings,
        **core,
    )


def _at_least(cov: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """The smallest covariance (in the order of positive semi-definite matrices, along the directions of
    ``floor`` whitened by ``cov``) that is at least ``cov`` and at least ``floor``."""
    if not np.all(np.isfinite(cov)):
        return cov
    try:
        Lc = np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        return cov + floor
    Li = np.linalg.inv(Lc)
    w, V = np.linalg.eigh(Li @ floor @ Li.T)
    return Lc @ (V * np.maximum(w, 1.0)) @ V.T @ Lc.T


def image_rms(model: RadialModel, ls: LineSet) -> float:
    """RMS (pixels) over all points of their first-order (Sampson) image distance to the curve their line's best
    plane projects to under ``model`` (:func:`.refine.sampson_distances`): the ``rms`` of a plumbline result."""
    d = ls.points - model.centre
    r = np.hypot(d[:, 0], d[:, 1])
    res = sampson_distances(d, model.f(r), model.df(r), ls.starts, ls.line_of_point)[0]
    return float(np.sqrt(np.mean(res**2)))


def _notes(core: dict, converged: bool, max_iter: int) -> tuple[Note, ...]:
    """The warnings of a plumbline result: a weakly determined centre, a search that did not converge."""
    notes = []
    weak = parameters_at(core.get("determinacy", {}), Determinacy.WEAK)
    if weak:
        sd = core["stddev"]
        notes.append(
            Note(
                Reason.WEAK_PARAMETER,
                "the lines determine the distortion centre poorly ("
                + ", ".join(f"{n} ±{sd[n]:.3g} px" for n in weak)
                + ")",
                parameters=weak,
            )
        )
    if not converged:
        notes.append(
            Note(Reason.NOT_CONVERGED, f"the distortion-centre search stopped after {max_iter} iterations")
        )
    return tuple(notes)
