"""The distortion centre (Tardif–Sturm–Roy, section 4.2): the geometric cost (sum over lines of the squared
angles between the rays and the best plane through the optical centre), the exhaustive grid search (vectorised
over centres with the polynomial f), the alternation of f (eq. 4) with the linearised centre update (eq. 6) on a
coarse-step discrete f (a few compass moves where eq. 6 stalls), the optional non-linear refinement of the
polynomial model (:mod:`.refine`), and the check that the centre is determined at all.

All arithmetic is in normalised units (pixels divided by the scale ``s`` of :mod:`.plumbline`).
"""

from __future__ import annotations

import numpy as np

from ..errors import DegenerateError
from .model import RadialModel
from .plumbline import LineSet, solve_discrete, solve_polynomial, triplet_cofactors
from .refine import refine as refine_nonlinear

__all__ = ["line_angles", "center_update", "search_center"]

_FLAT = 1e-3  # relative cost increase below which a centre displacement is deemed invisible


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


def center_update(d: np.ndarray, fv: np.ndarray, triplets: np.ndarray) -> tuple[np.ndarray, float]:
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

    def __init__(self, ls: LineSet, c0: np.ndarray, model: str, degree: int, smoothness: float):
        self.ls, self.model, self.degree, self.smoothness = ls, model, degree, smoothness
        self.scale = float(np.hypot(*(ls.points - c0).T).max())
        self.line_of_point = ls.line_of_point
        self.step = 1.0  # px between the samples of the discrete f (coarser while searching the centre)

    def centred(self, c: np.ndarray) -> np.ndarray:
        return (self.ls.points - c) / self.scale

    def _check_radial(self, d: np.ndarray) -> np.ndarray:
        """The triplet cofactors of eq. (4) at ``d``; raise if they all vanish (every line through the centre)."""
        a = triplet_cofactors(d, self.ls.triplets)
        if np.abs(a).max() < 1e-10:
            raise DegenerateError(
                "all line images pass through the distortion centre (radial lines): they constrain neither "
                "the distortion function nor the centre"
            )
        return a

    def fit(self, c: np.ndarray, model: str | None = None):
        """``(params, f at the points)`` for centre ``c`` (pixels)."""
        d = self.centred(c)
        a = self._check_radial(d)
        r = np.hypot(d[:, 0], d[:, 1])
        if (model or self.model) == "polynomial":
            mu = solve_polynomial(d, self.ls.triplets, self.degree)[0]
            return mu, np.polynomial.polynomial.polyval(r, mu)
        # the same smoothness prior at any sample step: |D2 v|^2 grows as step^3, trace(N) / K as step
        h = self.step
        v = solve_discrete(d, self.ls.triplets, h / self.scale, self.smoothness / h**4, cofactors=a)
        return v, np.interp(r * self.scale, h * np.arange(v.size), v)

    def cost(self, c: np.ndarray, fv: np.ndarray) -> float:
        d = self.centred(c)
        ang = line_angles(d, _rescale(d, fv), self.ls.starts, self.line_of_point)
        return float(np.sum(ang**2))

    def grid_costs(self, centers: np.ndarray, chunk: int = 32) -> np.ndarray:
        """Geometric cost of the polynomial fit at each of ``centers`` (``(G, 2)`` pixels), vectorised."""
        out = []
        for k in range(0, len(centers), chunk):
            d = (self.ls.points[None] - centers[k : k + chunk, None]) / self.scale
            mu = solve_polynomial(d, self.ls.triplets, self.degree)[0]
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
                Cp = self.cost(p, fv)
                if Cp < C:
                    return (p, params, fv), Cp
            radius /= 2
        return None, C

    def refine(self, c: np.ndarray, params: np.ndarray):
        """Non-linear refinement (:mod:`.refine`) of the centre and the polynomial f from the linear solution
        at ``c``, the centre kept within 10 px of it (far from it the odd powers absorb the offset)."""
        s = self.scale
        cn, mu = refine_nonlinear(self.ls, self.ls.points / s, c / s, params, trust=10.0 / s)
        d = self.centred(cn * s)
        return cn * s, mu, np.polynomial.polynomial.polyval(np.hypot(d[:, 0], d[:, 1]), mu)

    def check_determined(self, c: np.ndarray) -> None:
        """Raise ``DegenerateError`` if moving the centre by 5% of the scale leaves the cost unchanged: straight
        (or radial) line images are explained by a constant f wherever the centre is."""
        h = 0.05 * self.scale
        ang = np.arange(8) * np.pi / 4
        C = self.grid_costs(np.vstack([c, c + h * np.column_stack([np.cos(ang), np.sin(ang)])]))
        if np.max(np.abs(C[1:] - C[0])) <= 1e-6 * C[0] + 1e-12 * self.ls.points.shape[0]:
            raise DegenerateError(
                f"the distortion centre is undetermined: moving it by {h:.0f} px does not change the geometric "
                "cost (the line images show no distortion, or are all radial)"
            )

    def to_model(self, c, params, **info) -> RadialModel:
        s = self.scale
        r_max = float(np.hypot(*(self.ls.points - c).T).max())
        if self.model == "polynomial":
            coeffs = s * params / s ** np.arange(params.size)
            return RadialModel.polynomial(c, coeffs, max_radius=r_max, **info)
        return RadialModel.discrete(c, s * params, step=self.step, **info)


def search_center(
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
) -> RadialModel:
    """Distortion function and centre from prepared lines (see :func:`selfcal.distortion.plumbline`)."""
    pb = _Problem(ls, np.asarray(c0, dtype=np.float64), "discrete", degree, smoothness)
    c = np.asarray(c0, dtype=np.float64)
    pb.step = search_step
    path = [c.copy()]
    if search == "grid":
        g = np.arange(-grid_radius, grid_radius + 1e-9, grid_step)
        gx, gy = np.meshgrid(g, g)
        offs = np.column_stack([gx.ravel(), gy.ravel()])
        nodes = c + offs[np.hypot(*offs.T) <= grid_radius + 1e-9]
        c = nodes[int(np.argmin(pb.grid_costs(nodes)))]
        path.append(c.copy())
    history = []
    status = "fixed centre"
    if search != "none":
        pb.check_determined(c)  # fail fast on straight line images, before any search
        # The alternation runs on the smoothed discrete f: the odd powers of eq. (1) let a polynomial absorb
        # part of a centre offset, which makes its eq. (6) steps unreliable far from the optimum.
        params, fv = pb.fit(c)
        C = pb.cost(c, fv)
        history.append(C)
        status = f"{search}: stopped after {max_iter} iterations"
        compass_left = 20
        for it in range(max_iter):
            delta = center_update(pb.centred(c), fv, ls.triplets)[0] * pb.scale
            best = None
            for t in (1.0, 0.5, 0.25, 0.125, 0.0625):  # backtrack until the geometric cost goes down
                cand = (c + t * delta, *pb.fit(c + t * delta))
                Cn = pb.cost(cand[0], cand[2])
                if Cn < C:
                    best, C = cand, Cn
                    if t == 1.0:  # eq. (6) tends to undershoot: extend the step while it keeps paying
                        for t2 in (2.0, 4.0):
                            cand2 = (c + t2 * delta, *pb.fit(c + t2 * delta))
                            C2 = pb.cost(cand2[0], cand2[2])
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
                status = f"{search}: converged in {it} iterations (no step lowers the cost)"
                break
            moved = np.hypot(*(best[0] - c))
            c, params, fv = best
            path.append(c.copy())
            history.append(C)
            if moved < tol:
                status = f"{search}: converged in {it + 1} iterations"
                break
    pb.model, pb.step = model, 1.0
    params, fv = pb.fit(c)
    if search != "none" and refine and model == "polynomial":
        c, params, fv = pb.refine(c, params)
        path.append(c.copy())
        status += ", refined"
    if search != "none":
        pb.check_determined(c)
    history.append(pb.cost(c, fv))
    ang = line_angles(pb.centred(c), _rescale(pb.centred(c), fv), ls.starts, pb.line_of_point)
    per_line = tuple(np.split(ang, ls.starts[1:]))
    return pb.to_model(
        c,
        params,
        line_residuals=per_line,
        cost=float(np.sum(ang**2)),
        cost_history=tuple(history),
        center_path=np.array(path),
        configuration=status,
    )
