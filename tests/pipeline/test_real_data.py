"""The real image sets of ``../shared/data`` through ``selfcal.calibrate``, as README reports them (slow: minutes
each; ``pytest -m slow``). Each test skips, naming the folder, only where ``../shared/data`` is absent (the
``shared_data`` fixture); a set that is present and fails is a failure."""

from __future__ import annotations

import numpy as np
import pytest

import selfcal
from selfcal.errors import DegenerateError
from selfcal.reasons import Reason

pytestmark = pytest.mark.slow


def _images(folder, pattern):
    paths = sorted(folder.glob(pattern))
    if not paths:
        pytest.fail(f"{folder} holds no {pattern}: the data set is incomplete")
    return paths


def test_strecha_entry_p10(shared_data):
    """10 views of a building, 3072x2048, reference K from a target: fx, fy within 0.3 %, the principal point
    within 1 % of the width, each reference value within 3 stated sigma (README: -0.24 %, +0.29 %, (+1.8, -5.1)
    px, within 1.1 sigma)."""
    d = shared_data / "strecha-entry-P10"
    ref = np.loadtxt(d / "K.txt")
    r = selfcal.calibrate(_images(d / "images", "*.jpg"), progress=False, seed=0)
    i, sd = r.intrinsics, r.stddev
    assert r.method == "moving"
    for name, truth in (("fx", ref[0, 0]), ("fy", ref[1, 1])):
        value = getattr(i, name)
        assert abs(value / truth - 1) < 0.003, f"{name} {value:.1f} vs {truth}"
        assert abs(value - truth) < 3 * sd[name], f"{name}: {value - truth:+.1f} px, sigma {sd[name]:.1f}"
    w = r.image_size[0]
    for name, truth in (("cx", ref[0, 2]), ("cy", ref[1, 2])):
        value = getattr(i, name)
        assert abs(value - truth) < 0.01 * w, f"{name} {value:.1f} vs {truth}"
        assert abs(value - truth) < 3 * sd[name], f"{name}: {value - truth:+.1f} px, sigma {sd[name]:.1f}"
    # the stated sigma is not inflated either: a few pixels on a 2760 px focal (README: 6-8 px)
    assert max(sd["fx"], sd["fy"]) < 0.005 * ref[0, 0]


def test_temple_ring_is_refused(shared_data):
    """16 views on a ring about one axis (a critical motion): a refusal with a reason, never a number."""
    d = shared_data / "middlebury-temple-ring"
    with pytest.raises(DegenerateError) as err:
        selfcal.calibrate(_images(d, "*.png"), progress=False, seed=0)
    assert err.value.code is not Reason.OTHER and str(err.value)


def test_oxford_boat_is_refused(shared_data):
    """Zoom and rotation about the optical axis: the focal lengths are undetermined, said so."""
    d = shared_data / "oxford-boat"
    images = sorted(p for p in d.iterdir() if p.suffix.lower() in (".png", ".jpg", ".pgm", ".ppm"))
    if not images:
        pytest.fail(f"{d} holds no images")
    with pytest.raises(DegenerateError) as err:
        selfcal.calibrate(images, progress=False, seed=0)
    assert err.value.code is not Reason.OTHER
