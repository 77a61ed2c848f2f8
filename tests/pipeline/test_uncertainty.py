"""The pipeline's stated uncertainty, end to end: ``selfcal.calibrate`` on correspondence files of known scenes
states standard deviations whose z-scores have a root mean square near 1 (neither inflated nor optimistic).
The library's bundle adjustment has the same test and a 95 % coverage test (tests/motion/test_bundle.py); this
one checks what a user reads, after the pipeline's own choices (square pixels, the lens, the sandwich)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from selfcal import DegenerateError, Intrinsics, calibrate
from selfcal.simulate import multi_view


def _z(tmp_path, seed: int) -> list[float] | None:
    scene = multi_view(
        np.random.default_rng(seed),
        K=Intrinsics(700.0, 700.0, 262.0, 250.0),
        n_views=6,
        n_points=120,
        noise=0.5,
        rotation_deg=(10.0, 30.0),
        translation=(1.5, 3.0),
    )
    obs = scene.observations
    tracks = [[None if np.isnan(q[0]) else q.tolist() for q in obs[:, k]] for k in range(obs.shape[1])]
    p = tmp_path / f"tracks{seed}.json"
    p.write_text(json.dumps({"image_size": list(scene.image_size), "tracks": tracks}))
    try:
        r = calibrate(p, progress=False)
    except DegenerateError:
        return None
    return [(getattr(r.intrinsics, n) - getattr(scene.K, n)) / r.stddev[n] for n in ("fx", "cx", "cy")]


@pytest.mark.slow  # about 5 s per scene
def test_stated_sigma_is_neither_inflated_nor_optimistic(tmp_path):
    # 16 scenes: the RMS of an honest z over 16 draws lies in [0.65, 1.35] (95 %); doubled sigmas put it near
    # 0.5, halved ones near 2
    z = np.array([v for v in (_z(tmp_path, s) for s in range(16)) if v is not None])
    assert len(z) >= 12, f"{16 - len(z)} of 16 scenes refused"
    rms = np.sqrt(np.mean(z**2, axis=0))
    assert np.all((0.6 < rms) & (rms < 1.5)), rms
