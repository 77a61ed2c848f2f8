"""``Answer``: the core that every path stage (moving, rotating, distortion only) returns and that the verdict
stage judges and ``selfcal.calibrate`` turns into a :class:`selfcal.records.CalibrationResult`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...camera import Intrinsics
from ...lens import LensModel
from ...reasons import Note

__all__ = ["Answer"]


@dataclass(frozen=True)
class Answer:
    """A path's answer.

    Attributes
    ----------
    intrinsics : Intrinsics
        The estimate (frame 0 of a zoom).
    stddev : dict
        Standard deviation of the estimated parameters among ``fx, fy, cx, cy, skew`` (frame 0 of a zoom).
    covariance : ndarray (5, 5) or None
        Over :data:`selfcal.records.PARAMETER_NAMES`, 0 for fixed parameters.
    rms : float or None
        The path's residual RMS, pixels (see ``CalibrationResult.rms``).
    frames : tuple of Intrinsics or None
        Per frame of a zoom.
    poses : tuple of (R, t) or None
        One per posed view.
    points : ndarray (N, 3) or None
    views : tuple of int
        Index (into the names of the views) of each pose / frame.
    reasons, warnings : tuple of str, tuple of Note
        How the path ran (words) and what a user should know.
    lens : selfcal.lens.LensModel or None
        The radial lens refined with the intrinsics (moving path; the rotating path's frame 0 when its
        maximum-likelihood refinement ran), else None.
    frame_lenses : tuple of selfcal.lens.LensModel or None
        The rotating path's lens of every frame (``k1`` may follow the zoom).
    kruppa_candidates, kruppa_residuals, observations, residuals, rms_per_view, frame_stddev
        What the report draws of the path, as :class:`selfcal.records.Diagnostics` documents them (the path
        that has none leaves the default); ``observations`` and ``rms_per_view`` rows follow ``views``.
    """

    intrinsics: Intrinsics
    stddev: dict = field(default_factory=dict)
    covariance: np.ndarray | None = None
    rms: float | None = None
    frames: tuple | None = None
    poses: tuple | None = None
    points: np.ndarray | None = None
    views: tuple[int, ...] = ()
    reasons: tuple[str, ...] = ()
    warnings: tuple[Note, ...] = ()
    kruppa_candidates: tuple = ()
    kruppa_residuals: np.ndarray | None = None
    observations: np.ndarray | None = None
    residuals: np.ndarray | None = None
    rms_per_view: np.ndarray | None = None
    frame_stddev: tuple[dict, ...] | None = None
    lens: LensModel | None = None
    frame_lenses: tuple | None = None
