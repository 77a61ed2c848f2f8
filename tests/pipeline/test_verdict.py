"""The final checks (``selfcal.pipeline.stages.verdict``): each refuses a crafted answer that violates it, with
its code and numbers, and passes the rendered cameras the pipeline calibrates."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace as NS

import numpy as np
import pytest

from selfcal import DegenerateError, Intrinsics
from selfcal.pipeline.options import CalibrateOptions
from selfcal.pipeline.stages import verdict
from selfcal.pipeline.stages.answer import Answer
from selfcal.pipeline.stages.moving import PLAUSIBLE_FOCAL
from selfcal.reasons import Reason
from selfcal.records import Configuration as C

SIZE = (640, 480)
SD = {"fx": 2.0, "fy": 2.0, "cx": 1.5, "cy": 1.5}
GOOD = Answer(Intrinsics(600, 600, 330, 235), stddev=SD, residuals=np.full(100, 0.3))
PAIRS = [NS(configuration=C.GENERAL, F_rms=0.25, H_rms=np.inf)] * 4 + [
    NS(configuration=C.PLANAR, F_rms=0.3, H_rms=0.3),
    NS(configuration=C.DEGENERATE, F_rms=9.0, H_rms=9.0),
]


def judge(answer, pairs=PAIRS):
    return verdict.run(answer, SIZE, CalibrateOptions(), (), distortion_estimated=False, pairs=pairs)


def test_a_good_answer_passes_and_says_what_was_measured():
    assert verdict.noise_level(PAIRS) == 0.25  # the degenerate pair does not count
    out = judge(GOOD)
    assert out.warnings == () and out.reasons == (
        "final check: residual RMS 0.3 px, 1.2 times the two-view noise level (0.25 px; at most 3 allowed)",
    )
    assert judge(GOOD, pairs=()).reasons == ()  # nothing to compare with: no claim


@pytest.mark.parametrize(
    "K, named, words",
    [
        (Intrinsics(600, 600, 330, 480.5), ("cy",), "cy 480.5 px lies outside the 640x480 image"),
        (Intrinsics(600, 600, -3, -1), ("cx", "cy"), "cx -3.0 px lies outside"),
        (Intrinsics(30, 600, 330, 235), ("fx",), "fx 30.0 px is not a focal length of a 640x480 image"),
        (Intrinsics(600, 90000, 330, 235), ("fy",), r"fy 90000.0 px .*40 to 80000 px"),
    ],
)
def test_not_a_physical_camera_is_refused(K, named, words):
    with pytest.raises(DegenerateError, match=words) as exc:
        judge(replace(GOOD, intrinsics=K, stddev={n: 0.1 for n in SD}))
    assert exc.value.code is Reason.IMPLAUSIBLE and exc.value.parameters == named
    assert PLAUSIBLE_FOCAL == (0.05, 100.0)  # the one range, shared with the moving path's Kruppa start


def test_a_frame_of_a_zoom_outside_the_image_is_refused():
    frames = (GOOD.intrinsics, Intrinsics(900, 900, 700, 235))
    with pytest.raises(DegenerateError, match=r"cx 700.0 px lies outside.*\(frame 1\)") as exc:
        judge(replace(GOOD, frames=frames))
    assert exc.value.code is Reason.IMPLAUSIBLE


def test_residuals_beyond_the_two_view_noise_are_refused():
    judge(replace(GOOD, residuals=np.full(100, 0.74)))  # 2.96 times: allowed
    with pytest.raises(DegenerateError, match=r"residual RMS 0.8 px is 3.2 times .*\(0.25 px") as exc:
        judge(replace(GOOD, residuals=np.full(100, 0.8)))
    assert exc.value.code is Reason.INCONSISTENT


def test_frames_whose_aspect_varies_are_not_one_lens():
    frames = tuple(Intrinsics(f * a, f, 330, 235) for f, a in ((600, 1.0), (700, 1.0), (800, 1.04)))
    sd = ({"fx": 2.0, "fy": 2.0, "cx": 1.0, "cy": 1.0},) * 3
    with pytest.raises(
        DegenerateError, match=r"aspect fx/fy of frame 2 \(1.04\) is .* standard deviations"
    ) as e:
        judge(replace(GOOD, frames=frames, frame_stddev=sd))
    assert e.value.code is Reason.INCONSISTENT and e.value.parameters == ("fx", "fy")
    # the same spread within a large uncertainty, or a model that shares the aspect: one lens
    judge(replace(GOOD, frames=frames, frame_stddev=({"fx": 20.0, "fy": 20.0},) * 3))
    same = tuple(Intrinsics(f, f, 330, 235) for f in (600, 700, 800))
    judge(replace(GOOD, frames=same, frame_stddev=({"fx": 0.1, "fy": 0.1},) * 3))


def as_answer(r):
    """The answer behind a CalibrationResult, as the verdict stage saw it."""
    d = r.diagnostics
    return Answer(
        r.intrinsics, stddev=r.stddev, frames=r.frames, frame_stddev=d.frame_stddev, residuals=d.residuals
    ), d.pairs


@pytest.mark.parametrize("which", ["moving_small_result", "rotating_small_result"])
def test_rendered_cameras_pass_the_final_checks(which, request):
    r = request.getfixturevalue(which)
    answer, pairs = as_answer(r)
    out = verdict.run(
        answer, r.image_size, CalibrateOptions(), r.warnings, distortion_estimated=False, pairs=pairs
    )
    assert any(x.startswith("final check: residual RMS") for x in r.reasons)
    rms = np.sqrt(np.mean(answer.residuals**2))
    # measured: 0.51 (moving: the bundle adjustment fits better than one pair's F), 1.1 (rotating)
    assert rms < 1.5 * verdict.noise_level(pairs) and out.determinacy == r.determinacy


def test_exact_correspondences_are_not_inconsistent():
    """Noise-free matches: a two-view RMS of 1e-14 px and a refinement at 1e-9 px are both exact."""
    pairs = [NS(configuration=C.GENERAL, F_rms=2e-14, H_rms=np.inf)] * 3
    answer = Answer(Intrinsics(500, 500, 320, 240), residuals=np.full(50, 6e-10))
    assert "times the two-view noise level" in verdict.check_residual(answer, pairs)
