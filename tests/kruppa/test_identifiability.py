"""Identifiability from the singular values of the linearised Kruppa constraints."""

import numpy as np
import pytest

from selfcal.errors import DegenerateError
from selfcal.kruppa import check_identifiable, identifiability
from selfcal.linalg import rotation_from_rotvec
from selfcal.reasons import Reason
from selfcal.simulate import fundamental_from_motion, lf_intrinsics


def _about_axis(axis, rng, n=4):
    cam = lf_intrinsics()
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return [
        fundamental_from_motion(cam, cam, rotation_from_rotvec(axis * np.deg2rad(a)), rng.normal(size=3))
        for a in np.linspace(15, 45, n)
    ]


def test_general_displacements_determine_everything(rng, random_fundamentals):
    ident = identifiability(
        random_fundamentals(rng, lf_intrinsics(), 3), lf_intrinsics(), image_size=(512, 512)
    )
    assert ident.identifiable and ident.singular_values[-1] > 1e-3 * ident.singular_values[0]


def test_two_displacements_leave_one_direction_free(rng, random_fundamentals):
    ident = identifiability(
        random_fundamentals(rng, lf_intrinsics(), 2), lf_intrinsics(), image_size=(512, 512)
    )
    assert ident.null_directions.shape == (5, 1) and ident.undetermined


@pytest.mark.parametrize(
    "axis, zero_skew, named",
    [([1, 0, 0], False, "alpha_u"), ([0, 0, 1], True, "alpha_v"), ([0, 1, 0], True, "alpha_v")],
)
def test_rotations_about_one_axis_are_degenerate(rng, axis, zero_skew, named):
    Fs = _about_axis(axis, rng)
    ident = identifiability(Fs, lf_intrinsics(), zero_skew=zero_skew, image_size=(512, 512))
    assert ident.singular_values[-1] < 1e-6 * ident.singular_values[0]
    assert named in ident.undetermined
    with pytest.raises(DegenerateError, match=f"undetermined: .*{named}") as e:
        check_identifiable(Fs, lf_intrinsics(), zero_skew=zero_skew, image_size=(512, 512))
    assert e.value.code is Reason.UNDETERMINED_PARAMETER and named in e.value.parameters
