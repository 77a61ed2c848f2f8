"""``CalibrationResult``: the frozen record ``selfcal.calibrate`` returns and ``selfcal.io`` / ``selfcal.report``
consume. It owns only the data layout; the pipeline fills it, the writers read it (every optional field may be
``None`` or empty)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..camera import Intrinsics

__all__ = ["CalibrationResult", "PARAMETER_NAMES"]

#: Order of the rows/columns of :attr:`CalibrationResult.covariance`.
PARAMETER_NAMES = ("fx", "fy", "cx", "cy", "skew")


@dataclass(frozen=True)
class CalibrationResult:
    """The calibration of one camera from a set of images (or correspondences).

    Pixel coordinates follow OpenCV (centre of the top-left pixel is ``(0, 0)``); a camera maps a world point
    ``X`` to ``x ~ K (R X + t)``.

    Attributes
    ----------
    intrinsics : Intrinsics
        The estimate; for a zooming camera, those of the first frame.
    covariance : ndarray (5, 5) or None
        Covariance of ``(fx, fy, cx, cy, skew)`` (:data:`PARAMETER_NAMES`); rows/columns of fixed parameters are 0.
    stddev : dict
        Standard deviation per parameter name; parameters held fixed are absent.
    frames : tuple of Intrinsics or None
        Per-frame intrinsics of a rotating/zooming camera (frame 0 first), else ``None``.
    poses : tuple of (R (3, 3), t (3,)) or None
        Camera poses per used image, ``x ~ K (R X + t)``; for a rotating camera ``t = 0``.
    points : ndarray (N, 3) or None
        Reconstructed scene points (NaN where not triangulated).
    distortion : object or None
        The radial model (``selfcal.distortion.RadialModel``) when estimated first (``--distortion
        polynomial|discrete``).
    lens : selfcal.lens.LensModel or None
        The radial lens the moving camera's bundle adjustment refined with the intrinsics (OpenCV's ``k1, k2``
        on normalised coordinates about the principal point; ``PINHOLE`` when the evidence chose none), with the
        reasons of the choice; ``None`` on the other paths.
    image_size : tuple (width, height)
        Size of the images, pixels.
    method : str
        The path taken, e.g. ``"moving: kruppa+global"`` or ``"rotating: varying"``.
    configuration : str
        The motion configuration decided from the evidence (``"GENERAL"``, ``"PANORAMIC"``, ...).
    reasons : tuple of str
        Why this path was chosen, in words.
    warnings : tuple of str
        Everything a user should know (skipped files, weak constraints), in words.
    input : dict
        Description of the input: ``kind`` (images/video/matches), ``paths``, ``used`` (names of used frames).
    rms : float or None
        Final reprojection (or transfer) RMS error, pixels.
    diagnostics : dict
        Data for the report: ``"keypoints"``, ``"pairs"`` (list of dicts with ``i, j, x1, x2, F, H,
        configuration, inliers``), ``"kruppa_candidates"``, ``"residuals"``, ``"focals"``, ``"thumbnails"``...
        Any key may be missing.
    """

    intrinsics: Intrinsics
    image_size: tuple[int, int]
    method: str
    configuration: str
    covariance: np.ndarray | None = None
    stddev: dict = field(default_factory=dict)
    frames: tuple | None = None
    poses: tuple | None = None
    points: np.ndarray | None = None
    distortion: Any = None
    reasons: tuple = ()
    warnings: tuple = ()
    input: dict = field(default_factory=dict)
    rms: float | None = None
    diagnostics: dict = field(default_factory=dict)
    lens: Any = None

    @property
    def K(self) -> np.ndarray:
        """The 3x3 calibration matrix of :attr:`intrinsics`."""
        return self.intrinsics.K

    def summary(self) -> dict:
        """A JSON-ready summary (numbers and strings only) for the console's ``--json`` output."""
        i = self.intrinsics
        out = {
            "intrinsics": {"fx": i.fx, "fy": i.fy, "cx": i.cx, "cy": i.cy, "skew": i.skew},
            "stddev": {k: float(v) for k, v in self.stddev.items()},
            "image_size": [int(self.image_size[0]), int(self.image_size[1])],
            "method": self.method,
            "configuration": self.configuration,
            "reasons": list(self.reasons),
            "warnings": list(self.warnings),
            "rms": None if self.rms is None else float(self.rms),
        }
        if self.frames is not None:
            out["frames"] = [
                {"fx": f.fx, "fy": f.fy, "cx": f.cx, "cy": f.cy, "skew": f.skew} for f in self.frames
            ]
        return out
