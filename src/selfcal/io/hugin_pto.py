"""``panorama.pto``: a rotating (and zooming) camera's calibration as a Hugin / PanoTools project, so that a
panorama can be stitched (``nona``, ``hugin_executor``, or Hugin's window) from selfcal's rotations and lens
without re-estimating them.

The file: a ``p`` line (an equirectangular panorama, ``f2``, 360 x 180 degrees, about one pixel per pixel of the
longest focal length), then one ``i`` line per posed image, ``w h f0 v y p r a b c d e n"name"``, then ``c``
lines, the matches selfcal's homographies kept (at most :data:`CONTROL_POINTS` a pair), for Hugin to re-optimise
from if one wishes. The mapping, checked against Hugin's ``pano_trafo``:

- pixels: PanoTools' image centre is ``((w - 1) / 2, (h - 1) / 2)`` in selfcal's (and OpenCV's) pixel convention,
  and ``d, e`` shift the optical centre from it: ``d = cx - (w - 1) / 2``, ``e = cy - (h - 1) / 2``;
- ``f0`` (rectilinear) and ``v``, the horizontal field of view in degrees, ``v = 2 atan(w / (2 f))``. PanoTools'
  pixels are square: ``f = sqrt(fx fy)``, and a camera whose ``fx`` and ``fy`` differ by more than
  :data:`ASPECT_SIGMAS` times their combined standard deviation is refused;
- ``y p r``: with the world axes x right, y down, z forward (selfcal's first camera) and the panorama's
  longitude ``atan2(x, z)`` and latitude ``atan2(-y, hypot(x, z))``, PanoTools turns image ``i``'s camera into
  the world by ``Ry(yaw) Rx(pitch) Rz(roll)``, which is ``R_i^T`` for selfcal's ``x ~ K R_i X``: yaw, pitch,
  roll are the intrinsic ``YXZ`` Euler angles of ``R_i^T``;
- ``a b c``: PanoTools' radial lens maps an ideal radius ``u`` (pixels) to ``u (a rho^3 + b rho^2 + c rho +
  d0)`` with ``rho = u / R``, ``R`` half the smaller image side (PanoTools' normalisation) and ``d0 = 1 - a - b
  - c`` (the radius ``R`` is kept). OpenCV's ``1 + k1 r^2 + ...`` on the normalised radius ``r = u / f`` has
  no ``d0`` freedom, so the ideal image's focal ``f_p`` (and with it ``v``) changes too: for a ``k1`` alone,
  ``b = k1 (R / f)^2 / s^3`` and ``d0 = 1 / s`` with ``f_p = s f`` and ``s^3 - s^2 = k1 (R / f)^2``, exact.
  ``k2``, ``k3`` and a general ``result.distortion`` (about its centre, taken as the principal point) have no
  exact PanoTools form: ``f_p, a, b, c`` are fitted in least squares over the image's radii, the fit's rms and
  largest error stated in a comment, and a fit worse than :data:`FIT_TOLERANCE_PX` anywhere is refused.

A moving camera has no panorama: its result (any camera centre off the first one's, or no poses) is refused
(:class:`FormatRefused`), and so is a skew.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.spatial.transform import Rotation

from ..camera import Intrinsics
from ..distortion.sampling import sample_radial
from ..lens import distort
from ..records import CalibrationResult, Configuration
from ..report.views import posed_views, radial_lens
from .atomic import write_atomically
from .calibration_json import checked_poses, pose_names
from .formats import FormatRefused, refuse_skew

__all__ = [
    "HUGIN_FILE",
    "ASPECT_SIGMAS",
    "FIT_TOLERANCE_PX",
    "CONTROL_POINTS",
    "panotools_angles",
    "panotools_radial",
    "hugin_pto_text",
    "write_hugin_pto",
]

#: The file name :func:`selfcal.io.write_outputs` gives it.
HUGIN_FILE = "panorama.pto"
#: fx and fy may differ by this many combined standard deviations before square pixels are refused.
ASPECT_SIGMAS = 3.0
#: The largest error (pixels of image radius) a fitted PanoTools lens may make anywhere in the image.
FIT_TOLERANCE_PX = 0.5
#: At most this many control points per pair of images (evenly spaced through its inlier matches).
CONTROL_POINTS = 30


def panotools_angles(R) -> tuple[float, float, float]:
    """PanoTools' ``(yaw, pitch, roll)`` in degrees of the image whose selfcal rotation is ``R`` (``x ~ K R X``).

    >>> yaw = Rotation.from_euler("y", 30, degrees=True).as_matrix()   # the camera turned 30 degrees right
    >>> [round(a, 6) for a in panotools_angles(yaw.T)]
    [30.0, 0.0, 0.0]
    """
    yaw, pitch, roll = Rotation.from_matrix(np.asarray(R, dtype=np.float64).T).as_euler("YXZ", degrees=True)
    return float(yaw), float(pitch), float(roll)


def panotools_radial(
    r_n, r_d, focal: float, half_side: float
) -> tuple[float, tuple[float, float, float], np.ndarray]:
    """PanoTools' ``(f_p, (a, b, c), errors)`` that best maps the ideal normalised radii ``r_n`` to the image
    radii ``r_d`` (pixels): ``r_d ~ u (a rho^3 + b rho^2 + c rho + 1 - a - b - c)``, ``u = f_p r_n``,
    ``rho = u / half_side``; ``errors`` are the residuals in pixels.

    Examples
    --------
    A ``k1`` alone is exact: ``f_p = s f`` with ``s^3 - s^2 = k1 (R / f)^2`` (the module's docstring):

    >>> r_n = np.linspace(0.0, 0.6, 50)
    >>> f_p, (a, b, c), err = panotools_radial(r_n, 500 * r_n * (1 - 0.1 * r_n**2), 500.0, 240.0)
    >>> s = f_p / 500
    >>> round(s**3 - s**2, 6), round(-0.1 * (240 / 500) ** 2, 6), round(a, 6), round(c, 6)
    (-0.02304, -0.02304, 0.0, 0.0)
    >>> bool(np.abs(err).max() < 1e-6)
    True
    """
    r_n = np.asarray(r_n, dtype=np.float64)
    r_d = np.asarray(r_d, dtype=np.float64)

    def solve(f_p: float):
        u = f_p * r_n
        rho = u / half_side
        A = np.column_stack([u * (rho**3 - 1), u * (rho**2 - 1), u * (rho - 1)])
        abc = np.linalg.lstsq(A, r_d - u, rcond=None)[0]
        return abc, A @ abc + u - r_d

    best = minimize_scalar(
        lambda f_p: float(np.sum(solve(f_p)[1] ** 2)),
        bounds=(0.5 * focal, 2.0 * focal),
        method="bounded",
        options={"xatol": 1e-9 * focal},
    )
    abc, err = solve(float(best.x))
    abc = np.where(np.abs(abc) < 1e-12, 0.0, abc)
    return float(best.x), (float(abc[0]), float(abc[1]), float(abc[2])), err


def _number(x: float) -> str:
    """``x`` to 9 significant digits (PanoTools reads doubles), ``0`` for what rounds to zero (no ``-0``)."""
    text = f"{x:.9g}"
    return "0" if float(text) == 0.0 else text


def _square_focal(k: Intrinsics, sd: dict | None) -> float:
    """``sqrt(fx fy)``, or ``FormatRefused`` when fx and fy differ beyond their uncertainty."""
    sd = sd or {}
    sigma = float(np.hypot(sd.get("fx", 0.0), sd.get("fy", 0.0)))
    if abs(k.fx - k.fy) > max(ASPECT_SIGMAS * sigma, 1e-9 * k.fx):
        raise FormatRefused(
            "hugin",
            f"PanoTools' pixels are square, and fx {k.fx:.2f} and fy {k.fy:.2f} px differ by more than "
            f"{ASPECT_SIGMAS:g} standard deviations ({sigma:.2f} px combined); calibrate with --aspect 1",
            parameters=("fx", "fy"),
        )
    return float(np.sqrt(k.fx * k.fy))


def _lens_line(result: CalibrationResult, k: Intrinsics, f: float, w: int, h: int):
    """``(f_p, (a, b, c), comment)`` of one image: no lens, ``result.lens`` or ``result.distortion``."""
    lens = radial_lens(result)
    if lens is None and result.distortion is None:
        return f, (0.0, 0.0, 0.0), None
    corner = float(np.max(np.hypot([k.cx, w - 1 - k.cx], [k.cy, h - 1 - k.cy])))
    if lens is not None:
        r_n = np.linspace(0.0, corner / f, 200)
        r_d = f * distort(np.column_stack([r_n, 0 * r_n]), lens)[:, 0]
        what = f"lens {lens.model} {dict(zip(lens.names, lens.params, strict=True))}"
    else:
        radii, values = sample_radial(result.distortion, (w, h))
        r_d, r_n = radii, radii / values
        what = "selfcal's radial model (about its centre, taken as the principal point)"
    f_p, abc, err = panotools_radial(r_n, r_d, f, min(w, h) / 2.0)
    worst = float(np.max(np.abs(err)))
    if worst > FIT_TOLERANCE_PX:
        raise FormatRefused(
            "hugin",
            f"PanoTools' a, b, c hold {what} to {worst:.2f} px at worst (over {FIT_TOLERANCE_PX:g} px): "
            "opencv.yaml and camera_info.yaml hold it exactly",
            parameters=("distortion",),
        )
    rms = float(np.sqrt(np.mean(err**2)))
    return f_p, abc, f"{what} as PanoTools a b c: rms {rms:.2g} px, at worst {worst:.2g} px"


def _control_points(result: CalibrationResult, n_images: int) -> list[str]:
    """``c`` lines of the homography inliers of every pair of posed images (image numbers as in the file)."""
    views = posed_views(result) or list(range(n_images))
    index = {v: n for n, v in enumerate(views)}
    lines = []
    for pair in result.diagnostics.pairs:
        inl = pair.H_inliers
        if pair.i not in index or pair.j not in index or inl is None:
            continue
        if pair.configuration not in (Configuration.PANORAMIC, Configuration.PLANAR):
            continue
        rows = np.flatnonzero(inl)
        rows = rows[np.unique(np.linspace(0, len(rows) - 1, min(CONTROL_POINTS, len(rows))).astype(int))]
        for x1, x2 in zip(pair.x1[rows], pair.x2[rows], strict=True):
            lines.append(
                f"c n{index[pair.i]} N{index[pair.j]} x{x1[0]:.4f} y{x1[1]:.4f} X{x2[0]:.4f} Y{x2[1]:.4f} t0"
            )
    return lines


def hugin_pto_text(result: CalibrationResult) -> str:
    """The Hugin project of a rotating camera's ``result`` (see the module's docstring).

    Examples
    --------
    >>> from selfcal import Intrinsics
    >>> from selfcal.records import CalibrationResult, Configuration
    >>> turn = Rotation.from_euler("y", 20, degrees=True).as_matrix()
    >>> r = CalibrationResult(Intrinsics(500, 500, 321.5, 239.5), (640, 480), "rotating", Configuration.PANORAMIC,
    ...                       poses=((np.eye(3), np.zeros(3)), (turn.T, np.zeros(3))))
    >>> [ln.split(' n"')[0] for ln in hugin_pto_text(r).splitlines() if ln.startswith("i ")]
    ['i w640 h480 f0 v65.2384861 y0 p0 r0 a0 b0 c0 d2 e0', 'i w640 h480 f0 v65.2384861 y20 p0 r0 a0 b0 c0 d2 e0']

    A moving camera has no panorama:

    >>> hugin_pto_text(CalibrationResult(Intrinsics(500, 500, 320, 240), (640, 480), "moving",
    ...                Configuration.GENERAL, poses=((np.eye(3), np.zeros(3)), (np.eye(3), np.ones(3)))))
    Traceback (most recent call last):
    ...
    selfcal.io.formats.FormatRefused: hugin: a panorama is stitched from images taken about one centre, ...
    """
    refuse_skew(result, "hugin")
    poses = checked_poses(result)
    moved = max((float(np.linalg.norm(t)) for _, t in poses), default=0.0)
    if not poses or moved > 0.0:
        raise FormatRefused(
            "hugin",
            "a panorama is stitched from images taken about one centre, and this result "
            + (
                f"has camera centres that move (|t| up to {moved:.3g}; method {result.method!r})"
                if poses
                else "has no poses"
            )
            + ": transforms.json (--format nerfstudio) and the COLMAP model hold a moving camera",
            parameters=("poses",),
        )
    w, h = (int(v) for v in result.image_size)
    frames = list(result.frames) if result.frames is not None else [result.intrinsics] * len(poses)
    if len(frames) != len(poses):
        frames = [result.intrinsics] * len(poses)
    frame_sd = result.diagnostics.frame_stddev
    if frame_sd is None or len(frame_sd) != len(frames):
        frame_sd = [result.stddev] * len(frames)
    images, notes = [], []
    for n, ((R, _), k, name, sd) in enumerate(zip(poses, frames, pose_names(result), frame_sd, strict=True)):
        f = _square_focal(k, sd)
        f_p, (a, b, c), note = _lens_line(result, k, f, w, h)
        if note is not None and not notes:
            notes.append(f"# {note}")
        v = float(np.degrees(2.0 * np.arctan(w / (2.0 * f_p))))
        yaw, pitch, roll = panotools_angles(R)
        d, e = k.cx - (w - 1) / 2.0, k.cy - (h - 1) / 2.0
        values = {"v": v, "y": yaw, "p": pitch, "r": roll, "a": a, "b": b, "c": c, "d": d, "e": e}
        notes.append(f"# image {n}: fx {k.fx:.4f} fy {k.fy:.4f} cx {k.cx:.4f} cy {k.cy:.4f} px")
        images.append(f'i w{w} h{h} f0 {" ".join(key + _number(x) for key, x in values.items())} n"{name}"')
    side = int(2 * round(np.pi * max(k.fx for k in frames)))
    lines = [
        "# hugin project file",
        "#hugin_ptoversion 2",
        f"# selfcal {result.method} calibration: rotations, focal lengths and lens; pixels as OpenCV's",
        f'p f2 w{side} h{side // 2} v360 E0 R0 n"TIFF_m c:LZW"',
        "m i0",
        *notes,
        *images,
        "# control points: the inlier matches of selfcal's homographies",
        *_control_points(result, len(poses)),
    ]
    return "\n".join(lines) + "\n"


def write_hugin_pto(result: CalibrationResult, path, *, force: bool = False) -> Path:
    """Write ``panorama.pto`` atomically (refuses to overwrite unless ``force``)."""
    return write_atomically({Path(path): hugin_pto_text(result)}, force=force)[0]
