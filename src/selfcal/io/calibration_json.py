"""``calibration.json``: the versioned schema ``selfcal.calibration/2`` — writer (``calibration_to_dict``,
``write_calibration``) and validating reader (``read_calibration``, which also reads ``/1`` files) of a
``selfcal.records.CalibrationResult``.

Layout (every number finite; ``null`` or absent where a field is unknown)::

    {"schema": "selfcal.calibration/2", "selfcal_version": str,
     "conventions": {...},                      # pixel origin, camera mapping x ~ K (R X + t)
     "image_size": {"width": int, "height": int},
     "intrinsics": {"fx", "fy", "cx", "cy", "skew"},      # a zooming camera: its first frame
     "K": 3x3,
     "covariance": {"parameters": ["fx", "fy", "cx", "cy", "skew"], "matrix": 5x5} | null,
     "stddev": {name: float},                   # parameters held fixed are absent
     "determinacy": {name: "DETERMINED" | "WEAK" | "UNDETERMINED" | "UNCONSTRAINED"},
     "frames": [{"fx", ...}, ...] | null,       # per-frame intrinsics of a zooming camera
     "distortion": {"model", "centre": [x, y], "radii": [...], "f": [...], "coefficients": [...],
                    "native": {...},            # the RadialModel's own form (kind, centre, coeffs | values)
                    "opencv": {"model", "coefficients", "rms_px", "max_px"}} | null,
     "lens": {"model": "PINHOLE" | "SIMPLE_RADIAL" | "RADIAL" | "RADIAL3" | "OPENCV_FISHEYE",  # the moving
              "colmap_id": int, "params": {"k1": float, ...}, "stddev": {name: float},  # camera's lens
              "covariance": {"parameters": [name], "matrix": n x n} | null,
              "opencv": [k1, k2, 0, 0, k3] | [k1, k2, k3, k4] (cv2.fisheye's D), "reasons": [str]} | null,
     "frame_lenses": [{"model", ...}, ...] | null,  # per frame of a zoom, beside "frames" (as "lens")
     "poses": [{"image": str, "R": 3x3, "t": [3]}, ...] | null,
     "method": "moving" | "rotating" | "distortion",
     "configuration": "GENERAL" | "PLANAR" | "PANORAMIC" | "DEGENERATE",
     "reasons": [str],
     "warnings": [{"code": str, "message": str, "parameters": [str]}],   # code: selfcal.reasons.Reason's value
     "rms": {"value": float | null, "unit": "px", "definition": str},
     "input": {...}}

Changes from ``selfcal.calibration/1`` (which :func:`read_calibration` still reads): warnings were strings
(read back with code ``"other"``), ``rms`` a bare number, ``method`` a long label (``"moving: kruppa + ..."``,
read back as its first word), ``distortion.center`` is now ``centre``; ``determinacy`` and ``lens`` are new
(a ``/2`` file without ``lens`` reads back with ``lens`` None; without ``frame_lenses``, with ``frame_lenses``
None).
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import numpy as np

from .._version import VERSION
from ..camera import Intrinsics
from ..determinacy import Determinacy
from ..distortion import RadialModel
from ..distortion.sampling import OPENCV_NAMES, best_opencv, model_from_samples, radial_model, sample_radial
from ..errors import InputError, SelfCalError
from ..lens import MODELS, LensModel
from ..reasons import Note, Reason
from ..records import PARAMETER_NAMES, CalibrationResult, Configuration
from ..report.views import posed_views, unique_names
from .atomic import write_atomically

__all__ = [
    "SCHEMA",
    "SCHEMAS",
    "METHODS",
    "RMS_DEFINITIONS",
    "calibration_to_dict",
    "calibration_to_json",
    "write_calibration",
    "read_calibration",
    "checked_poses",
    "pose_names",
]

SCHEMA = "selfcal.calibration/2"
#: Every schema :func:`read_calibration` reads.
SCHEMAS = ("selfcal.calibration/1", SCHEMA)
#: The paths of ``selfcal.calibrate`` (``CalibrationResult.method``).
METHODS = ("moving", "rotating", "distortion")
CONVENTIONS = {
    "pixel": "OpenCV: the centre of the top-left pixel is (0, 0)",
    "camera": "x ~ K (R X + t), K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]], R and t map world to camera",
    "distortion": "a pixel x at distance r from centre back-projects to the ray [x - centre, f(r)] (f up to scale)",
}
#: What ``rms`` measures on each path (``CalibrationResult.rms``).
RMS_DEFINITIONS = {
    "moving": "root mean square reprojection error of the inlier observations at the final estimate",
    "rotating": "root mean square reprojection error of the matches at the maximum-likelihood estimate, else "
    "the homography transfer error",
    "distortion": "no pixel residual: the radial model alone",
}


def pose_names(result: CalibrationResult) -> list[str]:
    """File names of the posed views (see :func:`selfcal.report.views.posed_views`); ``input["used"]`` when the diagnostics have no
    names (a result read back from a file), else ``frame_0000``, ``frame_0001``..."""
    n = len(result.poses or ())
    views = posed_views(result)
    if views is not None and result.diagnostics.names:
        return unique_names(str(result.diagnostics.names[v]) for v in views)
    used = list(result.input.get("used") or ())
    if len(used) == n:
        return unique_names(str(u) for u in used)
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


def _native(m: RadialModel) -> dict:
    """The model's own form (``RadialModel.to_dict``) with the centre spelt ``centre``."""
    d = m.to_dict()
    return {("centre" if k == "center" else k): v for k, v in d.items()}


def _distortion_dict(result: CalibrationResult) -> dict | None:
    if result.distortion is None:
        return None
    m = radial_model(result.distortion)
    radii, values = sample_radial(m, result.image_size)
    out = {"model": m.kind, "centre": m.centre, "radii": radii, "f": values}
    if m.coeffs is not None:
        out["coefficients"] = m.coeffs
    out["native"] = _native(m)  # read back exactly
    best = best_opencv(m, result.intrinsics.fx)
    out["opencv"] = {
        "model": OPENCV_NAMES[best.kind],
        "coefficients": best.coeffs,
        "rms_px": best.rms,
        "max_px": best.max_error,
    }
    return out


def _lens_dict(lens: LensModel | None) -> dict | None:
    """``LensModel.to_dict`` with its covariance (so that the stddev and correlations read back exactly)."""
    if lens is None:
        return None
    cov = None
    if lens.covariance is not None:
        cov = {"parameters": list(lens.names), "matrix": np.asarray(lens.covariance, dtype=np.float64)}
    return {**lens.to_dict(), "covariance": cov}


def _warning_dict(w) -> dict:
    """A warning as ``{code, message, parameters}``; a bare string (not a ``Note``) has code ``"other"``."""
    return w.to_dict() if isinstance(w, Note) else Note(Reason.OTHER, str(w)).to_dict()


def calibration_to_dict(result: CalibrationResult) -> dict:
    """The ``selfcal.calibration/2`` document of ``result`` (plain JSON types; raises ``InputError`` on NaN).

    Examples
    --------
    >>> from selfcal import Intrinsics
    >>> from selfcal.records import CalibrationResult, Configuration
    >>> r = CalibrationResult(Intrinsics(800, 800, 320, 240), (640, 480), "moving", Configuration.GENERAL)
    >>> d = calibration_to_dict(r)
    >>> d["schema"], d["intrinsics"]["fx"], d["configuration"], d["rms"]["unit"]
    ('selfcal.calibration/2', 800.0, 'GENERAL', 'px')

    A configuration that is not the enum is refused:

    >>> calibration_to_dict(CalibrationResult(Intrinsics(800, 800, 320, 240), (640, 480), "moving", "GENERAL"))
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: result.configuration must be a selfcal.records.Configuration, got str
    """
    if not isinstance(result, CalibrationResult):
        raise InputError(f"expected a CalibrationResult, got {type(result).__name__}")
    if not isinstance(result.configuration, Configuration):
        raise InputError(
            "result.configuration must be a selfcal.records.Configuration, got "
            f"{type(result.configuration).__name__}"
        )
    w, h = (int(v) for v in result.image_size)
    cov = None
    if result.covariance is not None:
        cov = {"parameters": list(PARAMETER_NAMES), "matrix": np.asarray(result.covariance, dtype=np.float64)}
    poses = None
    if result.poses is not None:
        names = pose_names(result)
        poses = [{"image": n, "R": R, "t": t} for n, (R, t) in zip(names, checked_poses(result), strict=True)]
    definition = RMS_DEFINITIONS.get(result.method, "root mean square residual of the method, pixels")
    doc = {
        "schema": SCHEMA,
        "selfcal_version": VERSION,
        "conventions": CONVENTIONS,
        "image_size": {"width": w, "height": h},
        "intrinsics": result.intrinsics.to_dict(),
        "K": result.intrinsics.K,
        "covariance": cov,
        "stddev": dict(result.stddev),
        "determinacy": {name: Determinacy(level).name for name, level in result.determinacy.items()},
        "frames": None if result.frames is None else [f.to_dict() for f in result.frames],
        "distortion": _distortion_dict(result),
        "lens": _lens_dict(result.lens),
        "frame_lenses": None if result.frame_lenses is None else [_lens_dict(x) for x in result.frame_lenses],
        "poses": poses,
        "method": result.method,
        "configuration": result.configuration.name,
        "reasons": list(result.reasons),
        "warnings": [_warning_dict(x) for x in result.warnings],
        "rms": {"value": result.rms, "unit": "px", "definition": definition},
        "input": dict(result.input),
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
    """A ``RadialModel`` from its native form (``centre``, or ``center`` in /1 files), ``None`` when it does not
    parse (then the samples are used)."""
    try:
        centre = d["centre"] if "centre" in d else d["center"]
        if d["kind"] == "polynomial":
            return RadialModel.polynomial(centre, d["coeffs"], max_radius=d["max_radius"])
        return RadialModel.discrete(centre, d["values"], step=d["step"])
    except (KeyError, TypeError, ValueError, SelfCalError):
        return None


def _distortion(obj, where: str, centre_key: str):
    if not isinstance(obj, dict):
        raise InputError(f"{where} must be an object")
    if isinstance(obj.get("native"), dict):
        model = _native_model(obj["native"])
        if model is not None:
            return model
    centre = _array(_need(obj, centre_key, list, where), (2,), f"{where}.{centre_key}")
    radii = _array(_need(obj, "radii", list, where), None, f"{where}.radii")
    f = _array(_need(obj, "f", list, where), radii.shape, f"{where}.f")
    if radii.ndim != 1 or radii.size < 2 or radii[0] != 0 or np.any(np.diff(radii) <= 0):
        raise InputError(f"{where}.radii must be at least 2 increasing numbers from 0")
    try:
        return model_from_samples(centre, radii, f)
    except SelfCalError as exc:
        raise InputError(f"{where}: {exc}") from None


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _lens(obj, where: str) -> LensModel:
    """A ``LensModel`` from the ``lens`` object; its ``colmap_id`` and ``opencv`` vector must agree with it."""
    if not isinstance(obj, dict):
        raise InputError(f"{where} must be an object")
    model = _need(obj, "model", str, where)
    if model not in MODELS:
        raise InputError(f"{where}.model must be one of {list(MODELS)}, got {model!r}")
    names = MODELS[model]
    params = _need(obj, "params", dict, where)
    if sorted(params) != sorted(names) or not all(_number(params[n]) for n in names):
        raise InputError(f"{where}.params must map {list(names)} to finite numbers, got {params}")
    cov = obj.get("covariance")
    if cov is not None:
        if not isinstance(cov, dict) or cov.get("parameters") != list(names):
            raise InputError(f"{where}.covariance must list parameters {list(names)}")
        n = len(names)
        cov = _array(cov.get("matrix"), (n, n), f"{where}.covariance.matrix")
        if not np.allclose(cov, cov.T, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(cov).max(initial=0.0))):
            raise InputError(f"{where}.covariance.matrix is not symmetric")
    else:  # the standard deviations alone: a diagonal covariance
        sd = obj.get("stddev") or {}
        if not isinstance(sd, dict) or any(k not in names or not _number(v) or v < 0 for k, v in sd.items()):
            raise InputError(f"{where}.stddev must map {list(names)} to non-negative numbers")
        cov = np.diag([float(sd[n]) ** 2 for n in names]) if sd and len(sd) == len(names) else None
    lens = LensModel(
        model,
        tuple(float(params[n]) for n in names),
        cov,
        _strings(obj.get("reasons", []), f"{where}.reasons"),
    )
    if "colmap_id" in obj and obj["colmap_id"] != lens.colmap_id:
        raise InputError(
            f"{where}.colmap_id is {obj['colmap_id']!r}, but {model} is COLMAP model {lens.colmap_id}"
        )
    if "opencv" in obj:
        cv = _array(obj["opencv"], (len(lens.opencv),), f"{where}.opencv")
        if not np.allclose(cv, lens.opencv, rtol=1e-12, atol=0.0):
            raise InputError(f"{where}.opencv {cv.tolist()} does not match params {params}")
    return lens


def _strings(v, where: str) -> tuple[str, ...]:
    if not isinstance(v, list) or not all(isinstance(s, str) for s in v):
        raise InputError(f"{where} must be a list of strings")
    return tuple(v)


_REASONS = {r.value: r for r in Reason}


def _warnings(v, where: str, version: int) -> tuple[Note, ...]:
    if version == 1:  # bare strings: the words without a code
        return tuple(Note(Reason.OTHER, s) for s in _strings(v, where))
    if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
        raise InputError(f"{where} must be a list of objects with code, message and parameters")
    out = []
    for k, x in enumerate(v):
        code, message, params = x.get("code"), x.get("message"), x.get("parameters", [])
        if code not in _REASONS:
            raise InputError(f"{where}[{k}].code must be one of {sorted(_REASONS)}, got {code!r}")
        if not isinstance(message, str):
            raise InputError(f"{where}[{k}].message must be a string")
        out.append(Note(_REASONS[code], message, tuple(_strings(params, f"{where}[{k}].parameters"))))
    return tuple(out)


def _rms(v, where: str, version: int) -> float | None:
    if version == 2:
        if not isinstance(v, dict) or v.get("unit") != "px":
            raise InputError(f"{where} must be an object with value, unit 'px' and definition")
        v = v.get("value")
    if v is not None and not (isinstance(v, (int, float)) and not isinstance(v, bool) and v >= 0):
        raise InputError(f"{where} must be a non-negative number or null")
    return None if v is None else float(v)


def _method(v, where: str, version: int) -> str:
    if version == 1:  # "moving: kruppa + global refinement" -> "moving"
        v = v.split(":")[0].strip()
    if v not in METHODS:
        raise InputError(f"{where} must be one of {list(METHODS)}, got {v!r}")
    return v


def _configuration(v: str, where: str) -> Configuration:
    try:
        return Configuration[v]
    except KeyError:
        raise InputError(f"{where} must be one of {[c.name for c in Configuration]}, got {v!r}") from None


def _determinacy(v, where: str) -> dict:
    if not isinstance(v, dict) or any(k not in PARAMETER_NAMES for k in v):
        raise InputError(f"{where} must map parameter names {PARAMETER_NAMES} to levels")
    try:
        return {k: Determinacy[level] for k, level in v.items()}
    except (KeyError, TypeError):
        raise InputError(f"{where}: a level must be one of {[d.name for d in Determinacy]}") from None


def read_calibration(path) -> CalibrationResult:
    """Read and validate a ``calibration.json`` (schema ``/2``, or ``/1`` with its old keys mapped); every
    problem raises ``InputError`` naming the field.

    The distortion comes back as the ``selfcal.distortion.RadialModel`` it was written from (its ``native``
    form), else as the discrete model through the samples ``radii`` / ``f``; the lens as the
    ``selfcal.lens.LensModel`` it was written from; ``diagnostics`` and ``points`` are not stored in the file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from selfcal import Intrinsics
    >>> from selfcal.records import CalibrationResult, Configuration
    >>> r = CalibrationResult(Intrinsics(800, 790, 320, 240), (640, 480), "moving", Configuration.GENERAL)
    >>> p = write_calibration(r, pathlib.Path(tempfile.mkdtemp()) / "calibration.json")
    >>> read_calibration(p).intrinsics == r.intrinsics
    True
    >>> _ = p.write_text('{"schema": "selfcal.calibration/9"}')
    >>> read_calibration(p)
    Traceback (most recent call last):
    ...
    selfcal.errors.InputError: calibration.json: unsupported schema 'selfcal.calibration/9' (this selfcal reads ...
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
    if schema not in SCHEMAS:
        raise InputError(f"{where}: unsupported schema '{schema}' (this selfcal reads {', '.join(SCHEMAS)})")
    version = SCHEMAS.index(schema) + 1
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
        distortion = _distortion(distortion, f"{where}: distortion", "centre" if version == 2 else "center")
    lens = doc.get("lens")
    if lens is not None:
        lens = _lens(lens, f"{where}: lens")
    frame_lenses = doc.get("frame_lenses")
    if frame_lenses is not None:
        if not isinstance(frame_lenses, list) or (frames is not None and len(frame_lenses) != len(frames)):
            raise InputError(f"{where}: frame_lenses must be a list of lenses, one per frame")
        frame_lenses = tuple(_lens(x, f"{where}: frame_lenses[{i}]") for i, x in enumerate(frame_lenses))
    inp = doc.get("input") or {}
    if not isinstance(inp, dict):
        raise InputError(f"{where}: input must be an object")
    if names is not None and "used" not in inp:
        inp = {**inp, "used": names}
    return CalibrationResult(
        intrinsics=intr,
        image_size=(w, h),
        method=_method(_need(doc, "method", str, where), f"{where}: method", version),
        configuration=_configuration(_need(doc, "configuration", str, where), f"{where}: configuration"),
        covariance=cov,
        stddev={k: float(v) for k, v in stddev.items()},
        determinacy=_determinacy(doc.get("determinacy") or {}, f"{where}: determinacy"),
        frames=frames,
        poses=poses,
        distortion=distortion,
        lens=lens,
        frame_lenses=frame_lenses,
        reasons=_strings(doc.get("reasons", []), f"{where}: reasons"),
        warnings=_warnings(doc.get("warnings", []), f"{where}: warnings", version),
        input=inp,
        rms=_rms(doc.get("rms"), f"{where}: rms", version),
    )
