"""``camchain.yaml``: the calibration as a Kalibr camera chain, the file that VIO tools (OpenVINS, Basalt's
converters, ORB-SLAM3's settings scripts) read: ``cam0`` with ``camera_model: pinhole``, ``intrinsics: [fu, fv,
pu, pv]``, ``distortion_model``, ``distortion_coeffs`` and ``resolution: [width, height]``.

Kalibr's pixel convention is OpenCV's. Its pinhole camera holds two lenses, neither with a ``k3``:

- ``radtan`` (``k1, k2, r1, r2``: OpenCV's ``k1, k2, p1, p2``): ``result.lens`` exactly, ``(k1, k2, 0, 0)``,
  when its ``k3`` is zero; a general ``result.distortion`` whose best OpenCV polynomial fit has no ``k3``;
- ``equidistant`` (``k1..k4``, OpenCV's fisheye model): the fisheye fit of a general ``result.distortion``.

A lens with ``k3 != 0`` (``RADIAL3``, or a polynomial fit that needs it) is refused (:class:`FormatRefused`
naming ``k3`` and its value): dropping ``k3`` would move the image corners, and no Kalibr model holds the
polynomial exactly; ``camera_info.yaml`` / ``opencv.yaml`` (``plumb_bob``) hold it. Kalibr has no skew: a skew
is refused too. A zooming camera has one camera per chain: the file holds frame 0 and says so in a comment.
"""

from __future__ import annotations

from pathlib import Path

from ..records import CalibrationResult
from .atomic import write_atomically
from .formats import FormatRefused, refuse_skew
from .opencv_yaml import opencv_distortion

__all__ = ["KALIBR_FILE", "kalibr_yaml_text", "write_kalibr_yaml"]

#: The file name :func:`selfcal.io.write_outputs` gives it.
KALIBR_FILE = "camchain.yaml"


def _list(values) -> str:
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def kalibr_yaml_text(result: CalibrationResult, *, rostopic: str = "/cam0/image_raw") -> str:
    """The Kalibr camchain YAML of ``result`` (see the module's docstring).

    Examples
    --------
    >>> import dataclasses, yaml
    >>> from selfcal import Intrinsics
    >>> from selfcal.lens import LensModel
    >>> from selfcal.records import CalibrationResult, Configuration
    >>> r = CalibrationResult(Intrinsics(800, 790, 320, 240), (640, 480), "moving", Configuration.GENERAL,
    ...                       lens=LensModel("RADIAL", (-0.2, 0.05)))
    >>> cam = yaml.safe_load(kalibr_yaml_text(r))["cam0"]
    >>> cam["distortion_model"], cam["distortion_coeffs"], cam["intrinsics"], cam["resolution"]
    ('radtan', [-0.2, 0.05, 0.0, 0.0], [800.0, 790.0, 320.0, 240.0], [640, 480])

    ``radtan`` has no ``k3``:

    >>> kalibr_yaml_text(dataclasses.replace(r, lens=LensModel("RADIAL3", (-0.2, 0.05, 0.01))))
    Traceback (most recent call last):
    ...
    selfcal.io.formats.FormatRefused: kalibr: the lens has k3 = 0.01, which Kalibr's radtan (k1, k2, r1, r2) ...
    """
    refuse_skew(result, "kalibr")
    model, coeffs, fit_rms = opencv_distortion(result)
    notes = []
    if model == "fisheye":
        kalibr_model, values = "equidistant", list(coeffs)
    else:
        k1, k2, p1, p2, k3 = (float(v) for v in coeffs)
        if k3 != 0.0:
            raise FormatRefused(
                "kalibr",
                f"the lens has k3 = {k3:.6g}, which Kalibr's radtan (k1, k2, r1, r2) cannot hold and no other "
                "Kalibr model holds exactly; camera_info.yaml (--format ros) and opencv.yaml hold it (plumb_bob)",
                parameters=("k3",),
            )
        kalibr_model, values = "radtan", [k1, k2, p1, p2]
    if fit_rms is not None:
        notes.append(
            f"# distortion: the best {kalibr_model} fit of selfcal's radial model, rms {fit_rms:.3g} px"
        )
    if result.frames is not None and len(result.frames) > 1:
        focals = ", ".join(f"{f.fx:.2f}" for f in result.frames)
        notes.append(f"# a zooming camera: frame 0 of {len(result.frames)} (fx per frame: {focals})")
    i = result.intrinsics
    w, h = (int(v) for v in result.image_size)
    lines = [
        f"# selfcal {result.method} calibration as a Kalibr camchain (OpenCV pixel convention)",
        *notes,
        "cam0:",
        "  camera_model: pinhole",
        f"  intrinsics: {_list([i.fx, i.fy, i.cx, i.cy])}",
        f"  distortion_model: {kalibr_model}",
        f"  distortion_coeffs: {_list(values)}",
        f"  resolution: [{w}, {h}]",
        "  cam_overlaps: []",
        f"  rostopic: {rostopic}",
    ]
    return "\n".join(lines) + "\n"


def write_kalibr_yaml(result: CalibrationResult, path, *, force: bool = False) -> Path:
    """Write ``camchain.yaml`` atomically (refuses to overwrite unless ``force``)."""
    return write_atomically({Path(path): kalibr_yaml_text(result)}, force=force)[0]
