"""The mode decision: which path the pairs' configurations support, every refusal with its reason, and the
fallback of ``mode="auto"`` from one path to the other."""

from __future__ import annotations

import importlib
from types import SimpleNamespace as NS

import numpy as np
import pytest

from selfcal import DegenerateError, InputError, calibrate
from selfcal.linalg import rotation_from_rotvec
from selfcal.pipeline import choose_mode
from selfcal.pipeline.choose import Decision, is_pure_translation
from selfcal.pipeline.geometry import translation_rms
from selfcal.pipeline.stages import rotating
from selfcal.reasons import Reason
from selfcal.records import Configuration as C
from selfcal.simulate import plane_sequence, two_view


def pair(config, F=None, H=None, T_rms=50.0):
    return NS(configuration=config, F=F, H=H, i=0, j=1, F_rms=0.3, T_rms=T_rms)


F_GENERAL = two_view(0).F


def test_auto_rotating_and_moving():
    d = choose_mode([pair(C.PANORAMIC, H=np.eye(3))] * 3 + [pair(C.GENERAL, F_GENERAL)])
    assert d.mode == "rotating" and "3 of 4" in d.reasons[0]
    d = choose_mode([pair(C.GENERAL, F_GENERAL)] * 3 + [pair(C.PANORAMIC, H=np.eye(3))])
    assert d.mode == "moving" and d.configuration is C.GENERAL and "3 of 4" in d.reasons[0]


def test_translation_model_fit_separates_translation_from_general_motion(rng):
    K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    X = rng.uniform([-2, -2, 4], [2, 2, 8], (60, 3))
    x1 = X @ K.T
    x1 = x1[:, :2] / x1[:, 2:]
    for t, R, pure in (
        (np.array([0.3, 0.1, 0.2]), np.eye(3), True),
        (np.array([0.3, 0.1, 0.2]), None, False),
    ):
        if R is None:
            R = rotation_from_rotvec(np.array([0.05, 0.12, 0.02]))
        x2 = (X @ R.T + t) @ K.T
        x2 = x2[:, :2] / x2[:, 2:] + rng.normal(scale=0.2, size=(60, 2))
        rms = translation_rms(x1, x2)
        assert (rms < 0.5) if pure else (rms > 3.0)


def test_pure_translation_is_refused():
    with pytest.raises(DegenerateError, match="pure translation: 3 of 3") as exc:
        choose_mode([pair(C.GENERAL, F_GENERAL, T_rms=0.3)] * 3)
    assert exc.value.code is Reason.PURE_TRANSLATION
    with pytest.raises(DegenerateError, match="pure translation"):
        choose_mode([pair(C.PLANAR, F_GENERAL, np.eye(3), T_rms=0.25)] * 4, mode="moving")
    assert is_pure_translation(pair(C.GENERAL, T_rms=0.5)) and not is_pure_translation(pair(C.GENERAL))


def test_homographies_that_are_not_rotations_mean_a_zoom_or_a_plane():
    d = choose_mode([pair(C.PLANAR, F_GENERAL, np.eye(3))] * 3 + [pair(C.GENERAL, F_GENERAL)])
    assert d.mode == "rotating" and d.configuration is C.PLANAR and "zooms" in d.reasons[0]


def test_no_usable_pair():
    with pytest.raises(DegenerateError, match="no image pair shares enough consistent matches") as exc:
        choose_mode([pair(C.DEGENERATE)] * 2, names=["a.png", "b.png"])
    assert exc.value.code is Reason.NO_OVERLAP
    with pytest.raises(DegenerateError, match="at least two overlapping views") as exc:
        choose_mode([])
    assert exc.value.code is Reason.TOO_FEW


def test_forced_modes_warn_when_evidence_disagrees():
    pano = [pair(C.PANORAMIC, F_GENERAL, np.eye(3))] * 3 + [pair(C.GENERAL, F_GENERAL, np.eye(3))]
    d = choose_mode(pano, mode="moving")
    assert d.mode == "moving" and "pure rotation" in d.warnings[0]
    assert d.warnings[0].code is Reason.EVIDENCE_DISAGREES
    d = choose_mode([pair(C.GENERAL, F_GENERAL, np.eye(3))] * 2, mode="rotating")
    assert d.mode == "rotating" and "parallax" in d.warnings[0]
    with pytest.raises(DegenerateError, match="general epipolar geometry, found none") as exc:
        choose_mode([pair(C.PANORAMIC, H=np.eye(3))], mode="moving")
    assert exc.value.code is Reason.EVIDENCE_DISAGREES
    assert choose_mode([pair(C.GENERAL, F_GENERAL)], mode="distortion").mode == "distortion"
    with pytest.raises(InputError, match="mode must be one of"):
        choose_mode([], mode="zoom")


pipeline = importlib.import_module("selfcal.pipeline.calibrate")


def test_fallback_rules():
    planar = Decision("rotating", C.PLANAR, ())
    plane = DegenerateError("planar scene", code=Reason.PLANAR_SCENE)
    two_general = [pair(C.GENERAL, F_GENERAL)] * 2 + [pair(C.PLANAR, F_GENERAL, np.eye(3))] * 6
    assert pipeline.fallback(planar, plane, two_general, "auto")[:2] == ("moving", C.GENERAL)
    assert (
        pipeline.fallback(planar, plane, two_general[1:], "auto") is None
    )  # one general pair: no moving camera
    assert pipeline.fallback(planar, plane, two_general, "rotating") is None  # a forced mode is obeyed
    # conjugate rotations are the evidence of a rotating camera: its refusal stands
    assert pipeline.fallback(Decision("rotating", C.PANORAMIC, ()), plane, two_general, "auto") is None
    moving = Decision("moving", C.GENERAL, ())
    critical = DegenerateError("critical", code=Reason.CRITICAL_MOTION)
    assert pipeline.fallback(moving, critical, two_general, "auto")[:2] == ("rotating", C.PLANAR)
    assert (
        pipeline.fallback(moving, DegenerateError("x", code=Reason.NO_OVERLAP), two_general, "auto") is None
    )


def test_both_refusals_are_named_the_more_specific_leading():
    plane = DegenerateError("planar scene: no rotating camera", code=Reason.PLANAR_SCENE)
    few = DegenerateError("too few tracks", code=Reason.TOO_FEW, parameters=("fx",))
    for first, second in ((plane, few), (few, plane)):
        e = pipeline.both_refused("a", first, "b", second)
        assert e.code is Reason.PLANAR_SCENE and e.parameters == ()
        assert str(e).startswith(
            "planar scene: no rotating camera (the "
        ) and "refused too: too few tracks" in str(e)
    tie = pipeline.both_refused(
        "moving", few, "rotating", DegenerateError("no overlap", code=Reason.NO_OVERLAP)
    )
    assert tie.code is Reason.TOO_FEW and tie.parameters == ("fx",)  # a tie: the first path's


def forced(decision_mode, configuration):
    """A ``choose_mode`` that decides ``decision_mode`` whatever the pairs say (the evidence stays counted)."""

    def choose(pairs, **kwargs):
        d = choose_mode(pairs, **kwargs)
        return Decision(decision_mode, configuration, ("forced by the test",), d.warnings, d.counts)

    return choose


def refuse(code):
    def run(*args, **kwargs):
        raise DegenerateError(f"stub refusal ({code.name})", code=code)

    return run


@pytest.mark.slow  # ~45 s: two full paths; the refusals it chains are each checked in the default run below
def test_a_rotating_fit_of_a_moving_camera_falls_back_to_the_moving_path(monkeypatch, moving_small):
    """The homographies of a moving camera (a dominant plane, or a wide view of a distant scene) taken for a zoom:
    the rotating fit is not one camera, so the moving path answers, and says why."""
    monkeypatch.setattr(pipeline, "choose_mode", forced("rotating", C.PLANAR))
    r = calibrate(list(moving_small.images), progress=False)
    assert r.method == "moving" and r.configuration is C.GENERAL
    assert abs(r.intrinsics.fx / moving_small.K.fx - 1) < 0.01
    (note,) = [w for w in r.warnings if w.code is Reason.FALLBACK]
    assert note.startswith("the rotating path refused (planar scene: ")
    assert "the moving path answered: 4 pairs have a general epipolar geometry" in note
    assert any(x.startswith("fell back to the moving path") for x in r.reasons)
    assert any(x.startswith("final check: residual RMS") for x in r.reasons)  # the fallback was judged too


def test_each_rotating_check_alone_refuses_that_fit(monkeypatch, moving_small):
    """The rotating camera fitted to the moving one: its transfer residual, then (without that check) its
    per-frame aspect each reject it; the moving path is stubbed, so both refusals are named."""
    monkeypatch.setattr(pipeline, "choose_mode", forced("rotating", C.PLANAR))
    monkeypatch.setattr(pipeline.moving, "run", refuse(Reason.TOO_FEW))
    monkeypatch.setattr(rotating, "PLANAR_RMS", np.inf)
    with pytest.raises(DegenerateError, match=r"transfer RMS .* px is [3-9].* times the pair's own") as exc:
        calibrate(list(moving_small.images), progress=False)
    assert exc.value.code is Reason.PLANAR_SCENE and "the moving path refused too: stub refusal" in str(
        exc.value
    )
    monkeypatch.setattr(rotating, "TRANSFER_FACTOR", np.inf)
    # the pinhole fit: with --distortion auto a per-frame k1 soaks up enough parallax that the aspects agree
    # within their (wider) uncertainty, and the transfer check above is the guard that remains; square pixels
    # (the rotating path's BIC choice here) leave no per-frame aspect, and the residual check refuses
    with pytest.raises(
        DegenerateError,
        match=r"not one lens: the aspect fx/fy of frame \d|the model does not explain the matches",
    ) as exc:
        calibrate(list(moving_small.images), progress=False, distortion="none")
    assert exc.value.code is Reason.INCONSISTENT


def test_a_refused_moving_path_falls_back_to_a_zooming_camera(monkeypatch, rotating_small):
    monkeypatch.setattr(pipeline, "choose_mode", forced("moving", C.GENERAL))
    monkeypatch.setattr(pipeline.moving, "run", refuse(Reason.CRITICAL_MOTION))
    r = calibrate(list(rotating_small.images), progress=False)
    assert r.method == "rotating" and abs(r.intrinsics.fx / rotating_small.intrinsics[0].fx - 1) < 0.06
    (note,) = [w for w in r.warnings if w.code is Reason.FALLBACK]
    assert "the moving path refused (stub refusal (CRITICAL_MOTION))" in note and "10 pairs" in note
    assert any(x.startswith("one rotating camera explains the homographies of 10 pairs") for x in r.reasons)


def test_a_plane_seen_by_a_moving_camera_is_refused():
    seq = plane_sequence(0, n_views=3, n_points=0, image_size=(320, 240))
    with pytest.raises(DegenerateError, match="planar scene") as exc:
        calibrate(list(seq.images), progress=False)
    assert exc.value.code is Reason.PLANAR_SCENE
