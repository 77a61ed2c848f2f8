"""``selfcal.distortion``: general radially symmetric distortion (Tardif, Sturm, Roy 2006) — the model
(:class:`RadialModel`), plumbline calibration with distortion-centre search (:func:`plumbline`), conversions
to and from OpenCV's polynomial and fisheye models and the division model, and self-calibration from two images
of a plane (:func:`from_plane`) or from point tracks under pure translation (:func:`from_tracks`)."""

from .convert import Conversion, from_division, from_fisheye, from_opencv, to_division, to_fisheye, to_opencv
from .model import RadialModel
from .plumbline import plumbline
from .selfcal import from_plane, from_tracks

__all__ = [
    "RadialModel",
    "plumbline",
    "from_plane",
    "from_tracks",
    "Conversion",
    "to_opencv",
    "from_opencv",
    "to_fisheye",
    "from_fisheye",
    "to_division",
    "from_division",
]
