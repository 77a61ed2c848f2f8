"""``selfcal.distortion``: general radially symmetric distortion (Tardif, Sturm, Roy 2006) — the model
(:class:`RadialModel`), plumbline calibration with distortion-centre search (:func:`plumbline`), conversions
to and from OpenCV's polynomial and fisheye models and the division model (``X_from_Y``), and self-calibration
from two images of a plane (:func:`from_plane`) or from point tracks under pure translation (:func:`from_tracks`),
and line images found in images (:func:`lines_from_images`).

Layers inside the package (each imports only those above it): :mod:`.model`; :mod:`.convert`; :mod:`.lines`
(the plumbline constraints and solvers); :mod:`.refine`; :mod:`.centre`; :mod:`.plumbline`; :mod:`.from_motion`;
:mod:`.detect` (line images found in images, :func:`lines_from_images`).
"""

from . import convert
from .convert import Conversion as Conversion
from .convert import division_from_radial as division_from_radial
from .convert import fisheye_from_radial as fisheye_from_radial
from .convert import opencv_from_radial as opencv_from_radial
from .convert import radial_from_division as radial_from_division
from .convert import radial_from_fisheye as radial_from_fisheye
from .convert import radial_from_opencv as radial_from_opencv
from .detect import edge_chains, lines_from_images
from .from_motion import from_plane, from_tracks
from .model import RadialModel
from .plumbline import plumbline

__all__ = [
    "RadialModel",
    "plumbline",
    "lines_from_images",
    "edge_chains",
    "from_plane",
    "from_tracks",
    *convert.__all__,
]
