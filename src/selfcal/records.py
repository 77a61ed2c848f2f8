"""Shared records: the two-view :class:`Configuration`, a pair's :class:`PairGeometry`, the report's typed
:class:`Diagnostics` and the :class:`CalibrationResult` that ``selfcal.calibrate`` returns.

A leaf module (it imports only :mod:`selfcal.camera` and :mod:`selfcal.reasons`): the estimators and the pipeline
fill these records; ``selfcal.io`` and ``selfcal.report`` read them and never import the pipeline.

The core every estimator's result shares (kruppa, motion, rotating, distortion): ``intrinsics``, ``covariance``
with its ``parameter_names``, ``stddev`` (always a dict, empty without a covariance; see :func:`stddev_from`),
``rms`` in pixels (each result's docstring defines its residual) and a typed verdict (``determinacy``: parameter
name -> :class:`selfcal.determinacy.Determinacy`); their own extras beside.

Conventions: pixels as OpenCV (the centre of the top-left pixel is ``(0, 0)``); ``x2^T F x1 = 0``,
``x2 ~ H x1`` with ``x1`` in view ``i`` and ``x2`` in view ``j``; a camera maps ``X`` to ``x ~ K (R X + t)``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .camera import Intrinsics
from .lens import LensModel
from .reasons import Note

__all__ = [
    "Configuration",
    "Verdict",
    "PairGeometry",
    "Diagnostics",
    "CalibrationResult",
    "PARAMETER_NAMES",
    "stddev_from",
]

#: Order of the rows/columns of :attr:`CalibrationResult.covariance`.
PARAMETER_NAMES = ("fx", "fy", "cx", "cy", "skew")


class _Named(enum.Enum):
    """An enum that prints as its name (``GENERAL``), its value being the spelling written to files."""

    def __str__(self) -> str:
        return self.name


class Configuration(_Named):
    """The configuration of two views (the one meaning of "configuration" in selfcal).

    - ``GENERAL``: a non-planar scene seen from two centres; F is determined.
    - ``PLANAR``: one homography explains the matches because the scene is a plane (or the camera also
      zooms); F is not unique (a 2-parameter family ``[e2]_x H``).
    - ``PANORAMIC``: pure rotation about the centre, ``H = K R K^-1``; F is undefined.
    - ``DEGENERATE``: the views do not move (the matches are the identity) or the matches determine neither.
    """

    GENERAL = "general"
    PLANAR = "planar"
    PANORAMIC = "panoramic"
    DEGENERATE = "degenerate"


class Verdict(_Named):
    """An estimator's overall verdict on its own answer (the per-parameter detail is in ``determinacy``).

    - ``GOOD``: the model explains the data within the noise and every estimated parameter is determined.
    - ``WEAK``: as GOOD, but some parameter is weak or undetermined (see ``determinacy``).
    - ``INCONSISTENT``: the residuals exceed what the noise allows: the model does not explain the data.
    - ``IMPLAUSIBLE``: not a physical camera (principal point outside the image, focal out of range, ...).
    """

    GOOD = "good"
    WEAK = "weak"
    INCONSISTENT = "inconsistent"
    IMPLAUSIBLE = "implausible"


def stddev_from(covariance, parameter_names) -> dict[str, float]:
    """``{name: sqrt(diag)}`` of a covariance ordered as ``parameter_names``; ``{}`` when ``covariance`` is None.

    Examples
    --------
    >>> stddev_from(np.diag([4.0, 9.0]), ("fx", "fy"))
    {'fx': 2.0, 'fy': 3.0}
    >>> stddev_from(None, ("fx",))
    {}
    """
    if covariance is None:
        return {}
    sd = np.sqrt(np.clip(np.diag(np.asarray(covariance, dtype=np.float64)), 0.0, None))
    return dict(zip(parameter_names, (float(v) for v in sd), strict=True))


@dataclass(frozen=True)
class PairGeometry:
    """The two-view geometry of views ``i < j``.

    Attributes
    ----------
    i, j : int
        View indices.
    x1, x2 : ndarray (M, 2)
        The putative matches (pixels in views i and j).
    configuration : Configuration
        From ``selfcal.twoview``; ``DEGENERATE`` with ``note`` when no model could be fitted.
    F, F_covariance : ndarray (3, 3), (9, 9) or None
        Fundamental matrix and the covariance of its entries.
    F_inliers, H_inliers : ndarray (M,) bool or None
    F_rms, H_rms : float
        Symmetric epipolar distance / transfer error of the inliers, pixels (``inf`` when not fitted).
    H, H_covariance : ndarray (3, 3), (9, 9) or None
    T_rms : float
        Symmetric epipolar distance RMS of the best pure-translation model ``F = [e]_x`` on the inliers, pixels:
        close to ``F_rms`` when the camera only translated.
    note : str
        Why a fit failed, empty otherwise.
    """

    i: int
    j: int
    x1: np.ndarray
    x2: np.ndarray
    configuration: Configuration
    F: np.ndarray | None = None
    F_inliers: np.ndarray | None = None
    F_rms: float = float("inf")
    F_covariance: np.ndarray | None = None
    H: np.ndarray | None = None
    H_inliers: np.ndarray | None = None
    H_rms: float = float("inf")
    H_covariance: np.ndarray | None = None
    T_rms: float = float("inf")
    note: str = ""

    @property
    def n_matches(self) -> int:
        return int(self.x1.shape[0])

    @property
    def n_inliers(self) -> int:
        """Inliers of the model that explains the pair (H for PANORAMIC/PLANAR, F otherwise)."""
        homography = self.configuration in (Configuration.PANORAMIC, Configuration.PLANAR)
        inl = self.H_inliers if homography else self.F_inliers
        return 0 if inl is None else int(np.count_nonzero(inl))

    @property
    def inliers(self) -> np.ndarray | None:
        """The inlier mask of the model that explains the pair (see :attr:`n_inliers`)."""
        homography = self.configuration in (Configuration.PANORAMIC, Configuration.PLANAR)
        return self.H_inliers if homography else self.F_inliers


@dataclass(frozen=True)
class Diagnostics:
    """What the report draws, typed. Every field is filled by some path of ``selfcal.calibrate`` (or, for
    ``truth``/``truth_frames``, by the demo, which knows the camera); a field no stage fills does not exist.

    Attributes
    ----------
    names : tuple of str
        Every view read, in order (the indices ``i, j`` of ``pairs`` and ``views`` refer to it).
    views : tuple of int
        The index into ``names`` of each posed view (each frame of a zoom), in the order of
        ``CalibrationResult.poses``; the rows of ``observations`` and ``rms_per_view`` follow it.
    pairs : tuple of PairGeometry
        Every candidate pair with its matches and fitted geometry.
    thumbnails : tuple of ndarray
        A small copy of each used image (longest side at most the pipeline's ``THUMBNAIL_SIDE``), or ``()`` for
        correspondence input.
    thumbnail_scale : float
        Thumbnail pixels per image pixel.
    kruppa_candidates : tuple
        The continuation's admissible roots (``selfcal.kruppa.Candidate``: ``intrinsics``, ``score``), moving path.
    kruppa_residuals : ndarray (D,) or None
        Per displacement, the norm of the Kruppa proportionality error at the start, moving path.
    observations : ndarray (V, N, 2) or None
        The tracks the refinement used (NaN where unseen or rejected as an outlier), moving path.
    residuals : ndarray (M,) or None
        Reprojection error (pixels) of every inlier observation at the final estimate (the histogram).
    rms_per_view : ndarray (V,) or None
        Reprojection RMS per view, pixels.
    frame_stddev : tuple of dict or None
        Per frame of a zooming camera, the standard deviations by name (``fx, fy, cx, cy``).
    seconds : float or None
        Wall time of the calibration.
    truth, truth_frames : Intrinsics, tuple of Intrinsics or None
        The true camera where it is known (the demo's rendered scenes).
    """

    names: tuple[str, ...] = ()
    views: tuple[int, ...] = ()
    pairs: tuple[PairGeometry, ...] = ()
    thumbnails: tuple[np.ndarray, ...] = ()
    thumbnail_scale: float = 1.0
    kruppa_candidates: tuple = ()
    kruppa_residuals: np.ndarray | None = None
    observations: np.ndarray | None = None
    residuals: np.ndarray | None = None
    rms_per_view: np.ndarray | None = None
    frame_stddev: tuple[dict, ...] | None = None
    seconds: float | None = None
    truth: Intrinsics | None = None
    truth_frames: tuple | None = None


@dataclass(frozen=True)
class CalibrationResult:
    """The calibration of one camera from a set of images (or correspondences).

    Pixel coordinates follow OpenCV (centre of the top-left pixel is ``(0, 0)``); a camera maps a world point
    ``X`` to ``x ~ K (R X + t)``.

    Attributes
    ----------
    intrinsics : Intrinsics
        The estimate; for a zooming camera, those of the first frame.
    image_size : tuple (width, height)
        Size of the images, pixels.
    method : str
        The path taken, a short label: ``"moving"``, ``"rotating"`` or ``"distortion"``; ``reasons`` says how.
    configuration : Configuration
        The dominant two-view configuration of the pairs.
    covariance : ndarray (5, 5) or None
        Covariance of ``(fx, fy, cx, cy, skew)`` (:data:`PARAMETER_NAMES`); rows/columns of fixed parameters are 0.
    stddev : dict
        Standard deviation per parameter name; parameters held fixed are absent.
    determinacy : dict
        Parameter name -> :class:`selfcal.determinacy.Determinacy` of the final answer.
    frames : tuple of Intrinsics or None
        Per-frame intrinsics of a rotating/zooming camera (frame 0 first), else ``None``.
    poses : tuple of (R (3, 3), t (3,)) or None
        Camera poses per used image, ``x ~ K (R X + t)``; for a rotating camera ``t = 0``.
    points : ndarray (N, 3) or None
        Reconstructed scene points (NaN where not triangulated).
    distortion : object or None
        The general radial model (``selfcal.distortion.RadialModel``) when estimated first
        (``--distortion polynomial|discrete``, ``--mode distortion``).
    lens : selfcal.lens.LensModel or None
        The radial lens the moving camera's bundle adjustment refined with the intrinsics (OpenCV's ``k1, k2``
        on normalised coordinates about the principal point; ``PINHOLE`` when the evidence chose none), with the
        reasons of the choice; the rotating camera's (frame 0's) when its maximum-likelihood refinement estimated
        it; ``None`` on the other paths.
    frame_lenses : tuple of selfcal.lens.LensModel or None
        Per frame of a zoom whose lens was estimated (equal unless ``k1`` follows the zoom), beside ``frames``.
    reasons : tuple of str
        Why this path was chosen and how it ran, in words.
    warnings : tuple of Note
        Everything a user should know (skipped files, weak constraints): each a :class:`selfcal.reasons.Note`
        (the words, with ``code`` and ``parameters``).
    input : dict
        Description of the input: ``kind`` (images/video/matches), ``paths``, ``used`` (names of used frames).
    rms : float or None
        Final residual RMS, pixels: the reprojection error of the inlier observations (moving path), of the
        matches (rotating path with the maximum-likelihood refinement), else the homography transfer error.
    diagnostics : Diagnostics
        Typed data for the report.
    """

    intrinsics: Intrinsics
    image_size: tuple[int, int]
    method: str
    configuration: Configuration
    covariance: np.ndarray | None = None
    stddev: dict = field(default_factory=dict)
    determinacy: dict = field(default_factory=dict)
    frames: tuple | None = None
    poses: tuple | None = None
    points: np.ndarray | None = None
    distortion: Any = None
    lens: LensModel | None = None
    frame_lenses: tuple | None = None
    reasons: tuple = ()
    warnings: tuple[Note, ...] = ()
    input: dict = field(default_factory=dict)
    rms: float | None = None
    diagnostics: Diagnostics = field(default_factory=Diagnostics)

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
            "configuration": str(self.configuration),
            "reasons": list(self.reasons),
            "warnings": [w.to_dict() if isinstance(w, Note) else {"message": str(w)} for w in self.warnings],
            "rms": None if self.rms is None else float(self.rms),
        }
        if self.frames is not None:
            out["frames"] = [
                {"fx": f.fx, "fy": f.fy, "cx": f.cx, "cy": f.cy, "skew": f.skew} for f in self.frames
            ]
        return out
