"""The semi-analytic method of section 3.2 of Luong & Faugeras (1997): every root of the systems of five Kruppa
equations by homotopy continuation (:func:`selfcal.polysolve.solve`), the admissible ones (real, ``K`` positive
definite) kept, a vote across the systems with the distance ``d(u, v)``, and the average of the winners.

Three displacements give six equations (two per ``F``: the minors ``k0 k1' - k0' k1`` and ``k0 k2' - k0' k2`` of
eq. 18, which cannot both vanish on a spurious ``k0 = k0' = 0`` since ``k0 > 0`` for a positive definite ``K``);
dropping each in turn gives six systems of five quadrics in the six entries of ``K`` (homogeneous: ``K33`` is the
homogenising coordinate). With zero skew, eq. (15) and four of the Kruppa equations make a system: one for two
displacements, all fifteen choices for three. All systems are tracked in one batch.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..camera import Intrinsics
from ..errors import DegenerateError
from ..polysolve import solve
from ..reasons import Reason
from .equations import kruppa_matrix, kruppa_quadrics, kruppa_vector, orthogonality_quadric
from .fundamentals import validate_fundamentals
from .models import Model
from .normalization import normalization

__all__ = ["Candidate", "ContinuationResult", "relative_distance", "solve_continuation"]

EQUATIONS_PER_F = (1, 2)  # indices into equations.MINORS: k0 k1' - k0' k1 and k0 k2' - k0' k2
# Polysolve's homogenising coordinate comes first: (K33, K11, K12, K13, K22, K23).
_PERM = np.array([5, 0, 1, 2, 3, 4])
# Winners farther than this d(u, v) from the mean of the others are discarded (note 3 of the paper).
TRIM = 0.1


@dataclass(frozen=True)
class Candidate:
    """An admissible root: the intrinsics, the votes it received, the system it solves and its Kruppa vector
    ``(K11, K12, K13, K22, K23, K33)`` in pixels with ``K33 = 1``."""

    intrinsics: Intrinsics
    score: int
    system: int
    kruppa: np.ndarray


@dataclass(frozen=True)
class ContinuationResult:
    """Outcome of :func:`solve_continuation`.

    ``covariance`` is the sample covariance of the retained winners' parameters (``parameter_names``), the
    paper's "averaging operator"; ``None`` when fewer than two systems voted. ``winners`` index
    ``candidates``; ``systems`` lists each system's equations as ``(displacement, minor)`` pairs, ``(-1, 15)``
    standing for eq. (15).
    """

    intrinsics: Intrinsics
    covariance: np.ndarray | None
    parameter_names: tuple[str, ...]
    candidates: tuple[Candidate, ...]
    winners: tuple[int, ...]
    systems: tuple[tuple[tuple[int, int], ...], ...]
    displacements: tuple[int, ...]
    roots_per_system: tuple[int, ...]


def relative_distance(u, v) -> float:
    """The paper's ``d(u, v) = sum_l |u_l - v_l| / max(|u_l|, |v_l|)`` (terms with ``u_l = v_l = 0`` count 0)."""
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    den = np.maximum(np.abs(u), np.abs(v))
    return float(np.sum(np.divide(np.abs(u - v), den, out=np.zeros_like(den), where=den > 0)))


def _systems(n_f: int, zero_skew: bool):
    eqs = [(i, m) for i in range(n_f) for m in EQUATIONS_PER_F]
    if zero_skew:
        return [((-1, 15),) + c for c in itertools.combinations(eqs, 4)]
    return [tuple(e for e in eqs if e != drop) for drop in eqs]


def _vote(lists: list[list[np.ndarray]]) -> list[np.ndarray]:
    """Counters per candidate: for each pair of lists, the closest pair of roots (by ``d``) each gets a vote."""
    votes = [np.zeros(len(L), dtype=int) for L in lists]
    for i, j in itertools.combinations(range(len(lists)), 2):
        if not lists[i] or not lists[j]:
            continue
        D = np.array([[relative_distance(u, v) for v in lists[j]] for u in lists[i]])
        m, n = np.unravel_index(np.argmin(D), D.shape)
        votes[i][m] += 1
        votes[j][n] += 1
    return votes


def _average(params: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Mean of the rows after discarding, one at a time, the farthest (by ``d``) from the mean of the others
    while that distance exceeds ``TRIM`` (note 3 of the paper). On simulated triples this fixed threshold
    was as accurate as a median or an adaptive (3 x median distance) rule."""
    keep = np.arange(len(params))
    while len(keep) > 2:
        dist = [relative_distance(params[k], params[keep[keep != k]].mean(axis=0)) for k in keep]
        worst = int(np.argmax(dist))
        if dist[worst] <= TRIM:
            break
        keep = np.delete(keep, worst)
    sel = params[keep]
    cov = np.cov(sel, rowvar=False, ddof=1) if len(sel) >= 2 else None
    return sel.mean(axis=0), cov, keep


def solve_continuation(Fs, *, zero_skew: bool = False, image_size=None, rng=None) -> ContinuationResult:
    """Intrinsics from the fundamental matrices of the first three displacements (two suffice with
    ``zero_skew``), with no initial guess.

    Parameters
    ----------
    Fs : sequence of (3, 3) arrays
        Fundamental matrices, ``x2^T F x1 = 0``, of displacements of one camera with constant intrinsics.
        Only the first three are used.
    zero_skew : bool
        Add the orthogonality constraint (15) and fix ``theta = pi/2``.
    image_size : (width, height), optional
        Used to normalise the coordinates (better conditioning) and to break a tie among the roots of a single
        system (the principal point nearest the image centre wins).
    rng : numpy.random.Generator, int or None
        For the homotopy's random gamma and patch.

    Returns
    -------
    ContinuationResult

    Raises
    ------
    DegenerateError
        Too few displacements, a degenerate ``F`` (see :func:`selfcal.kruppa.calibrate`), or no admissible
        (real, positive definite) root in any system.

    Examples
    --------
    >>> import numpy as np
    >>> from selfcal.simulate import displacements
    >>> from selfcal.kruppa import solve_continuation
    >>> Fs = [s.F for s in displacements(np.random.default_rng(1), 3)]
    >>> round(solve_continuation(Fs, image_size=(512, 512)).intrinsics.fx, 3)
    640.125
    """
    Fs, _ = validate_fundamentals(Fs)
    model = Model(zero_skew=zero_skew)
    need = model.min_displacements
    if len(Fs) < need:
        raise DegenerateError(
            f"{len(Fs)} displacement(s) given; the continuation method needs {need}"
            + (" with zero skew" if zero_skew else " (two equations each for five unknowns)"),
            code=Reason.TOO_FEW,
        )
    used = tuple(range(min(len(Fs), 3)))
    norm = normalization([Fs[i] for i in used], image_size)
    quadrics = [kruppa_quadrics(norm.fundamental(Fs[i])) for i in used]
    systems = _systems(len(used), zero_skew)
    Q = np.empty((len(systems), 5, 6, 6))
    for s, eqs in enumerate(systems):
        for r, (i, m) in enumerate(eqs):
            q = orthogonality_quadric() if i < 0 else quadrics[i][m]
            Q[s, r] = q[_PERM][:, _PERM] / np.linalg.norm(q)
    result = solve(Q, rng=rng)
    candidates: list[Candidate] = []
    lists: list[list[np.ndarray]] = []
    index: list[list[int]] = []
    for s, roots in enumerate(result.real_roots(1e-7)):
        lists.append([])
        index.append([])
        for x in roots:
            kn = kruppa_matrix(np.append(x, 1.0))
            if np.linalg.eigvalsh(kn)[0] <= 0:
                continue
            K = norm.kruppa_to_pixels(kn)
            try:
                cam = Intrinsics.from_kruppa(K)
            except DegenerateError:
                continue
            if zero_skew:
                cam = Intrinsics(cam.fx, cam.fy, cam.cx, cam.cy, 0.0)
            lists[-1].append(kruppa_vector(K)[:5])
            index[-1].append(len(candidates))
            candidates.append(Candidate(cam, 0, s, kruppa_vector(K)))
    if not candidates:
        raise DegenerateError(
            "no admissible root: none of the real roots of the Kruppa systems gives a positive definite K "
            "(too much noise in F, or a degenerate set of displacements)",
            code=Reason.NO_ADMISSIBLE_ROOT,
        )
    votes = _vote(lists)
    candidates = [
        Candidate(c.intrinsics, int(votes[c.system][index[c.system].index(k)]), c.system, c.kruppa)
        for k, c in enumerate(candidates)
    ]
    winners = []
    for s in range(len(systems)):
        if not index[s]:
            continue
        ranked = sorted(index[s], key=lambda k: (-candidates[k].score, _centre_distance(candidates[k], norm)))
        winners.append(ranked[0])
    params = np.array([model.params(candidates[k].intrinsics) for k in winners])
    mean, cov, keep = _average(params)
    return ContinuationResult(
        intrinsics=model.intrinsics(mean),
        covariance=cov,
        parameter_names=model.names,
        candidates=tuple(candidates),
        winners=tuple(winners[k] for k in keep),
        systems=tuple(systems),
        displacements=used,
        roots_per_system=tuple(len(L) for L in lists),
    )


def _centre_distance(c: Candidate, norm) -> float:
    return float(np.hypot(c.intrinsics.cx - norm.cx, c.intrinsics.cy - norm.cy))
