"""The options of ``selfcal.calibrate``: :class:`CalibrateOptions`, nested the way the stages nest (input,
features, two-view geometry, priors, and the outputs the command writes), each a frozen dataclass with
documented defaults and a ``check()`` that raises ``InputError`` naming the option.

Every leaf field carries its documentation (``metadata["doc"]``) and its public name (``metadata["name"]``,
the field's own name unless stated): the keyword of ``calibrate(..., name=value)`` and the command line's
``--name`` flag (``selfcal.pipeline.command`` builds its flags from :func:`leaves`, so they cannot drift).

Examples
--------
>>> from selfcal.pipeline.options import CalibrateOptions
>>> o = CalibrateOptions.from_flat(features="orb", focal_guess=800.0)
>>> o.features.method, o.priors.focal_guess, o.two_view.threshold
('orb', 800.0, 1.0)
>>> CalibrateOptions.from_flat(threshold=-1).check()
Traceback (most recent call last):
...
selfcal.errors.InputError: threshold must be a positive number of pixels, got -1
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validate import check_choice
from ..errors import InputError
from ..io.outputs import parse_formats
from .choose import MODES
from .features import METHODS
from .inputs import DEFAULT_MAX_PIXELS

__all__ = [
    "CalibrateOptions",
    "InputOptions",
    "FeatureOptions",
    "TwoViewOptions",
    "PriorOptions",
    "OutputOptions",
    "Leaf",
    "leaves",
    "DISTORTION_CHOICES",
]

DISTORTION_CHOICES = ("auto", "none", "polynomial", "discrete")


def _opt(default, doc: str, *, name: str | None = None, choices=None, metavar=None, nargs=None):
    """A documented leaf field (see the module's docstring)."""
    meta = {"doc": doc, "name": name, "choices": choices, "metavar": metavar, "nargs": nargs}
    return field(default=default, metadata=meta)


def _positive(name: str, v, what: str = "a positive number") -> None:
    if v is not None and not (
        isinstance(v, (int, float, np.integer, np.floating))
        and not isinstance(v, bool)
        and np.isfinite(v)
        and v > 0
    ):
        raise InputError(f"{name} must be {what}, got {v!r}")


def _integer(name: str, v, minimum: int, what: str) -> None:
    if v is not None and (not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < minimum):
        raise InputError(f"{name} must be {what}, got {v!r}")


def _boolean(name: str, v) -> None:
    if not isinstance(v, (bool, np.bool_)):
        raise InputError(f"{name} must be True or False, got {v!r}")


@dataclass(frozen=True)
class InputOptions:
    """Which frames are read, and what the input does not say."""

    every: int = _opt(
        1, "use one frame in N (images or video; a video's keyframes are chosen among them)", metavar="N"
    )
    max_frames: int | None = _opt(None, "use at most M frames (default: all)", metavar="M")
    max_pixels: int = _opt(
        DEFAULT_MAX_PIXELS, "refuse larger images (a file is skipped while the others suffice)", metavar="P"
    )
    image_size: tuple[int, int] | None = _opt(
        None,
        "image size W H, for correspondence files that do not state it; where the input states its size "
        "(images, video, a file with a size) the two must agree",
        metavar=("W", "H"),
        nargs=2,
    )
    recursive: bool = _opt(False, "read the images in the subfolders of a folder too (sorted by path)")

    def check(self) -> None:
        _integer("every", self.every, 1, "a positive integer")
        _integer("max_frames", self.max_frames, 2, "an integer of at least 2")
        _integer("max_pixels", self.max_pixels, 1, "a positive integer")
        if self.image_size is not None:
            size = tuple(self.image_size)
            if len(size) != 2:
                raise InputError(f"image_size must be (width, height), got {self.image_size!r}")
            for v in size:
                _integer("image_size", v, 8, "two integers of at least 8")
        _boolean("recursive", self.recursive)


@dataclass(frozen=True)
class FeatureOptions:
    """Feature detection and matching (``selfcal.pipeline.features``)."""

    method: str = _opt("sift", "feature detector: sift, or orb (fast)", name="features", choices=METHODS)
    max_features: int = _opt(8000, "at most this many features per image", metavar="N")

    def check(self) -> None:
        check_choice(self.method, METHODS, "features")
        _integer("max_features", self.max_features, 8, "an integer of at least 8")


@dataclass(frozen=True)
class TwoViewOptions:
    """The robust two-view fits (``selfcal.twoview``)."""

    threshold: float = _opt(1.0, "inlier threshold of the robust two-view fits, pixels", metavar="PX")

    def check(self) -> None:
        _positive("threshold", self.threshold, "a positive number of pixels")


@dataclass(frozen=True)
class PriorOptions:
    """What is known of the camera beforehand."""

    focal_guess: float | None = _opt(
        None,
        "prior focal length, pixels (the methods' start; used alone when they cannot start)",
        metavar="F",
    )
    fix_principal_point: bool = _opt(False, "hold the principal point at the image centre (moving camera)")
    zero_skew: bool = _opt(True, "assume rectangular pixels (zero skew)")
    aspect: float | None = _opt(None, "known aspect ratio fx/fy (default: estimated)", metavar="A")
    use_exif: bool = _opt(
        False,
        "take the focal guess from the images' EXIF focal length where no focal guess is given "
        "(selfcal.pipeline.exif; EXIF is always a cross-check of the answer)",
    )

    def check(self) -> None:
        _positive("focal_guess", self.focal_guess)
        _positive("aspect", self.aspect)
        _boolean("fix_principal_point", self.fix_principal_point)
        _boolean("zero_skew", self.zero_skew)
        _boolean("use_exif", self.use_exif)


@dataclass(frozen=True)
class OutputOptions:
    """What ``selfcal calibrate`` writes (``selfcal.io.write_outputs``; ``calibrate`` writes nothing)."""

    formats: str = _opt(
        "default",
        "output formats, comma-separated: json, opencv, colmap, report (these four are 'default'), ros "
        "(camera_info.yaml), kalibr (camchain.yaml), nerfstudio (transforms.json), hugin (panorama.pto), "
        "or all (every format that can hold the result)",
        name="format",
        metavar="NAMES",
    )

    def check(self) -> None:
        if not isinstance(self.formats, str):
            raise InputError(f"format must be a string of comma-separated names, got {self.formats!r}")
        parse_formats(self.formats)


@dataclass(frozen=True)
class CalibrateOptions:
    """Every option of ``selfcal.calibrate``; the defaults are those of ``selfcal calibrate`` without flags."""

    mode: str = _opt(
        "auto",
        "calibration path: auto (decided from the data), moving, rotating or distortion",
        choices=MODES,
    )
    distortion: str = _opt(
        "auto",
        "radial distortion: auto (a pinhole, refused when the pairs show distortion), none (a pinhole), "
        "polynomial or discrete (estimated first)",
        choices=DISTORTION_CHOICES,
    )
    seed: int = _opt(0, "seed of every random choice (robust fits, subsets): the same seed, the same answer")
    input: InputOptions = field(default_factory=InputOptions)
    features: FeatureOptions = field(default_factory=FeatureOptions)
    two_view: TwoViewOptions = field(default_factory=TwoViewOptions)
    priors: PriorOptions = field(default_factory=PriorOptions)
    output: OutputOptions = field(default_factory=OutputOptions)

    def check(self) -> CalibrateOptions:
        """Raise ``InputError`` naming the first bad option; return ``self``."""
        check_choice(self.mode, MODES, "mode")
        check_choice(self.distortion, DISTORTION_CHOICES, "distortion")
        _integer("seed", self.seed, 0, "a non-negative integer")
        for group in (self.input, self.features, self.two_view, self.priors, self.output):
            group.check()
        return self

    @classmethod
    def from_flat(cls, base: CalibrateOptions | None = None, **values) -> CalibrateOptions:
        """``base`` (default: the defaults) with the leaves named by their public names (:func:`leaves`)
        replaced; an unknown name is an ``InputError``."""
        by_name = {leaf.name: leaf for leaf in leaves()}
        unknown = sorted(set(values) - set(by_name))
        if unknown:
            raise InputError(f"unknown option {unknown[0]!r}; the options are {', '.join(sorted(by_name))}")
        out = cls() if base is None else base
        groups: dict[str, dict[str, Any]] = {}
        top: dict[str, Any] = {}
        for name, v in values.items():
            leaf = by_name[name]
            if leaf.group is None:
                top[leaf.field] = v
            else:
                groups.setdefault(leaf.group, {})[leaf.field] = v
        for g, changes in groups.items():
            top[g] = dataclasses.replace(getattr(out, g), **changes)
        return dataclasses.replace(out, **top)

    def flat(self) -> dict[str, Any]:
        """``{public name: value}`` of every leaf (the inverse of :meth:`from_flat`)."""
        return {leaf.name: leaf.get(self) for leaf in leaves()}


@dataclass(frozen=True)
class Leaf:
    """One leaf option: its ``group`` (a field of :class:`CalibrateOptions`, or None at the top), ``field`` in
    the group, public ``name``, ``default``, ``doc`` and its command-line hints (``choices``, ``metavar``,
    ``nargs``, ``kind``: the type of a value, from the field's annotation)."""

    group: str | None
    field: str
    name: str
    default: Any
    doc: str
    choices: tuple | None = None
    metavar: Any = None
    nargs: int | None = None
    kind: type = str

    def get(self, options: CalibrateOptions):
        holder = options if self.group is None else getattr(options, self.group)
        return getattr(holder, self.field)


def _leaves_of(cls, group: str | None) -> list[Leaf]:
    out = []
    for f in dataclasses.fields(cls):
        if "doc" not in f.metadata:
            continue
        m = f.metadata
        kind = next(t for t in (bool, int, float, str) if t.__name__ in str(f.type))
        public = m["name"] or f.name
        out.append(
            Leaf(group, f.name, public, f.default, m["doc"], m["choices"], m["metavar"], m["nargs"], kind)
        )
    return out


def leaves() -> tuple[Leaf, ...]:
    """Every leaf option of :class:`CalibrateOptions`, top level first, then by group."""
    out = _leaves_of(CalibrateOptions, None)
    for f in dataclasses.fields(CalibrateOptions):
        if "doc" not in f.metadata:
            out += _leaves_of(f.default_factory, f.name)
    return tuple(out)


def _document(cls) -> None:
    """Append the numpydoc ``Attributes`` section written from the fields' docs (one source for the docstring,
    the keywords and the command line's help)."""
    lines = ["", "", "    Attributes", "    ----------"]
    for f in dataclasses.fields(cls):
        if "doc" in f.metadata:
            public = f" (keyword and flag: ``{f.metadata['name']}``)" if f.metadata["name"] else ""
            lines += [f"    {f.name} : default {f.default!r}", f"        {f.metadata['doc']}{public}"]
        else:
            lines += [f"    {f.name} : {f.default_factory.__name__}", f"        {f.default_factory.__doc__}"]
    cls.__doc__ = (cls.__doc__ or "") + "\n".join(lines) + "\n    "


for _cls in (InputOptions, FeatureOptions, TwoViewOptions, PriorOptions, OutputOptions, CalibrateOptions):
    _document(_cls)
