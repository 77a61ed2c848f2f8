"""Shared fixtures: seeded generators, the real-image folder ``../shared/data`` (skipped where absent), and
real calibrations for the writers' and the report's tests.

The real results: the REAL ``selfcal.calibrate`` on images rendered by ``selfcal.simulate`` (a room with boxes
seen by a known camera), each run once per session (``real_*`` fixtures):

- ``real_moving``: a camera walking on an arc, 5 views (the moving path: Kruppa, global refinement, bundle
  adjustment); about 6 s.
- ``real_rotating``: a pan-tilt-zoom camera, 6 views, zoom 1x -> 2x (the rotating path, per-frame intrinsics);
  about 4 s.
- ``real_refused``: a camera that only translates, 4 views: ``calibrate`` raises ``DegenerateError`` (the Kruppa
  equations are tautologies); about 4 s. Its images are kept so that the CLI can be run on them.
- ``real_lens``: the moving camera through a webcam's lens (OpenCV k1 -0.266, k2 -0.039, k3 0.238), 8 views of
  800x600, f = 640 (the ``benchmarks/lenses.py`` scene, seed 0), calibrated with ``calibrate``'s defaults: the
  bundle adjustment chooses a radial lens; about 50 s, shared by every test of the lens in the outputs.

Each scene is drawn from its own stream of one seed, so a run is reproducible and a scene does not depend on which
other scenes a session renders. The true camera rides along (``Real.sequence``); the result is left as the pipeline
made it (``Real.with_truth`` adds the truth to its diagnostics as ``selfcal demo`` does, for the report).
"""

from __future__ import annotations

import os

# Small LAPACK calls run far slower with threaded OpenBLAS on a loaded 2-core machine; set before numpy loads.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import dataclasses  # noqa: E402
import functools  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import selfcal  # noqa: E402
from selfcal import Intrinsics  # noqa: E402
from selfcal.errors import DegenerateError  # noqa: E402
from selfcal.records import CalibrationResult  # noqa: E402
from selfcal.simulate import (  # noqa: E402
    PolynomialLens,
    moving_sequence,
    rotating_sequence,
    translation_sequence,
)

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def shared_data() -> Path:
    """``../shared/data`` next to the project root; tests that need it skip with the reason where it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real-image data not found at {SHARED_DATA} (a user's checkout has no ../shared/data)")
    return SHARED_DATA


SEED = 0
#: Features per image: sub-percent focal on these 640x480 views, few enough for a few seconds per scene.
MAX_FEATURES = 2000
#: The lens scene's camera and lens (``benchmarks/lenses.py``'s "webcam").
LENS_K = Intrinsics(640.0, 640.0, 403.0, 296.0)
WEBCAM = PolynomialLens(-0.266, -0.039, 0.238)


@dataclass(frozen=True)
class Real:
    """One real run: the rendered ``sequence`` (images and truth), the ``result`` or the ``error`` it raised,
    and its wall time."""

    sequence: object
    result: CalibrationResult | None
    error: DegenerateError | None
    seconds: float

    @property
    def images(self) -> list[np.ndarray]:
        return list(self.sequence.images)

    def with_truth(self) -> CalibrationResult:
        """The result with the true camera in ``diagnostics.truth`` (and ``truth_frames`` for a zoom), as the
        demo fills them."""
        frames = tuple(self.sequence.intrinsics) if self.result.frames is not None else None
        truth = frames[0] if frames is not None else self.sequence.K
        diag = dataclasses.replace(self.result.diagnostics, truth=truth, truth_frames=frames)
        return dataclasses.replace(self.result, diagnostics=diag)


def _stream(k: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(SEED).spawn(3)[k])


def _run(sequence, **options) -> Real:
    """``selfcal.calibrate`` on the sequence's images with ``options`` (the seeded small runs' when none)."""
    options = options or {"seed": SEED, "max_features": MAX_FEATURES}
    t0 = time.perf_counter()
    try:
        result = selfcal.calibrate(list(sequence.images), progress=False, **options)
    except DegenerateError as exc:
        return Real(sequence, None, exc, time.perf_counter() - t0)
    return Real(sequence, result, None, time.perf_counter() - t0)


@functools.cache
def _moving() -> Real:
    return _run(moving_sequence(_stream(0), n_views=5))


@functools.cache
def _rotating() -> Real:
    return _run(rotating_sequence(_stream(1), n_views=6))


@functools.cache
def _refused() -> Real:
    return _run(translation_sequence(_stream(2), n_views=4))


@functools.cache
def _lens() -> Real:
    seq = moving_sequence(SEED, n_views=8, K=LENS_K, image_size=(800, 600), distortion=WEBCAM)
    return _run(seq, seed=SEED)


@pytest.fixture(scope="session")
def real_moving() -> Real:
    """The moving camera's real result (fails, naming the pipeline's refusal, if there is none)."""
    return _needs_result(_moving())


@pytest.fixture(scope="session")
def real_rotating() -> Real:
    """The rotating, zooming camera's real result."""
    return _needs_result(_rotating())


@pytest.fixture(scope="session")
def real_refused() -> Real:
    """The translating camera's real run: ``error`` is the ``DegenerateError``, ``result`` None."""
    real = _refused()
    if real.error is None:
        pytest.fail(
            f"calibrate was expected to refuse a pure translation but returned {real.result.method!r}"
        )
    return real


@pytest.fixture(scope="session")
def real_lens() -> Real:
    """The moving camera through the webcam's lens: its real result, checked to have chosen a radial lens (not
    ``PINHOLE``) and a focal length within 1 % of the truth before any output test reads it."""
    real = _needs_result(_lens())
    lens, fx = real.result.lens, real.result.intrinsics.fx
    if lens is None or lens.model == "PINHOLE":
        pytest.fail(f"the bundle adjustment chose no lens for the webcam's images: {lens!r}")
    if abs(fx / LENS_K.fx - 1) > 0.01:
        pytest.fail(f"the lens scene's focal length is {fx:.2f} px, over 1 % from {LENS_K.fx}")
    return real


def _needs_result(real: Real) -> Real:
    if real.result is None:
        pytest.fail(f"the real pipeline refused a scene it calibrates: {real.error!r}")
    return real
