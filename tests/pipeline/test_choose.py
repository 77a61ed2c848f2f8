"""The mode decision: which path the pairs' configurations support, and every refusal with its reason."""

from __future__ import annotations

from types import SimpleNamespace as NS

import numpy as np
import pytest

from selfcal import DegenerateError, InputError
from selfcal.linalg import rotation_from_rotvec
from selfcal.pipeline import choose_mode
from selfcal.pipeline.choose import is_pure_translation
from selfcal.pipeline.geometry import translation_rms
from selfcal.reasons import Reason
from selfcal.records import Configuration as C
from selfcal.simulate import two_view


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
