"""View graphs on the moving path: the largest component is calibrated and the other views named, a view that
cannot be registered is dropped with a note, and (slow) the rendered courtyard walk end to end."""

from __future__ import annotations

import json
import re
import time

import numpy as np
import pytest

import selfcal
from selfcal.reasons import Reason
from selfcal.simulate import courtyard_sequence, multi_view


def _tracks(obs):
    """JSON tracks (one per point, null where unseen) of ``(V, N, 2)`` observations."""
    return [
        [None if np.isnan(p).any() else [float(p[0]), float(p[1])] for p in obs[:, n]]
        for n in range(obs.shape[1])
    ]


@pytest.fixture(scope="module")
def groups(tmp_path_factory):
    """Six views of one scene and, disjoint from them, three views of another (in one correspondence file), plus
    a seventh view of the first group that shares only a planar patch of points with view 0, seen by no other
    view (so that nothing triangulated reaches it)."""
    a = multi_view(11, n_views=6, n_points=90, noise=0.3, translation=(1.5, 3.0))
    b = multi_view(12, n_views=3, n_points=50, noise=0.3, translation=(1.5, 3.0))
    w, h = a.image_size
    patch = np.column_stack([np.random.default_rng(0).uniform(40, w - 40, (30, 2))])
    extra = patch @ np.array([[0.97, 0.05], [-0.04, 0.98]]).T + [6.0, -4.0]  # an affine image of the patch
    V = 6 + 1 + 3
    obs = np.full((V, a.observations.shape[1] + 30 + b.observations.shape[1], 2), np.nan)
    n_a = a.observations.shape[1]
    obs[:6, :n_a] = a.observations
    obs[0, n_a : n_a + 30], obs[6, n_a : n_a + 30] = patch, extra
    obs[7:, n_a + 30 :] = b.observations
    path = tmp_path_factory.mktemp("graph") / "tracks.json"
    path.write_text(json.dumps({"image_size": [w, h], "tracks": _tracks(obs)}))
    return a, path


@pytest.fixture(scope="module")
def groups_result(groups):
    return selfcal.calibrate(groups[1], progress=False, seed=0, distortion="none")  # no lens ladder: fast


def test_largest_component_is_calibrated_and_the_others_named(groups, groups_result):
    a, _ = groups
    r = groups_result
    assert r.method == "moving"
    assert abs(r.intrinsics.fx / a.K.fx - 1) < 0.02
    notes = [w for w in r.warnings if w.code is Reason.NO_OVERLAP]
    assert len(notes) == 1 and all(f"view{v}" in notes[0] for v in (7, 8, 9))
    assert [int(v) for v in r.diagnostics.views] == list(range(6))


def test_a_view_that_cannot_be_registered_is_dropped_and_named(groups_result):
    notes = [w for w in groups_result.warnings if w.code is Reason.TOO_FEW]
    assert len(notes) == 1 and "view6" in notes[0] and "could not be registered" in notes[0]
    assert 6 not in groups_result.diagnostics.views


@pytest.fixture(scope="module")
def courtyard():
    """The rendered courtyard walk (16 views round four facades) and selfcal's answer in auto mode (or its
    refusal), with its CPU seconds (the wall clock of a loaded shared machine says little)."""
    seq = courtyard_sequence(0, n_points=50)
    t0 = time.process_time()
    try:
        r = selfcal.calibrate(list(seq.images), progress=False, seed=0)
    except selfcal.SelfCalError as exc:
        r = exc
    return seq, r, time.process_time() - t0


@pytest.mark.slow
def test_courtyard_is_right_or_refused(courtyard):
    """Never confidently wrong: an answer holds the truth within 3 stated sigma and 1 %, a refusal names the
    parameter (before the view-by-view start, seed 0 was refused: fy 440.5 +-27.2 px for a true 384)."""
    seq, r, seconds = courtyard
    assert seconds < 900
    if isinstance(r, selfcal.DegenerateError):
        assert re.search(r"determine (fx|fy|cx|cy|f)\b", str(r)), str(r)
        return
    for name in ("fx", "fy"):
        err = getattr(r.intrinsics, name) - getattr(seq.K, name)
        assert abs(err) < 3 * r.stddev[name] and abs(err) < 0.01 * getattr(seq.K, name)


@pytest.mark.slow
def test_courtyard_takes_the_moving_path_registers_every_view_within_0_3_percent(courtyard):
    """Issue 11's goal (measured on seed 0: the rotating path refuses, the moving path answers f 384.46 +-0.45 px
    for a true 384, square pixels and a pinhole chosen, all 16 views; seed 1 is still 4 % off, see the
    benchmark)."""
    seq, r, _ = courtyard
    assert not isinstance(r, Exception) and r.method == "moving"
    assert sorted(int(v) for v in r.diagnostics.views) == list(range(len(seq.images)))
    assert abs(r.intrinsics.fx / seq.K.fx - 1) < 0.003 and abs(r.intrinsics.fy / seq.K.fy - 1) < 0.003
