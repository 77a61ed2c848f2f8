"""``selfcal.twoview``: two-view geometry from point matches.

- :func:`fundamental` / :class:`FundamentalResult` — F with ``x2^T F x1 = 0``: robust (USAC/MAGSAC)
  inliers, then the normalised 8-point, MIN-LIN (eq. 21), MIN-DIST (eq. 22) or gold-standard criterion
  over a minimal rank-2 chart; covariance; configuration.
- :func:`eight_point`, :func:`seven_point` (its candidates), :func:`refine_fundamental`.
- :func:`homography` / :class:`HomographyResult` — H with ``x2 ~ H x1``: normalised DLT
  (:func:`homography_dlt`) then :func:`refine_homography`.
- :func:`epipoles`, :func:`epipolar_lines`, :func:`epipolar_distances`, :func:`sampson_distance`,
  :func:`transfer_errors`, :func:`sampson_homography_error`.
- :func:`significant` — whether a robust model has more support than random matches would give it.
- :func:`fundamental_covariance`, :func:`homography_covariance` — first-order 9x9 covariances.
- :class:`Configuration`, :func:`select_model` (GRIC, F against H), :func:`gric`,
  :func:`is_rotation_homography`.
"""

from .configuration import Configuration, ModelSelection, gric, is_rotation_homography, select_model
from .covariance import fundamental_covariance, homography_covariance
from .epipolar import epipolar_distances, epipolar_lines, epipoles, sampson_distance, symmetric_epipolar_rms
from .estimate import FundamentalResult, HomographyResult, fundamental, homography, significant
from .fundamental import METHODS, eight_point, refine_fundamental, seven_point
from .homography import H_METHODS, homography_dlt, refine_homography
from .transfer import sampson_homography_error, transfer_errors

__all__ = [
    "Configuration",
    "ModelSelection",
    "gric",
    "is_rotation_homography",
    "select_model",
    "fundamental_covariance",
    "homography_covariance",
    "epipolar_distances",
    "epipolar_lines",
    "epipoles",
    "sampson_distance",
    "symmetric_epipolar_rms",
    "FundamentalResult",
    "HomographyResult",
    "fundamental",
    "homography",
    "significant",
    "METHODS",
    "H_METHODS",
    "eight_point",
    "refine_fundamental",
    "seven_point",
    "homography_dlt",
    "refine_homography",
    "sampson_homography_error",
    "transfer_errors",
]
