"""``example_result``: a synthetic ``CalibrationResult`` with every optional field and diagnostic filled from the
Luong–Faugeras simulator, for previewing the report and exercising the writers without running a calibration."""

from __future__ import annotations

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from .._validate import as_rng
from ..camera import Intrinsics
from ..errors import InputError
from ..io.radial_fit import model_from_samples
from ..pipeline.result import CalibrationResult
from ..simulate.luong_faugeras import fundamental_from_motion, multi_view

__all__ = ["example_result"]


def _picture(size, pts: np.ndarray, colors: np.ndarray) -> np.ndarray:
    """A view: a soft gradient with a coloured disc at every visible point (consistent across views)."""
    w, h = size
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.dstack([200 - 60 * yy / h, 215 - 40 * xx / w, 230 - 30 * (xx + yy) / (w + h)]).astype(np.uint8)
    for p, c in zip(pts, colors, strict=True):
        if np.all(np.isfinite(p)):
            cv2.circle(
                img, (int(round(p[0])), int(round(p[1]))), 7, tuple(int(v) for v in c), -1, cv2.LINE_AA
            )
    return img


def example_result(kind: str = "moving", rng=None, *, noise: float = 0.5) -> CalibrationResult:
    """A plausible result of ``kind`` ``"moving"`` (poses, points, pairs with ``F``, Kruppa candidates, residuals,
    radial distortion, images) or ``"zoom"`` (a panning, zooming camera: per-frame intrinsics, rotations and
    its views, from which the report draws the mosaic), with the truth in ``diagnostics["truth"]``. The
    diagnostics use the keys ``selfcal.calibrate`` fills (pairs with ``F_inliers``, ``rms_per_view``, ``names``).

    Examples
    --------
    >>> r = example_result("zoom")
    >>> len(r.frames), r.configuration
    (6, 'PANORAMIC')
    """
    rng = as_rng(rng)
    size = (640, 480)
    truth = Intrinsics(820.0, 815.0, 318.0, 243.0)
    if kind == "zoom":
        frames = tuple(
            Intrinsics(truth.fx * s, truth.fy * s, truth.cx, truth.cy) for s in np.linspace(1, 1.8, 6)
        )
        est = tuple(
            Intrinsics(f.fx * (1 + rng.normal(0, 0.004)), f.fy * (1 + rng.normal(0, 0.004)), f.cx, f.cy)
            for f in frames
        )
        # A far scene (a wide picture seen by a reference camera) viewed by the camera panning while it zooms:
        # x_k ~ K_k R_k K_ref^-1 x_ref, R_k maps frame 0 to frame k.
        ref_size, f_ref = (2000, 900), 520.0
        wide = _picture(ref_size, rng.uniform([0, 0], ref_size, (500, 2)), rng.integers(30, 220, (500, 3)))
        K_ref = np.array([[f_ref, 0, ref_size[0] / 2], [0, f_ref, ref_size[1] / 2], [0, 0, 1.0]])
        rots = [Rotation.from_euler("y", a, degrees=True).as_matrix() for a in np.linspace(0, 25, 6)]
        thumbs = [
            cv2.warpPerspective(wide, f.K @ R @ np.linalg.inv(K_ref), size, flags=cv2.INTER_AREA)
            for f, R in zip(frames, rots, strict=True)
        ]
        return CalibrationResult(
            intrinsics=est[0],
            image_size=size,
            method="rotating: varying",
            configuration="PANORAMIC",
            covariance=np.diag([9.0, 9.0, 16.0, 16.0, 0.0]),
            stddev={"fx": 3.0, "fy": 3.0, "cx": 4.0, "cy": 4.0},
            frames=est,
            poses=tuple((R, np.zeros(3)) for R in rots),
            reasons=("5 of 5 pairs are PANORAMIC (a homography explains the matches)",),
            input={"kind": "video", "paths": ["zoom.mp4"], "used": [f"zoom.mp4#{k * 10}" for k in range(6)]},
            rms=0.42,
            diagnostics={
                "truth": frames[0],
                "truth_frames": frames,
                "frame_stddev": [{"fx": 3.0 * (1 + k / 3)} for k in range(6)],
                "thumbnails": thumbs,
                "residuals": np.abs(rng.normal(0, 0.4, 800)),
            },
        )
    if kind != "moving":
        raise InputError(f"kind must be 'moving' or 'zoom', got {kind!r}")
    sc = multi_view(rng, n_views=6, n_points=150, noise=noise, K=truth, image_size=size)
    V = len(sc.rotations)
    colors = rng.integers(30, 220, (len(sc.points), 3))
    thumbs = [_picture(size, sc.observations[v], colors) for v in range(V)]
    pairs = []
    for i in range(V - 1):
        j = i + 1
        both = np.all(np.isfinite(sc.observations[[i, j]]), axis=(0, 2))
        x1, x2 = sc.observations[i, both], sc.observations[j, both]
        n_out = max(2, len(x1) // 10)
        x2 = x2.copy()
        x2[:n_out] = rng.uniform([0, 0], size, (n_out, 2))
        R = sc.rotations[j] @ sc.rotations[i].T
        t = sc.translations[j] - R @ sc.translations[i]
        inl = np.ones(len(x1), bool)
        inl[:n_out] = False
        pairs.append(
            {
                "i": i,
                "j": j,
                "x1": x1,
                "x2": x2,
                "F": fundamental_from_motion(truth.K, truth.K, R, t),
                "configuration": "GENERAL",
                "F_inliers": inl,
            }
        )
    est = Intrinsics(*(truth.params + rng.normal(0, [3.0, 3.0, 2.5, 2.5, 0.0])))
    cands = [est] + [
        Intrinsics(*(truth.params * rng.uniform(0.6, 1.4, 5) * [1, 1, 1, 1, 0])) for _ in range(3)
    ]
    ru = np.linspace(1e-6, 0.75, 300)
    r = truth.fx * ru * (1 - 0.18 * ru**2 + 0.02 * ru**4)
    dist = model_from_samples(np.array([est.cx, est.cy]), np.r_[0.0, r], np.r_[truth.fx, r / ru])
    # What the lens would have made of the first view: each output pixel (radius r) samples radius fx ru.
    xx, yy = np.meshgrid(np.arange(size[0], dtype=np.float32), np.arange(size[1], dtype=np.float32))
    rr = np.hypot(xx - truth.cx, yy - truth.cy)
    scale = np.interp(rr, r, truth.fx * ru) / np.maximum(rr, 1e-6)
    distorted = cv2.remap(
        thumbs[0],
        (truth.cx + (xx - truth.cx) * scale).astype(np.float32),
        (truth.cy + (yy - truth.cy) * scale).astype(np.float32),
        cv2.INTER_LINEAR,
    )
    proj = np.einsum(
        "ij,vnj->vni",
        truth.K,
        np.einsum("vij,nj->vni", sc.rotations, sc.points) + sc.translations[:, None, :],
    )
    res = (proj[..., :2] / proj[..., 2:] - sc.observations).reshape(-1, 2)
    return CalibrationResult(
        intrinsics=est,
        image_size=size,
        method="moving: kruppa+global",
        configuration="GENERAL",
        covariance=np.diag([9.0, 9.0, 6.25, 6.25, 0.0]),
        stddev={"fx": 3.0, "fy": 3.0, "cx": 2.5, "cy": 2.5},
        poses=tuple((sc.rotations[v], sc.translations[v]) for v in range(V)),
        points=sc.points,
        distortion=dist,
        reasons=(
            f"{V - 1} of {V - 1} pairs are GENERAL: the camera moves",
            "Kruppa equations solved by continuation, then bundle adjustment",
        ),
        warnings=("img_07.jpg was skipped: the file is truncated", "skew was held at zero (zero_skew=True)"),
        input={"kind": "images", "paths": ["photos/"], "used": [f"img_{v:02d}.jpg" for v in range(V)]},
        rms=float(np.sqrt(np.nanmean(np.sum(res**2, axis=1)))),
        diagnostics={
            "truth": truth,
            "pairs": pairs,
            "thumbnails": thumbs,
            "kruppa_candidates": cands,
            "kruppa_residuals": [0.002, 0.9, 1.7, 3.1],
            "residuals": res,
            "observations": sc.observations,
            "colors": colors,
            "rms_per_view": np.sqrt(np.nanmean(np.sum(res.reshape(V, -1, 2) ** 2, axis=2), axis=1)),
            "names": [f"img_{v:02d}.jpg" for v in range(V)],
            "rectified": thumbs[0],
            "distorted": distorted,
        },
    )
