"""``track``: a rotating and zooming camera followed through a sequence. Frame-to-frame homographies (from
images via ORB features, or from given matches) are chained from an anchor frame, every ``window`` frames the
window is calibrated with :func:`selfcal.rotating.calibrate` and the last frame becomes the next anchor
(re-anchoring bounds the drift of the chain and keeps the memory constant in the number of frames).
Frames whose homography is unreliable (too few inliers, large transfer error, failed fit) are flagged with a
:class:`selfcal.reasons.Note` (the reason's code and words) and skipped; frames whose window cannot be calibrated
(degenerate rotations) are flagged too.

Convention: ``x_k ~ H x_{k-1}``; per-frame rotations are relative to frame 0 (or to the first frame of the
segment after a break), pan/tilt/roll as :mod:`selfcal.rotating.angles`.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np

from .._validate import as_point_pairs, as_rng, check_choice
from ..errors import InputError, SelfCalError
from ..reasons import Note, Reason
from ..records import Verdict
from ..twoview import homography as fit_homography
from .angles import pan_tilt_roll
from .calibration import MIN_HOMOGRAPHIES, MODELS, calibrate
from .lens_fit import LENS_OPTIONS, VARIATION_OPTIONS

__all__ = ["TrackResult", "track", "LENS_THRESHOLD_FACTOR"]

#: With a lens, the links' homography inlier threshold and RMS limit are this many times ``threshold`` and
#: ``max_rms``: a pinhole homography misfits the distorted periphery that the lens fit needs.
LENS_THRESHOLD_FACTOR = 3.0


@dataclass(frozen=True)
class TrackResult:
    """Per-frame estimates of a tracked rotating camera; ``F`` frames.

    Attributes
    ----------
    focal_lengths : (F, 2) ``(fx, fy)`` pixels (as :attr:`RotatingResult.focal_lengths`); NaN where the frame
        was not estimated.
    principal_points : (F, 2) ``(cx, cy)`` pixels; NaN where the frame was not estimated.
    angles : (F, 3) pan, tilt, roll in degrees relative to the first frame of the frame's segment.
    rotations : (F, 3, 3) the same as matrices (NaN where not estimated).
    reliable : (F,) bool: estimated and not flagged.
    flags : tuple of F ``None`` (a reliable frame) or :class:`selfcal.reasons.Note`: why the frame was flagged,
        with its code (``TOO_FEW`` matches, ``NO_OVERLAP``: too few inliers, ``INCONSISTENT``: a large transfer
        error or window RMS, ``IMPLAUSIBLE`` window, or the code of the window calibration's refusal).
    segment : (F,) int, increments where the chain broke and orientation restarted.
    inliers : (F,) int, inliers of the homography linking the frame to its predecessor (0 for frame 0).
    verdict : tuple of F :class:`selfcal.records.Verdict` of the window calibration that estimated the frame
        (``GOOD`` or ``WEAK``; ``IMPLAUSIBLE`` and ``INCONSISTENT`` windows are flagged unreliable), ``None``
        where none did.
    model : the camera model used per window.
    frame_lenses : tuple of F :class:`selfcal.lens.LensModel` (``PINHOLE`` with ``lens="none"``), each frame's
        lens from its window's maximum-likelihood fit; ``None`` where the frame was not estimated.
    """

    focal_lengths: np.ndarray
    principal_points: np.ndarray
    angles: np.ndarray
    rotations: np.ndarray
    reliable: np.ndarray
    flags: tuple
    segment: np.ndarray
    inliers: np.ndarray
    verdict: tuple
    model: str
    frame_lenses: tuple = ()

    @property
    def n_frames(self) -> int:
        return len(self.reliable)


def _is_match_pair(item) -> bool:
    return isinstance(item, (tuple, list)) and len(item) == 2 and np.ndim(item[0]) == 2


class _Features:
    """ORB keypoints and descriptors of one frame, matched by brute-force Hamming with cross-check."""

    def __init__(self, n_features):
        self.orb = cv2.ORB_create(nfeatures=n_features)
        self.matcher = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True)

    def detect(self, img):
        img = np.asarray(img)
        if img.ndim == 3:
            img = cv2.cvtColor(img.astype(np.uint8), cv2.COLOR_BGR2GRAY)
        elif img.ndim != 2:
            raise InputError(f"frames must be 2-D grey or 3-channel images, got shape {img.shape}")
        kp, des = self.orb.detectAndCompute(img.astype(np.uint8), None)
        pts = np.array([k.pt for k in kp], dtype=np.float64).reshape(-1, 2)
        return pts, des, img.shape[::-1]

    def match(self, a, b):
        if a[1] is None or b[1] is None:
            return np.zeros((0, 2)), np.zeros((0, 2))
        m = self.matcher.match(a[1], b[1])
        i = np.array([x.queryIdx for x in m], dtype=int)
        j = np.array([x.trainIdx for x in m], dtype=int)
        return a[0][i], b[0][j]


def _refusal(exc: SelfCalError, words: str) -> Note:
    """A flag from a refusal: its code and parameters (``OTHER`` for an error without a code)."""
    return Note(getattr(exc, "code", Reason.OTHER), f"{words}: {exc}", getattr(exc, "parameters", ()))


def _link(x1, x2, *, threshold, min_inliers, min_inlier_ratio, max_rms, rng, homography):
    """Frame-to-frame homography ``x2 ~ H x1``: ``(H, n_inliers, flag, (x1, x2) of the inliers)``; flag is None
    when reliable."""
    if len(x1) < max(min_inliers, 4):
        return (
            None,
            len(x1),
            Note(Reason.TOO_FEW, f"{len(x1)} matches, at least {max(min_inliers, 4)} needed"),
            None,
        )
    if homography == "opencv":
        H, mask = cv2.findHomography(x1, x2, cv2.USAC_MAGSAC, threshold)
        if H is None:
            return None, 0, Note(Reason.NO_OVERLAP, "no homography found"), None
        inl = mask.ravel().astype(bool)
        y = cv2.perspectiveTransform(x1[inl].reshape(-1, 1, 2), H).reshape(-1, 2)
        rms = float(np.sqrt(np.mean(np.sum((y - x2[inl]) ** 2, axis=1)))) if inl.any() else np.inf
    else:
        try:
            r = fit_homography(x1, x2, robust=True, threshold=threshold, rng=rng, classify=False)
        except SelfCalError as exc:
            return None, 0, _refusal(exc, "homography failed"), None
        H, inl, rms = r.H, r.inliers, r.rms
    n = int(inl.sum())
    if n < min_inliers or n < min_inlier_ratio * len(x1):
        return (
            None,
            n,
            Note(
                Reason.NO_OVERLAP,
                f"{n} homography inliers of {len(x1)} matches, at least {min_inliers} and {min_inlier_ratio:.0%} "
                "needed",
            ),
            None,
        )
    if not rms <= max_rms:
        return (
            None,
            n,
            Note(Reason.INCONSISTENT, f"homography transfer RMS {rms:.2f} px exceeds {max_rms} px"),
            None,
        )
    return H / np.linalg.norm(H), n, None, (x1[inl], x2[inl])


def track(
    source: Iterable,
    *,
    image_size: tuple[int, int] | None = None,
    model: str = "shared-pp-known-aspect",
    aspect: float = 1.0,
    window: int = 5,
    min_inliers: int = 20,
    min_inlier_ratio: float = 0.5,
    max_rms: float = 2.0,
    threshold: float = 1.5,
    homography: str = "opencv",
    refine: str = "transfer",
    n_features: int = 2000,
    rng=None,
    lens: str = "none",
    lens_variation: str = "auto",
) -> TrackResult:
    """Per-frame focal length, principal point and pan/tilt/roll of a rotating (zooming) camera over a sequence.

    Parameters
    ----------
    source : iterable of frames (8-bit 2-D grey or BGR images, all the same size) or of frame-to-frame matches
        ``(x_prev, x_cur)`` (each (M, 2) pixels, ``F - 1`` pairs for ``F`` frames). Consumed once, streaming.
    image_size : ``(width, height)``; required with matches, taken from the frames otherwise.
    model : camera model of each window, see :func:`selfcal.rotating.calibrate` (default
        ``"shared-pp-known-aspect"``, the broadcast zoom lens; ``"varying"`` frees the principal point per frame).
    aspect : ``fx / fy`` for ``"shared-pp-known-aspect"``.
    window : homographies per calibration window (default 5; at least what the model needs).
    min_inliers, min_inlier_ratio, max_rms : a link with fewer inliers (or a smaller fraction of its matches
        inliers) or a larger transfer RMS (pixels) is unreliable.
    threshold : inlier threshold of the robust homography fit, pixels.
    homography : ``"opencv"`` (default: ``cv2.findHomography`` with USAC_MAGSAC, fast enough for video rate) or
        ``"selfcal"`` (:func:`selfcal.twoview.homography`, Sampson-refined; the same per-frame focal accuracy
        on the benchmark's zoom at about a third of the speed).
    refine : refinement of each window, ``"transfer"`` (default) or ``"none"`` (eq. 8 only, faster, less
        accurate); see :func:`selfcal.rotating.calibrate`.
    n_features : ORB features per frame when frames are given.
    rng : seed of the robust sampler.
    lens : ``"none"`` (default: a pinhole, each window by ``refine``) or a lens of
        :func:`selfcal.rotating.calibrate` (``"auto"``, ``"k1"``, ...): each window is then refined by maximum
        likelihood on its links' inlier matches with the lens, ``k1`` following the zoom as ``lens_variation``
        says (``"auto"``: chosen by the evidence), and every frame gets its lens (``frame_lenses``). The links'
        inliers are then taken within :data:`LENS_THRESHOLD_FACTOR` times ``threshold``: a pinhole homography
        misfits the distorted periphery that the lens fit needs.
    lens_variation : see :func:`selfcal.rotating.calibrate`.

    Returns
    -------
    TrackResult

    Raises
    ------
    InputError
        An empty source, matches without ``image_size``, frames of different sizes, bad options (a window
        shorter than the model needs...). Unreliable links and windows that cannot be calibrated do not
        raise: their frames are flagged (``TrackResult.flags``).

    Examples
    --------
    >>> from selfcal.simulate import zoom_sequence
    >>> from selfcal.rotating import track
    >>> seq = zoom_sequence(0, n_frames=11, noise=0.3)
    >>> pairs = [seq.matches(k - 1, k) for k in range(1, seq.n_frames)]
    >>> res = track(pairs, image_size=seq.image_size)
    >>> bool(res.reliable.all()), res.focal_lengths.shape
    (True, (11, 2))

    The per-frame-principal-point model needs four homographies per window:

    >>> track(pairs, image_size=seq.image_size, model="varying", window=3)
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: window must hold at least 4 homographies for model 'varying', got 3
    """
    check_choice(model, MODELS, "model")
    check_choice(lens, LENS_OPTIONS, "lens")
    check_choice(lens_variation, VARIATION_OPTIONS, "lens_variation")
    if refine not in ("transfer", "none"):
        raise InputError(f"refine must be 'transfer' or 'none', got {refine!r}")
    if homography not in ("selfcal", "opencv"):
        raise InputError(f"homography must be 'selfcal' or 'opencv', got {homography!r}")
    need = MIN_HOMOGRAPHIES[model]
    if int(window) < need:
        raise InputError(f"window must hold at least {need} homographies for model {model!r}, got {window}")
    rng = as_rng(rng)
    with_lens = lens != "none"
    opts = dict(
        threshold=threshold * (LENS_THRESHOLD_FACTOR if with_lens else 1.0),
        min_inliers=min_inliers,
        min_inlier_ratio=min_inlier_ratio,
        max_rms=max_rms * (LENS_THRESHOLD_FACTOR if with_lens else 1.0),
    )
    opts.update(rng=rng, homography=homography)
    focal, pp, rots, flag, seg, inl, verdict, lenses = [], [], [], [], [], [], [], []

    # The current window: frame indices, chained homographies from its anchor (frame indices[0]) and the links'
    # inlier matches.
    state = {"idx": [], "H": [], "M": [], "R_anchor": np.eye(3), "segment": 0, "prev": None}

    def new_frame(k, note, n_inl):
        focal.append(np.full(2, np.nan))
        pp.append(np.full(2, np.nan))
        rots.append(np.full((3, 3), np.nan))
        flag.append(note)
        seg.append(state["segment"])
        inl.append(n_inl)
        verdict.append(None)
        lenses.append(None)

    def flush(final=False):
        idx, Hs, M, R_anchor = state["idx"], state["H"], state["M"], state["R_anchor"]
        fresh = len(idx)  # frames of this window not estimated yet: idx[1:] (and idx[0] at a segment start)
        if final and 0 < len(Hs) < window and state["prev"] is not None:
            # A short last window: prepend the previous window so the calibration sees enough rotation.
            p_idx, p_H, p_M, p_R = state["prev"]
            Hs = p_H + [H @ p_H[-1] for H in Hs]
            idx, M, R_anchor = p_idx + idx[1:], p_M + M, p_R
        if not Hs or len(Hs) < (need if final else window):
            for k in idx[1:]:
                if flag[k] is None:
                    flag[k] = Note(
                        Reason.TOO_FEW, f"too few frames in the window for model {model!r} (needs {need + 1})"
                    )
            return
        kw = dict(refine=refine)
        if with_lens:  # the links' matches, window-local frames j -> j + 1
            kw = dict(
                refine="ml",
                matches={(j, j + 1): m for j, m in enumerate(M)},
                lens=lens,
                lens_variation=lens_variation,
            )
        try:
            res = calibrate(Hs, model=model, image_size=size, aspect=aspect, **kw)
        except SelfCalError as exc:
            for k in idx:
                if flag[k] is None:
                    flag[k] = _refusal(exc, "window calibration failed")
            state.update(
                idx=[idx[-1]], H=[], M=[], R_anchor=np.eye(3), segment=state["segment"] + 1, prev=None
            )
            return
        bad = res.verdict in (Verdict.IMPLAUSIBLE, Verdict.INCONSISTENT)
        for j, k in enumerate(idx):
            if j < len(idx) - fresh + 1 and np.isfinite(focal[k]).all():
                continue  # estimated by the previous window
            verdict[k] = res.verdict
            if bad and flag[k] is None:
                code = Reason.IMPLAUSIBLE if res.verdict is Verdict.IMPLAUSIBLE else Reason.INCONSISTENT
                flag[k] = Note(code, f"window calibration is {res.verdict.name}: {res.warnings[0]}")
            K = res.intrinsics[j]
            focal[k] = np.array([K.fx, K.fy])
            pp[k] = np.array([K.cx, K.cy])
            rots[k] = res.rotations[j] @ R_anchor
            lenses[k] = res.frame_lenses[j]
        state.update(prev=(idx, Hs, M, R_anchor), idx=[idx[-1]], H=[], M=[], R_anchor=rots[idx[-1]])

    size = None if image_size is None else tuple(int(v) for v in image_size)
    features = None
    prev = None  # last reliable frame: its features (frames) or nothing (matches)
    it = iter(source)
    first = next(it, None)
    if first is None:
        raise InputError("source is empty: give frames or frame-to-frame matches")
    use_matches = _is_match_pair(first)
    if use_matches:
        if size is None:
            raise InputError("image_size is required when tracking from matches")
        new_frame(0, None, 0)
        items = [first]
    else:
        features = _Features(n_features)
        prev = features.detect(first)
        size = size or tuple(prev[2])
        new_frame(0, None, 0)
        items = []
    state["idx"] = [0]
    k = 0
    for item in _chain(items, it):
        k += 1
        if use_matches:
            if not _is_match_pair(item):
                raise InputError(f"source item {k - 1} is not a (x_prev, x_cur) pair of (M, 2) arrays")
            x1, x2 = as_point_pairs(item[0], item[1])
            H, n, why, kept = _link(x1, x2, **opts)
            if H is None:
                # Matches cannot skip a frame: the chain breaks and this frame anchors a new segment.
                flush(final=True)
                state.update(idx=[k], H=[], M=[], R_anchor=np.eye(3), segment=state["segment"] + 1, prev=None)
                new_frame(
                    k,
                    Note(
                        why.code,
                        f"chain broken before this frame ({why}); orientation restarts here",
                        why.parameters,
                    ),
                    n,
                )
                continue
        else:
            cur = features.detect(item)
            if tuple(cur[2]) != size:
                raise InputError(f"frame {k} has size {tuple(cur[2])}, the sequence {size}")
            x1, x2 = features.match(prev, cur)
            H, n, why, kept = _link(x1, x2, **opts)
            if H is not None:
                prev = cur
        new_frame(k, why, n)
        if H is None:
            continue  # flagged; with frames the next one is matched against the last reliable frame
        last = state["H"][-1] if state["H"] else np.eye(3)
        state["idx"].append(k)
        state["H"].append(H @ last)
        state["M"].append(kept)
        if len(state["H"]) >= window:
            flush()
    flush(final=True)
    focal, pp, rots = np.array(focal), np.array(pp), np.array(rots)
    unflagged = np.array([f is None for f in flag])
    reliable = np.isfinite(focal).all(axis=1) & unflagged
    for k in np.flatnonzero(~np.isfinite(focal).all(axis=1) & unflagged):
        flag[k] = Note(Reason.TOO_FEW, "not calibrated: no window with enough frames holds it")
    angles = np.full((len(rots), 3), np.nan)
    good = np.isfinite(rots).all(axis=(1, 2))
    if good.any():
        angles[good] = pan_tilt_roll(rots[good])
    return TrackResult(
        focal,
        pp,
        angles,
        rots,
        reliable,
        tuple(flag),
        np.array(seg),
        np.array(inl),
        tuple(verdict),
        model,
        tuple(lenses),
    )


def _chain(first_items, rest):
    yield from first_items
    yield from rest
