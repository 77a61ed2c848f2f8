"""``selfcal demo``: the whole job on rendered images of a known camera, estimate against truth.

Owns :func:`run_demo` (called by ``selfcal demo``) and the accuracy the demo states (:data:`ACCURACY`). It renders
a room with boxes (``selfcal.simulate``'s sequences) seen by a moving camera, a rotating-zooming camera and a
180 degree fisheye; detects and matches SIFT features (OpenCV, Lowe's ratio test); estimates two-view geometry
(``selfcal.twoview.fundamental``) and compares it with the true F and motion; then self-calibrates each sequence
(``selfcal.calibrate``), sets the truth on each result (``result.diagnostics.truth``, ``truth_frames``) and
prints focal length and principal point against it. Each stage is guarded: a ``SelfCalError`` is printed as
the method's refusal and the demo goes on; the exit status says whether the moving and the rotating scenes
were answered within :data:`ACCURACY`. Nothing is written to disk.

Conventions: ``x ~ K (R X + t)``, ``x2^T F x1 = 0``; pixel centres at integer coordinates (OpenCV).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from dataclasses import dataclass, field

import cv2
import numpy as np
from rich.console import Console
from rich.table import Table

from .errors import InputError, SelfCalError
from .linalg import homogeneous, rotvec_from_rotation
from .pipeline import calibrate
from .simulate import fisheye_sequence, moving_sequence, rotating_sequence
from .twoview import fundamental

__all__ = ["run_demo", "STAGES", "ACCURACY"]

#: The accuracy the demo states (the largest focal error over a scene's frames, percent): ``run_demo`` exits
#: non-zero unless each of these scenes it ran was answered within it (the fisheye may be refused).
ACCURACY = {"moving": 1.0, "rotating": 1.0}

_PAIRS = ((0, 1), (1, 2), (2, 3), (3, 4), (0, 2))
# Features per image given to selfcal.calibrate: enough for sub-percent focal on these 640x480 views, few
# enough that bundle adjustment keeps the whole demo within a minute.
_MAX_FEATURES = 2000


@dataclass
class _Summary:
    """Rows of the final table and whether any stage failed with an unexpected error."""

    rows: list = field(default_factory=list)
    refusals: list = field(default_factory=list)
    failed: bool = False
    focal_errors: dict = field(default_factory=dict)  # stage -> largest focal error (percent) of its answer


@dataclass(frozen=True)
class _Outcome:
    """What a stage printed: its summary rows, notes in words and the largest focal error of its answer."""

    rows: list
    notes: list = field(default_factory=list)
    focal_error: float | None = None


def _sift(images, n_features=4000):
    sift = cv2.SIFT_create(nfeatures=n_features)
    out = []
    for img in images:
        kp, desc = sift.detectAndCompute(img, None)
        out.append((np.array([k.pt for k in kp], dtype=np.float64).reshape(-1, 2), desc))
    return out


def _match(f1, f2, ratio=0.8):
    """Lowe's ratio test on 2-nearest neighbours (L2 on SIFT descriptors)."""
    if f1[1] is None or f2[1] is None or len(f1[0]) < 2 or len(f2[0]) < 2:
        return np.zeros((0, 2)), np.zeros((0, 2))
    knn = cv2.BFMatcher(cv2.NORM_L2).knnMatch(f1[1], f2[1], k=2)
    good = [m[0] for m in knn if len(m) == 2 and m[0].distance < ratio * m[1].distance]
    i = np.array([m.queryIdx for m in good], dtype=int)
    j = np.array([m.trainIdx for m in good], dtype=int)
    return f1[0][i], f2[0][j]


def _fundamental(x1, x2, rng):
    """``(F, inliers, rms, configuration, estimator)`` from ``selfcal.twoview``."""
    res = fundamental(x1, x2, rng=rng)
    return res.F, res.inliers, res.rms, str(res.configuration), "selfcal.twoview (MIN-DIST)"


def _epipolar_rms(F, x1, x2) -> float:
    """RMS of the symmetric point-to-epipolar-line distance, pixels."""
    a, b = homogeneous(x1), homogeneous(x2)
    l2 = a @ F.T
    l1 = b @ F
    r = np.einsum("ij,ij->i", b, l2)
    d2 = r**2 / (l2[:, 0] ** 2 + l2[:, 1] ** 2)
    d1 = r**2 / (l1[:, 0] ** 2 + l1[:, 1] ** 2)
    return float(np.sqrt(np.mean((d1 + d2) / 2))) if len(r) else float("nan")


def _angle_deg(R) -> float:
    return float(np.rad2deg(np.linalg.norm(rotvec_from_rotation(R))))


def _two_view(seq, console, quiet, rng) -> _Outcome:
    """SIFT matches and F for a few pairs of the moving sequence against the truth."""
    feats = _sift(seq.images)
    K = seq.K.K
    table = Table(title="Two-view geometry, moving camera (SIFT + ratio test) against the truth")
    for col in (
        "pair",
        "matches",
        "inliers",
        "correct",
        "rms est. F",
        "rms true F",
        "config",
        "rotation",
        "t dir.",
    ):
        table.add_column(col, justify="right")
    estimator, rms_true = "", []
    for i, j in _PAIRS:
        if j >= seq.n_views:
            continue
        x1, x2 = _match(feats[i], feats[j])
        if len(x1) < 8:
            table.add_row(f"{i}-{j}", str(len(x1)), "too few matches", *[""] * 6)
            continue
        F, inl, rms, config, estimator = _fundamental(x1, x2, rng)
        # A match is correct when the scene's depth carries x1 to within 2 px of x2.
        err = np.linalg.norm(seq.transfer(i, j, x1[inl]) - x2[inl], axis=1)
        correct = np.mean(np.nan_to_num(err, nan=np.inf) < 2.0)
        R_true, t_true = seq.relative_motion(i, j)
        E = K.T @ F @ K
        _, R_est, t_est, _ = cv2.recoverPose(E, x1[inl], x2[inl], K)
        cos_t = abs(float(t_est.ravel() @ t_true)) / np.linalg.norm(t_true)
        rms_true.append(_epipolar_rms(seq.fundamental(i, j), x1[inl], x2[inl]))
        table.add_row(
            f"{i}-{j}",
            str(len(x1)),
            str(int(inl.sum())),
            f"{100 * correct:.0f}%",
            f"{rms:.2f}",
            f"{rms_true[-1]:.2f}",
            config,
            f"{_angle_deg(R_est):.2f} / {_angle_deg(R_true):.2f}",
            f"{np.rad2deg(np.arccos(min(1.0, cos_t))):.2f}",
        )
    if not quiet:
        console.print(table)
        console.print(
            f"  F by {estimator}. correct: inliers that the true depth carries to within 2 px of their match; "
            "rms: symmetric epipolar distance (px) of the inliers to the estimated and to the true F; rotation: "
            "estimated / true angle (deg) and t dir.: translation direction error (deg), both from "
            "E = K^T F K with the true K."
        )
    worst = f"{max(rms_true):.2f} px" if rms_true else ""
    return _Outcome(
        [(f"F of {len(rms_true)} pairs, {estimator}", "", "", "", f"inliers to true F <= {worst}")]
    )


def _fmt(k) -> str:
    return f"f=({k.fx:.1f}, {k.fy:.1f}) c=({k.cx:.1f}, {k.cy:.1f})"


def _focal_error(est, truth) -> float:
    """Largest relative error of ``fx`` and ``fy``, percent."""
    return 100 * max(abs(est.fx - truth.fx) / truth.fx, abs(est.fy - truth.fy) / truth.fy)


def _row(path: str, est, truth) -> tuple:
    """``(path, estimate, truth, focal error, principal point error)`` of intrinsics against the truth."""
    pp = float(np.hypot(est.cx - truth.cx, est.cy - truth.cy))
    return (path, _fmt(est), _fmt(truth), f"{_focal_error(est, truth):.2f}%", f"{pp:.1f} px")


def _notes(res) -> list[str]:
    """Why the pipeline took its path, and its warnings, in words."""
    return [f"why: {r}" for r in res.reasons] + [f"warning: {w}" for w in res.warnings]


def _calibrate(seq, seed, truth_frames=None):
    """``selfcal.calibrate`` on the rendered images, with the truth set on the result's diagnostics."""
    res = calibrate(list(seq.images), progress=False, seed=seed, max_features=_MAX_FEATURES)
    truth = dataclasses.replace(res.diagnostics, truth=seq.K, truth_frames=truth_frames)
    return dataclasses.replace(res, diagnostics=truth)


def _moving(seq, seed) -> _Outcome:
    res = _calibrate(seq, seed)
    truth = res.diagnostics.truth
    return _Outcome(
        [_row(res.method, res.intrinsics, truth)], _notes(res), _focal_error(res.intrinsics, truth)
    )


def _rotating(seq, seed) -> _Outcome:
    res = _calibrate(seq, seed, truth_frames=tuple(seq.intrinsics))
    truth = res.diagnostics.truth_frames
    frames = res.frames or (res.intrinsics,) * len(truth)
    last = len(truth) - 1
    shown = {0: frames[0], last: frames[min(last, len(frames) - 1)]}
    rows = [_row(f"{res.method}, frame {k}", est, truth[k]) for k, est in shown.items()]
    worst = max(_focal_error(est, true) for est, true in zip(frames, truth, strict=False))
    return _Outcome(rows, _notes(res), worst)


def _fisheye(seq, seed) -> _Outcome:
    res = _calibrate(seq, seed)
    truth = res.diagnostics.truth
    rows = [_row(res.method, res.intrinsics, truth)]
    if res.distortion is not None:
        cx, cy = np.asarray(res.distortion.centre, dtype=float)
        err = f"{np.hypot(cx - truth.cx, cy - truth.cy):.1f} px"
        rows.append(
            ("distortion centre", f"({cx:.1f}, {cy:.1f})", f"({truth.cx:.1f}, {truth.cy:.1f})", "", err)
        )
    return _Outcome(rows, _notes(res), _focal_error(res.intrinsics, truth))


def _run_stage(stage, name, fn, summary, console, quiet) -> None:
    """Run one stage; a ``SelfCalError`` is the method's refusal (printed, the demo goes on)."""
    t0 = time.perf_counter()
    try:
        outcome = fn()
    except SelfCalError as exc:
        short = f"refused ({type(exc).__name__}, see below)"
        summary.rows.append((name, short, "", "", "", "", f"{time.perf_counter() - t0:.1f} s"))
        summary.refusals.append(f"{name}: {exc}")  # printed in full under the summary table
        return
    except Exception as exc:  # a bug in one stage must not hide the others' results
        summary.failed = True
        summary.rows.append((name, f"internal error: {type(exc).__name__}", "", "", "", "", ""))
        console.print(f"[red]{name}: internal error[/red] ({type(exc).__name__}): {exc}")
        return
    if outcome.focal_error is not None:
        summary.focal_errors[stage] = outcome.focal_error
    if not quiet:
        for note in outcome.notes:
            console.print(f"  {name}: {note}")
    for k, row in enumerate(outcome.rows):
        summary.rows.append(
            (name if k == 0 else "", *row, f"{time.perf_counter() - t0:.1f} s" if k == 0 else "")
        )


STAGES = ("two-view", "moving", "rotating", "fisheye")


@functools.lru_cache(maxsize=3)
def _sequence(seed: int, name: str):
    """The rendered sequence of a stage, each from its own stream of ``seed`` (a stage's scene does not depend
    on which other stages run); cached, so repeated demos in one process render once."""
    streams = np.random.SeedSequence(seed).spawn(3)
    if name == "moving":
        return moving_sequence(np.random.default_rng(streams[0]), n_views=5)
    if name == "rotating":
        return rotating_sequence(np.random.default_rng(streams[1]), n_views=6)
    return fisheye_sequence(np.random.default_rng(streams[2]), n_views=3)


def _describe(name, seq) -> str:
    if name == "rotating":
        f = [k.fx for k in seq.intrinsics]
        return f"rotating-zooming camera: {seq.n_views} views, focal {f[0]:.0f} -> {f[-1]:.0f} px (pan, tilt, zoom)"
    if name == "fisheye":
        return f"fisheye camera: {seq.n_views} views, 180 degree equidistant lens, true {_fmt(seq.K)}"
    return f"moving camera: {seq.n_views} views {seq.image_size[0]}x{seq.image_size[1]}, true {_fmt(seq.K)}"


def run_demo(
    seed: int = 0, quiet: bool = False, *, stages: tuple[str, ...] = STAGES, console: Console | None = None
) -> int:
    """Render known cameras, self-calibrate them and print estimate against truth.

    Parameters
    ----------
    seed : int, default 0
        Seed of the rendered scenes and of every random choice.
    quiet : bool, default False
        Print only the summary table.
    stages : tuple of str, default all of :data:`STAGES`
        ``"two-view"`` (SIFT, F, motion against the truth), ``"moving"``, ``"rotating"`` (zooming),
        ``"fisheye"`` (self-calibration of each sequence).
    console : rich.console.Console, optional
        Where to print (standard output, at least 120 columns wide when it is not a terminal).

    Returns
    -------
    int
        0 when every stage ran and each of the moving and rotating scenes that ran was answered within
        :data:`ACCURACY` (a refusal with a ``SelfCalError`` is printed with its reason and the demo goes on;
        the fisheye may be refused); 2 when the moving or the rotating scene was refused or missed its
        accuracy; 1 when a stage failed with an unexpected error.

    Examples
    --------
    >>> from selfcal.demo import run_demo
    >>> run_demo(seed=0, quiet=True, stages=("two-view",))  # doctest: +SKIP
    0
    >>> run_demo(stages=("moving", "everything"))
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: unknown demo stages ['everything']; choose from ('two-view', 'moving', 'rotating', 'fisheye')
    """
    unknown = [s for s in stages if s not in STAGES]
    if unknown:
        raise InputError(f"unknown demo stages {unknown}; choose from {STAGES}")
    if console is None:
        console = Console()
        if not console.is_terminal:
            console = Console(width=max(console.width, 120))
    summary = _Summary()
    scene = functools.partial(_sequence, seed)
    t0 = time.perf_counter()
    if not quiet:
        console.print("[bold]selfcal demo[/bold]: rendered views of a room with boxes, seen by known cameras")
    runs = {
        "two-view": ("two-view", lambda: _two_view(scene("moving"), console, quiet, seed)),
        "moving": ("moving camera", lambda: _moving(scene("moving"), seed)),
        "rotating": ("rotating + zoom", lambda: _rotating(scene("rotating"), seed)),
        "fisheye": ("fisheye", lambda: _fisheye(scene("fisheye"), seed)),
    }
    described = set()
    for stage in STAGES:
        if stage not in stages:
            continue
        seq_name = "moving" if stage == "two-view" else stage
        if not quiet and seq_name not in described:
            console.print("  " + _describe(seq_name, scene(seq_name)))
            described.add(seq_name)
        _run_stage(stage, *runs[stage], summary, console, quiet)
    table = Table(title=f"selfcal demo (seed {seed}): estimate against truth")
    for col in ("scene", "path", "estimate", "truth", "focal err", "pp err", "time"):
        table.add_column(col)
    for row in summary.rows:
        table.add_row(*row)
    console.print(table)
    for line in summary.refusals:
        console.print(f"[yellow]refused[/yellow], {line}")
    missed = []
    for stage, bound in ACCURACY.items():
        error = summary.focal_errors.get(stage)
        if stage in stages and (error is None or error > bound):
            got = "no answer" if error is None else f"focal error {error:.2f}%"
            missed.append(f"{runs[stage][0]}: {got}, the demo states {bound:g}%")
    for line in missed:
        console.print(f"[red]outside the stated accuracy[/red], {line}")
    status = " with errors" if summary.failed else " outside the stated accuracy" if missed else ""
    console.print(f"demo finished in {time.perf_counter() - t0:.1f} s{status}")
    return 1 if summary.failed else 2 if missed else 0
