"""The images' EXIF focal length, read with Pillow, as a prior (``use_exif``: the focal guess) and, by default, as
a cross-check of the self-calibrated focal length (a ``Reason.EXIF_MISMATCH`` note naming both numbers).

EXIF states the focal length in millimetres (``FocalLength``), which needs the sensor's size to become pixels,
and often its 35 mm equivalent (``FocalLengthIn35mmFilm``). In pixels of an image ``w`` x ``h``:

- from ``FocalLength`` and the focal plane's resolution (``FocalPlaneXResolution`` pixels per
  ``FocalPlaneResolutionUnit``, for images ``PixelXDimension`` wide): ``f = FocalLength * XResolution / unit_mm
  * w / PixelXDimension`` (the last factor for an image resized since; ``sensor_width_mm`` is ``PixelXDimension
  / XResolution * unit_mm``);
- else from the 35 mm equivalent, which keeps the diagonal's field of view (CIPA DC-008): ``f =
  FocalLengthIn35mmFilm * hypot(w, h) / 43.27`` (the diagonal of a 36 x 24 mm frame);
- else none: ``FocalLength`` alone does not give pixels (no maintained package keeps a table of sensors).

The tolerance: EXIF focal lengths are rounded (often to 1 mm) and a 35 mm equivalent is approximate (makers
compute it from the width or from the diagonal: 4 % apart on a 4:3 sensor), so the two focal lengths disagree
when they differ by more than :data:`SIGMAS` times the self-calibration's standard deviation plus
:data:`EXIF_TOLERANCE` of the EXIF focal length. ``use_exif`` takes the median EXIF focal as the focal guess of
every path (a start, not a constraint: the answer stays the images', and the cross-check still compares them).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from ..reasons import Note, Reason
from ..records import CalibrationResult
from .inputs import Source
from .options import CalibrateOptions

__all__ = [
    "EXIF_TOLERANCE",
    "SIGMAS",
    "ExifFocal",
    "read_exif",
    "source_exif",
    "ExifPrior",
    "exif_prior",
    "exif_cross_check",
]

#: Relative tolerance of an EXIF focal length in pixels (rounding, the 35 mm equivalent's approximation).
EXIF_TOLERANCE = 0.05
#: Standard deviations of the self-calibrated focal length allowed on top of the tolerance.
SIGMAS = 3.0
#: The diagonal of a 36 x 24 mm frame, mm.
DIAGONAL_35MM = float(np.hypot(36.0, 24.0))
_EXIF_IFD = 0x8769
_FOCAL_LENGTH, _FOCAL_35MM = 0x920A, 0xA405
_PLANE_X_RESOLUTION, _PLANE_UNIT, _PIXEL_X = 0xA20E, 0xA210, 0xA002
#: FocalPlaneResolutionUnit -> millimetres per unit (1 is "no unit": unusable).
_UNIT_MM = {2: 25.4, 3: 10.0, 4: 1.0, 5: 1e-3}


@dataclass(frozen=True)
class ExifFocal:
    """The focal length an image's EXIF states: ``focal_mm`` (``FocalLength``), ``focal_35mm``
    (``FocalLengthIn35mmFilm``), ``sensor_width_mm`` (from the focal plane's resolution) or ``None`` each, and
    the image's ``size`` (w, h) in pixels.

    Examples
    --------
    >>> e = ExifFocal("a.jpg", (4000, 3000), focal_mm=4.2, focal_35mm=26.0, sensor_width_mm=5.6)
    >>> round(e.focal_px, 1), e.source
    (3000.0, 'FocalLength 4.2 mm on a 5.6 mm wide sensor')
    >>> round(ExifFocal("b.jpg", (4000, 3000), focal_35mm=26.0).focal_px, 1)
    3004.6
    """

    name: str
    size: tuple[int, int]
    focal_mm: float | None = None
    focal_35mm: float | None = None
    sensor_width_mm: float | None = None

    @property
    def focal_px(self) -> float | None:
        """The focal length in pixels of this image (the module's docstring), or ``None``."""
        w, h = self.size
        if self.focal_mm and self.sensor_width_mm:
            return self.focal_mm / self.sensor_width_mm * w
        if self.focal_35mm:
            return self.focal_35mm * float(np.hypot(w, h)) / DIAGONAL_35MM
        return None

    @property
    def source(self) -> str:
        """Which EXIF fields gave :attr:`focal_px`, in words."""
        if self.focal_mm and self.sensor_width_mm:
            return f"FocalLength {self.focal_mm:g} mm on a {self.sensor_width_mm:.3g} mm wide sensor"
        if self.focal_35mm:
            return f"FocalLengthIn35mmFilm {self.focal_35mm:g} mm"
        return "no usable EXIF focal length"


def _positive(value) -> float | None:
    try:
        v = float(value)
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    return v if np.isfinite(v) and v > 0 else None


def read_exif(path) -> ExifFocal | None:
    """The EXIF focal length of the image file ``path``, or ``None`` when it has none (or is no image Pillow
    reads: the pipeline's own reader says what is wrong with it).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from PIL import Image
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "a.jpg"
    >>> exif = Image.Exif()
    >>> exif.get_ifd(0x8769).update({0x920A: 4.2, 0xA405: 26})
    >>> Image.new("L", (400, 300)).save(p, exif=exif)
    >>> e = read_exif(p)
    >>> e.focal_mm, e.focal_35mm, round(e.focal_px, 2)
    (4.2, 26.0, 300.46)
    >>> read_exif(p.with_name("missing.jpg")) is None
    True
    """
    try:
        with Image.open(path) as img:
            size = (int(img.width), int(img.height))
            if img.format == "PNG":
                img.load()  # a PNG may keep its eXIf chunk after the pixels
            ifd = img.getexif().get_ifd(_EXIF_IFD)
    except (OSError, UnidentifiedImageError, ValueError, SyntaxError):
        return None
    focal, f35 = _positive(ifd.get(_FOCAL_LENGTH)), _positive(ifd.get(_FOCAL_35MM))
    x_res, unit = _positive(ifd.get(_PLANE_X_RESOLUTION)), _UNIT_MM.get(ifd.get(_PLANE_UNIT, 2))
    sensor = None
    if x_res and unit:
        pixels = _positive(ifd.get(_PIXEL_X)) or size[0]
        sensor = pixels / x_res * unit
    if focal is None and f35 is None:
        return None
    return ExifFocal(str(Path(path).name), size, focal, f35, sensor)


def source_exif(source: Source) -> dict[str, ExifFocal]:
    """Display name -> EXIF focal of each image file of ``source`` that states one (``{}`` for a video,
    correspondences or arrays)."""
    if source.kind != "images":
        return {}
    out = {}
    for name, item in zip(source.names, source.items, strict=True):
        if isinstance(item, np.ndarray):
            continue
        e = read_exif(item)
        if e is not None and e.focal_px is not None:
            out[name] = e
    return out


@dataclass(frozen=True)
class ExifPrior:
    """What :func:`exif_prior` did: the ``options`` to calibrate with, its ``reasons`` (words) and
    ``warnings`` (``Note``), and the images' ``exif`` for the cross-check."""

    options: CalibrateOptions
    reasons: tuple[str, ...] = ()
    warnings: tuple[Note, ...] = ()
    exif: dict = dataclasses.field(default_factory=dict)


def exif_prior(options: CalibrateOptions, source: Source) -> ExifPrior:
    """Read the EXIF of ``source``; under ``use_exif`` (and without a ``focal_guess``), the median EXIF focal in
    pixels becomes the focal guess.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from PIL import Image
    >>> from selfcal.pipeline.inputs import resolve_inputs
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> exif = Image.Exif()
    >>> exif.get_ifd(0x8769)[0xA405] = 35
    >>> for k in range(2):
    ...     Image.new("L", (400, 300)).save(d / f"{k}.jpg", exif=exif)
    >>> p = exif_prior(CalibrateOptions.from_flat(use_exif=True), resolve_inputs(str(d)))
    >>> round(p.options.priors.focal_guess, 1), p.reasons
    (404.5, ('focal guess 404.5 px from EXIF (FocalLengthIn35mmFilm 35 mm, 2 of 2 images), as asked',))

    Without an EXIF focal length the option has nothing to use, and says so:

    >>> p = exif_prior(CalibrateOptions.from_flat(use_exif=True), resolve_inputs([np.zeros((8, 8))] * 2))
    >>> p.options.priors.focal_guess, p.warnings[0].code.name
    (None, 'UNUSED_OPTION')
    """
    exif = source_exif(source)
    priors = options.priors
    if not priors.use_exif:
        return ExifPrior(options, exif=exif)
    if priors.focal_guess is not None:
        note = f"use_exif=True is not used: focal_guess={priors.focal_guess:g} is given and wins"
        return ExifPrior(options, warnings=(Note(Reason.UNUSED_OPTION, note, ("fx", "fy")),), exif=exif)
    if not exif:
        note = (
            "use_exif=True found no EXIF focal length in pixels (FocalLength with the focal plane's resolution, "
            "or FocalLengthIn35mmFilm) in the images: calibrating without a focal guess"
        )
        return ExifPrior(options, warnings=(Note(Reason.UNUSED_OPTION, note, ("fx", "fy")),), exif=exif)
    focal = float(np.median([e.focal_px for e in exif.values()]))
    sources = sorted({e.source for e in exif.values()})
    why = (
        f"focal guess {focal:.1f} px from EXIF ({'; '.join(sources)}, {len(exif)} of {len(source.items)} images), "
        "as asked"
    )
    guessed = dataclasses.replace(options, priors=dataclasses.replace(priors, focal_guess=focal))
    return ExifPrior(guessed, reasons=(why,), exif=exif)


def exif_cross_check(result: CalibrationResult, prior: ExifPrior) -> CalibrationResult:
    """``result`` with the prior's reasons and warnings, and the EXIF cross-check: a ``Reason.EXIF_MISMATCH``
    note naming both focal lengths where they disagree (the module's docstring), else a reason saying they agree.
    A zoom's frames are each compared with their own image's EXIF.

    Examples
    --------
    >>> from selfcal import Intrinsics
    >>> from selfcal.records import Configuration, Diagnostics
    >>> r = CalibrationResult(Intrinsics(500, 500, 200, 150), (400, 300), "moving", Configuration.GENERAL,
    ...                       stddev={"fx": 2.0}, diagnostics=Diagnostics(names=("a.jpg",), views=(0,)))
    >>> wrong = ExifPrior(CalibrateOptions(), exif={"a.jpg": ExifFocal("a.jpg", (400, 300), focal_35mm=28)})
    >>> print(exif_cross_check(r, wrong).warnings[0])
    the self-calibrated focal length fx 500.0 ± 2.0 px and the EXIF focal length 323.6 px of a.jpg
    (FocalLengthIn35mmFilm 28 mm) differ by 54.5 %, more than 3 sigma + 5 % (1 of 1 images disagree)
    """
    reasons = [*result.reasons, *prior.reasons]
    warnings = [*result.warnings, *prior.warnings]
    d = result.diagnostics
    views = list(d.views) if d.views else list(range(len(d.names)))
    frames = result.frames if result.frames is not None and len(result.frames) == len(views) else None
    frame_sd = d.frame_stddev if d.frame_stddev is not None and len(d.frame_stddev) == len(views) else None
    checked, bad = 0, []
    for n, v in enumerate(views):
        e = prior.exif.get(d.names[v]) if v < len(d.names) else None
        if e is None:
            continue
        if frames is not None:
            fx, sd = frames[n].fx, (frame_sd[n] if frame_sd is not None else {}).get("fx", 0.0)
        else:
            fx, sd = result.intrinsics.fx, result.stddev.get("fx", 0.0)
        checked += 1
        f_exif = e.focal_px
        gap = abs(fx - f_exif)
        if gap > SIGMAS * sd + EXIF_TOLERANCE * f_exif:
            bad.append((gap / f_exif, fx, sd, e))
    if bad:
        rel, fx, sd, e = max(bad, key=lambda b: b[0])
        warnings.append(
            Note(
                Reason.EXIF_MISMATCH,
                f"the self-calibrated focal length fx {fx:.1f} ± {sd:.1f} px and the EXIF focal length "
                f"{e.focal_px:.1f} px of {e.name} ({e.source}) differ by {100 * rel:.1f} %, more than "
                f"{SIGMAS:g} sigma + {100 * EXIF_TOLERANCE:g} % ({len(bad)} of {checked} images disagree)",
                parameters=("fx",),
            )
        )
    elif checked:
        reasons.append(
            f"the focal length agrees with the EXIF of {checked} images (within {SIGMAS:g} sigma + "
            f"{100 * EXIF_TOLERANCE:g} %)"
        )
    return dataclasses.replace(result, reasons=tuple(reasons), warnings=tuple(warnings))
