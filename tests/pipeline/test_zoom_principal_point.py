"""The rotating path's principal point along a zoom (issue 15): one following the zoom linearly
(``"zoom-pp-known-aspect"``) is kept unless per-frame principal points fit the matches significantly better
(``selfcal.pipeline.stages.rotating._test_zoom_principal_point``, a likelihood-ratio test of the nested models)."""

from __future__ import annotations

import json

import numpy as np

import selfcal
from selfcal.simulate import lens_zoom_sequence


def _calibrate(tmp_path, pp_drift, seed=0):
    z = lens_zoom_sequence(
        seed,
        n_frames=8,
        zoom=3.0,
        n_points=60,
        noise=0.5,
        rotation_deg=5.0,
        sweep_deg=40.0,
        k1=-0.1,
        k1_tele=0.0,
        pp_drift=pp_drift,
    )
    matches = [
        {"i": i, "j": j, "x1": a.tolist(), "x2": b.tolist()} for (i, j), (a, b) in z.linked_matches(2).items()
    ]
    path = tmp_path / "zoom.json"
    path.write_text(json.dumps({"image_size": list(z.image_size), "matches": matches}))
    return z, selfcal.calibrate(path, progress=False)


def _pp_error(z, res) -> float:
    """The worst frame's principal point error, fraction of the width."""
    d = [np.hypot(k.cx - t.cx, k.cy - t.cy) for k, t in zip(res.frames, z.intrinsics, strict=True)]
    return max(d) / z.image_size[0]


def test_a_principal_point_that_stays_put_follows_the_zoom_line(tmp_path):
    z, res = _calibrate(tmp_path, pp_drift=0.0)
    assert res.method == "rotating"
    assert any(str(r).startswith("the principal point follows the zoom") for r in res.reasons)
    assert _pp_error(z, res) < 0.01
    f = np.array([k.fy for k in res.frames]) / np.array([k.fy for k in z.intrinsics]) - 1
    assert np.abs(f).max() < 0.01
    sd = res.diagnostics.frame_stddev
    assert all(s["cx"] > 0 and np.isfinite(s["cx"]) for s in sd)


def test_a_wandering_principal_point_keeps_per_frame_points(tmp_path):
    _, res = _calibrate(tmp_path, pp_drift=3.0)
    assert any(str(r).startswith("per-frame principal points chosen") for r in res.reasons)
