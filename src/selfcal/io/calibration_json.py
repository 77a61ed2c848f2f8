"""``calibration.json``: the versioned schema ``selfcal.calibration/1`` — writer (``calibration_to_dict``,
``write_calibration``) and validating reader (``read_calibration``) of a ``CalibrationResult``.

Layout (every number finite; ``null`` or absent where a field is unknown)::

    {"schema": "selfcal.calibration/1", "selfcal_version": str,
     "conventions": {...},                      # pixel origin, camera mapping x ~ K (R X + t)
     "image_size": {"width": int, "height": int},
     "intrinsics": {"fx", "fy", "cx", "cy", "skew"},      # a zooming camera: its first frame
     "covariance": {"parameters": ["fx", "fy", "cx", "cy", "skew"], "matrix": 5x5} | null,
     "stddev": {name: float},                   # parameters held fixed are absent
     "frames": [{"fx", ...}, ...] | null,       # per-frame intrinsics of a zooming camera
     "distortion": {"model", "center": [x, y], "radii": [...], "f": [...], "coefficients": [...],
                    "native": {...},            # RadialModel.to_dict() when the model has one
                    "opencv": {"model", "coefficients", "rms_px", "max_px"}} | null,
     "poses": [{"image": str, "R": 3x3, "t": [3]}, ...] | null,
     "method": str, "configuration": str, "reasons": [str], "warnings": [str], "rms": float | null,
     "input": {...}}
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import numpy as np

from ..camera import Intrinsics
from ..errors import InputError, SelfCalError
from ..pipeline.result import PARAMETER_NAMES, CalibrationResult
from .atomic import write_atomically
from .radial_fit import OPENCV_NAMES, best_opencv, model_from_samples, radial_model, sample_radial

__all__ = [
    "SCHEMA",
    "calibration_to_dict",
    "calibration_to_json",
    "write_calibration",
    "read_calibration",
    "checked_poses",
]

SCHEMA = "selfcal.calibration/1"
CONVENTIONS = {
    "pixel": "OpenCV: the centre of the top-left pixel is (0, 0)",
    "camera": "x ~ K (R X + t), K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]], R and t map world to camera",
    "distortion": "a pixel x at distance r from center back-projects to the ray [x - center, f(r)] (f up to scale)",
}


def image_names(result: CalibrationResult, n: int) -> list[str]:
    """Names of the ``n`` used frames: ``result.input["used"]`` when it has ``n`` entries, else ``frame_0000``..."""
    used = list((result.input or {}).get("used") or ())
    if len(used) == n:
        return [Path(str(u)).name for u in used]
    return [f"frame_{i:04d}" for i in range(n)]


def _jsonable(value, where: str):
    """Plain JSON types from numpy scalars/arrays, paths, tuples; ``InputError`` on NaN or unknown objects."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist(), where)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(value):
            raise InputError(f"{where} is not finite ({value}): refusing to write it")
        return float(value)
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    raise InputError(f"{where} has a value of type {type(value).__name__} that has no JSON form")


def _distortion_dict(result: CalibrationResult) -> dict | None:
    if result.distortion is None:
        return None
    m = radial_model(result.distortion)
    radii, values = sample_radial(m, result.image_size)
    out = {"model": m.kind, "center": m.center, "radii": radii, "f": values}
    if m.coeffs is not None:
        out["coefficients"] = m.coeffs
    out["native"] = m.to_dict()  # the model's own representation, read back exactly
    best = best_opencv(m, result.intrinsics.fx)
    out["opencv"] = {
        "model": OPENCV_NAMES[best.kind],
        "coefficients": best.coeffs,
        "rms_px": best.rms,
        "max_px": best.max_error,
    }
    return out


def calibration_to_dict(result: CalibrationResult) -> dict:
    """The ``selfcal.calibration/1`` document of ``result`` (plain JSON types; raises ``InputError`` on NaN).

    Examples
    --------
    >>> from selfcal import Intrinsics
    >>> from selfcal.pipeline import CalibrationResult
    >>> r = CalibrationResult(Intrinsics(800, 800, 320, 240), (640, 480), "moving: kruppa", "GENERAL")
    >>> d = calibration_to_dict(r)
    >>> d["schema"], d["intrinsics"]["fx"], d["image_size"]
    ('selfcal.calibration/1', 800.0, {'width': 640, 'height': 480})
    """
    from .. import __version__

    if not isinstance(result, CalibrationResult):
        raise InputError(f"expected a CalibrationResult, got {type(result).__name__}")
    w, h = (int(v) for v in result.image_size)
    cov = None
    if result.covariance is not None:
        cov = {"parameters": list(PARAMETER_NAMES), "matrix": np.asarray(result.covariance, dtype=np.float64)}
    poses = None
    if result.poses is not None:
        names = image_names(result, len(result.poses))
        poses = [{"image": n, "R": R, "t": t} for n, (R, t) in zip(names, checked_poses(result), strict=True)]
    doc = {
        "schema": SCHEMA,
        "selfcal_version": __version__,
        "conventions": CONVENTIONS,
        "image_size": {"width": w, "height": h},
        "intrinsics": result.intrinsics.to_dict(),
        "K": result.intrinsics.K,
        "covariance": cov,
        "stddev": dict(result.stddev or {}),
        "frames": None if result.frames is None else [f.to_dict() for f in result.frames],
        "distortion": _distortion_dict(result),
        "poses": poses,
        "method": result.method,
        "configuration": result.configuration,
        "reasons": list(result.reasons),
        "warnings": list(result.warnings),
        "rms": result.rms,
        "input": dict(result.input or {}),
    }
    return _jsonable(doc, "result")


_NUMBER_LIST = re.compile(r"\[\s+([-+0-9.eE]+(?:,\s+[-+0-9.eE]+)*)\s+\]")


def calibration_to_json(result: CalibrationResult) -> str:
    """``calibration_to_dict`` as indented JSON text, each list of numbers on one line (matrix rows stay rows)."""
    text = json.dumps(calibration_to_dict(result), indent=2, allow_nan=False)
    return (
        _NUMBER_LIST.sub(lambda m: "[" + ", ".join(v.strip() for v in m.group(1).split(",")) + "]", text)
        + "\n"
    )


def write_calibration(result: CalibrationResult, path, *, force: bool = False) -> Path:
    """Write ``calibration.json`` atomically (refuses to replace an existing file unless ``force``)."""
    text = calibration_to_json(result)
    return write_atomically({Path(path): text}, force=force)[0]


# ------------------------------------------------------------------------------------------------ reader
def _need(doc: dict, key: str, kind, where: str):
    if key not in doc:
        raise InputError(f"{where}: missing required field '{key}'")
    v = doc[key]
    if not isinstance(v, kind):
        raise InputError(
            f"{where}: field '{key}' must be {getattr(kind, '__name__', kind)}, got {type(v).__name__}"
        )
    return v


def _array(value, shape, where: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{where} must be numbers of shape {shape}") from None
    if shape is not None and a.shape != tuple(shape):
        raise InputError(f"{where} must have shape {tuple(shape)}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{where} contains non-finite values")
    return a


def _pose(R, t, where: str) -> tuple[np.ndarray, np.ndarray]:
    R = _array(R, (3, 3), f"{where}.R")
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise InputError(f"{where}.R is not a rotation matrix")
    return R, _array(np.ravel(t) if t is not None else t, (3,), f"{where}.t")


def checked_poses(result: CalibrationResult) -> list[tuple[np.ndarray, np.ndarray]]:
    """``result.poses`` as float ``(R (3, 3), t (3,))``; ``InputError`` naming a pose that is not a finite
    rigid motion (a view the pipeline could not register must be left out, not written as NaN)."""
    try:
        return [_pose(R, t, f"result.poses[{i}]") for i, (R, t) in enumerate(result.poses or ())]
    except (TypeError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"result.poses must be a sequence of (R, t) pairs: {exc}") from None


def _intrinsics(obj, where: str) -> Intrinsics:
    if not isinstance(obj, dict):
        raise InputError(f"{where} must be an object with fx, fy, cx, cy, skew")
    missing = [k for k in PARAMETER_NAMES if k not in obj]
    if missing:
        raise InputError(f"{where} is missing {', '.join(missing)}")
    vals = [obj[k] for k in PARAMETER_NAMES]
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        raise InputError(f"{where}: fx, fy, cx, cy, skew must be numbers")
    try:
        return Intrinsics(*vals)
    except SelfCalError as exc:
        raise InputError(f"{where}: {exc}") from None


def _native_model(d: dict):
    """A ``selfcal.distortion.RadialModel`` from its ``to_dict`` form, or ``None`` when it does not parse."""
    try:
        from ..distortion import RadialModel

        if d["kind"] == "polynomial":
            return RadialModel.polynomial(d["center"], d["coeffs"], max_radius=d["max_radius"])
        return RadialModel.discrete(d["center"], d["values"], step=d["step"])
    except (ImportError, KeyError, TypeError, ValueError, SelfCalError):
        return None


def _distortion(obj, where: str):
    if not isinstance(obj, dict):
        raise InputError(f"{where} must be an object")
    if isinstance(obj.get("native"), dict):
        model = _native_model(obj["native"])
        if model is not None:
            return model
    center = _array(_need(obj, "center", list, where), (2,), f"{where}.center")
    radii = _array(_need(obj, "radii", list, where), None, f"{where}.radii")
    f = _array(_need(obj, "f", list, where), radii.shape, f"{where}.f")
    if radii.ndim != 1 or radii.size < 2 or radii[0] != 0 or np.any(np.diff(radii) <= 0):
        raise InputError(f"{where}.radii must be at least 2 increasing numbers from 0")
    try:
        return model_from_samples(center, radii, f)
    except SelfCalError as exc:
        raise InputError(f"{where}: {exc}") from None


def read_calibration(path) -> CalibrationResult:
    """Read and validate a ``calibration.json``; every problem raises ``InputError`` naming the field.

    The distortion comes back as the ``selfcal.distortion.RadialModel`` it was written from (its ``native``
    form), else as the discrete model through the samples ``radii`` / ``f``; ``diagnostics`` and ``points`` are
    not stored in the file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from selfcal import Intrinsics
    >>> from selfcal.pipeline import CalibrationResult
    >>> r = CalibrationResult(Intrinsics(800, 790, 320, 240), (640, 480), "moving: kruppa", "GENERAL")
    >>> p = write_calibration(r, pathlib.Path(tempfile.mkdtemp()) / "calibration.json")
    >>> read_calibration(p).intrinsics == r.intrinsics
    True
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {path}: {getattr(exc, 'strerror', None) or exc}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path} is not valid JSON: {exc}") from None
    where = str(path.name)
    if not isinstance(doc, dict):
        raise InputError(f"{where}: the top level must be an object")
    schema = _need(doc, "schema", str, where)
    if schema != SCHEMA:
        raise InputError(f"{where}: unsupported schema '{schema}' (this selfcal reads '{SCHEMA}')")
    size = _need(doc, "image_size", dict, where)
    w, h = size.get("width"), size.get("height")
    if not (isinstance(w, int) and isinstance(h, int) and w > 0 and h > 0):
        raise InputError(f"{where}: image_size must have positive integer width and height, got {size}")
    intr = _intrinsics(_need(doc, "intrinsics", dict, where), f"{where}: intrinsics")
    cov = doc.get("covariance")
    if cov is not None:
        if not isinstance(cov, dict) or cov.get("parameters") != list(PARAMETER_NAMES):
            raise InputError(f"{where}: covariance must list parameters {list(PARAMETER_NAMES)}")
        cov = _array(cov.get("matrix"), (5, 5), f"{where}: covariance.matrix")
        if not np.allclose(cov, cov.T, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(cov).max())):
            raise InputError(f"{where}: covariance.matrix is not symmetric")
    stddev = doc.get("stddev") or {}
    if not isinstance(stddev, dict) or any(
        k not in PARAMETER_NAMES or not isinstance(v, (int, float)) or not v >= 0 for k, v in stddev.items()
    ):
        raise InputError(
            f"{where}: stddev must map parameter names {PARAMETER_NAMES} to non-negative numbers"
        )
    frames = doc.get("frames")
    if frames is not None:
        if not isinstance(frames, list) or not frames:
            raise InputError(f"{where}: frames must be a non-empty list of intrinsics")
        frames = tuple(_intrinsics(f, f"{where}: frames[{i}]") for i, f in enumerate(frames))
    poses = doc.get("poses")
    names = None
    if poses is not None:
        if not isinstance(poses, list):
            raise InputError(f"{where}: poses must be a list")
        if not all(isinstance(p, dict) for p in poses):
            raise InputError(f"{where}: every pose must be an object with R and t")
        poses = tuple(_pose(p.get("R"), p.get("t"), f"{where}: poses[{i}]") for i, p in enumerate(poses))
        names = [str(p.get("image", "")) for p in doc["poses"]]
    distortion = doc.get("distortion")
    if distortion is not None:
        distortion = _distortion(distortion, f"{where}: distortion")
    rms = doc.get("rms")
    if rms is not None and not (isinstance(rms, (int, float)) and rms >= 0):
        raise InputError(f"{where}: rms must be a non-negative number or null")
    texts = {}
    for key in ("reasons", "warnings"):
        v = doc.get(key, [])
        if not isinstance(v, list) or not all(isinstance(s, str) for s in v):
            raise InputError(f"{where}: {key} must be a list of strings")
        texts[key] = tuple(v)
    inp = doc.get("input") or {}
    if not isinstance(inp, dict):
        raise InputError(f"{where}: input must be an object")
    if names is not None and "used" not in inp:
        inp = {**inp, "used": names}
    return CalibrationResult(
        intrinsics=intr,
        image_size=(w, h),
        method=_need(doc, "method", str, where),
        configuration=_need(doc, "configuration", str, where),
        covariance=cov,
        stddev={k: float(v) for k, v in stddev.items()},
        frames=frames,
        poses=poses,
        distortion=distortion,
        reasons=texts["reasons"],
        warnings=texts["warnings"],
        input=inp,
        rms=None if rms is None else float(rms),
    )
