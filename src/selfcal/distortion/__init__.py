"""``selfcal.distortion``: general radially symmetric distortion (Tardif, Sturm, Roy 2006) — the model
(:class:`RadialModel`), plumbline calibration with distortion-centre search (:func:`plumbline`), and
self-calibration from two images of a plane or from point tracks under pure translation."""

from .model import RadialModel
from .plumbline import plumbline

__all__ = ["RadialModel", "plumbline"]
