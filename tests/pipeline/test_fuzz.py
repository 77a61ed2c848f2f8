"""Property tests: random bytes as images and random matches never crash with anything but ``SelfCalError``."""

from __future__ import annotations

import json

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from selfcal import SelfCalError, calibrate
from selfcal.pipeline import read_image

PNG = b"\x89PNG\r\n\x1a\n"
JPEG = b"\xff\xd8\xff\xe0"


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(head=st.sampled_from([b"", PNG, JPEG, b"BM", b"P5\n"]), body=st.binary(max_size=600))
def test_random_bytes_as_an_image(tmp_path, head, body):
    p = tmp_path / "r.img"
    p.write_bytes(head + body)
    try:
        img = read_image(p)
    except SelfCalError:
        return
    assert img.dtype == np.uint8 and img.ndim == 2


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    seed=st.integers(0, 2**32 - 1),
    n_views=st.integers(2, 4),
    n=st.integers(0, 40),
    structured=st.booleans(),
)
def test_random_matches_through_calibrate(tmp_path, seed, n_views, n, structured):
    rng = np.random.default_rng(seed)
    matches = []
    for i in range(n_views - 1):
        x1 = rng.uniform(0, 320, (n, 2))
        # structured: a shifted copy (a translation, a homography) rather than noise
        x2 = x1 + rng.normal(5, 1, 2) if structured else rng.uniform(0, 320, (n, 2))
        matches.append({"i": i, "j": i + 1, "x1": x1.tolist(), "x2": x2.tolist()})
    p = tmp_path / "m.json"
    p.write_text(json.dumps({"image_size": [320, 240], "matches": matches}))
    try:
        r = calibrate(p, progress=False)
    except SelfCalError:
        return
    assert np.isfinite(r.intrinsics.params).all()
