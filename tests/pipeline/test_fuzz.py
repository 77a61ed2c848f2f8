"""Property tests: random bytes as images, random matches, random correspondence files and random option values
on the command line never crash with anything but a one-line ``SelfCalError`` (exit 2, one line on stderr);
random matches of no camera are refused; random small scenes of a known camera are right or refused (slow)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from selfcal import DegenerateError, InputError, SelfCalError, calibrate, cli
from selfcal.pipeline import read_correspondences, read_image
from selfcal.pipeline.options import leaves
from selfcal.reasons import Reason
from selfcal.simulate import multi_view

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
def test_random_matches_are_refused(tmp_path, seed, n_views, n, structured):
    """Matches of no camera (noise, or one image shift copied: no rotation of a camera makes it) hold no
    calibration: every answer would be wrong, so the only right outcome is a refusal."""
    rng = np.random.default_rng(seed)
    matches = []
    for i in range(n_views - 1):
        x1 = rng.uniform(0, 1, (n, 2)) * (319, 239)  # inside the image: refused for their geometry
        # structured: a shifted copy (a translation, a homography) rather than noise
        x2 = x1 + rng.normal(5, 1, 2) if structured else rng.uniform(0, 1, (n, 2)) * (319, 239)
        x2 = np.clip(x2, 0, (319, 239))
        matches.append({"i": i, "j": i + 1, "x1": x1.tolist(), "x2": x2.tolist()})
    p = tmp_path / "m.json"
    p.write_text(json.dumps({"image_size": [320, 240], "matches": matches}))
    with pytest.raises(SelfCalError) as err:
        calibrate(p, progress=False)
    assert "\n" not in str(err.value)


def _right(result, K) -> list[str]:
    """What is wrong with ``result`` against the true ``K``.

    Wrong: a parameter more than 4 stated sigma from the truth (or estimated without a sigma), or a focal length
    more than 1 % off that the answer does not name as weakly determined (a ``WEAK_PARAMETER`` note). 4 sigma,
    not 3: an example draws four parameters and a run eight examples, so an honest Gaussian sigma would fail a
    3-sigma bound in 8 % of runs (0.27 % x 32), a 4-sigma one in 0.2 %; whether the stated intervals cover at
    their level is tested over many trials in ``tests/motion/test_bundle.py``."""
    weak = {p for w in result.warnings if w.code is Reason.WEAK_PARAMETER for p in w.parameters}
    wrong = []
    for name in ("fx", "fy", "cx", "cy"):
        est, truth = getattr(result.intrinsics, name), getattr(K, name)
        sd = result.stddev.get(name)
        if name in ("fx", "fy") and abs(est / truth - 1) > 0.01 and name not in weak:
            wrong.append(
                f"{name} {est:.1f} is {100 * (est / truth - 1):+.2f} % from {truth:.1f}, not said weak"
            )
        if sd is None or abs(est - truth) > 4 * sd:
            wrong.append(f"{name} {est:.1f} vs {truth:.1f}: outside 4 sigma ({sd})")
    return wrong


@pytest.mark.slow
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    seed=st.integers(0, 2**32 - 1),
    n_views=st.integers(3, 6),
    n_points=st.integers(20, 150),
    noise=st.sampled_from([0.1, 0.5, 1.0]),
    rotation=st.sampled_from([(0.5, 3.0), (5.0, 15.0), (10.0, 30.0)]),
)
# found by this test: three of six views kept, 18 tracks at 1 px; answered weak (fx -3.7 %, said weak; cy 3.35
# sigma off), which is right by this definition
@example(seed=5114220, n_views=6, n_points=20, noise=1.0, rotation=(5.0, 15.0))
def test_right_or_refused(tmp_path, seed, n_views, n_points, noise, rotation):
    """Small random scenes of a known camera as correspondence files: ``calibrate`` either refuses
    (``DegenerateError`` / ``InputError``) or answers right (:func:`_right`; about a minute per example here:
    slow)."""
    scene = multi_view(
        np.random.default_rng(seed),
        n_views=n_views,
        n_points=n_points,
        noise=noise,
        rotation_deg=rotation,
        translation=(1.5, 3),
    )
    obs = scene.observations
    tracks = [[None if np.isnan(q[0]) else q.tolist() for q in obs[:, k]] for k in range(obs.shape[1])]
    p = tmp_path / "tracks.json"
    p.write_text(json.dumps({"image_size": list(scene.image_size), "tracks": tracks}))
    try:
        r = calibrate(p, progress=False)
    except (DegenerateError, InputError):
        return
    assert not _right(r, scene.K), _right(r, scene.K)


_numbers = st.one_of(
    st.integers(-3, 70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e300, -1e300, 10**30, 331.8, 0.5]),
)
_anything = st.recursive(
    st.one_of(st.none(), st.booleans(), _numbers, st.text(max_size=4)),
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=3), inner, max_size=3)
    ),
    max_leaves=12,
)
_point = st.one_of(
    st.lists(_numbers, min_size=2, max_size=2), st.lists(st.floats(0, 63), min_size=2, max_size=2), _anything
)
_match = st.fixed_dictionaries(
    {"i": st.one_of(st.integers(-1, 3), _anything), "j": st.one_of(st.integers(-1, 3), _anything)},
    optional={"x1": st.lists(_point, max_size=4), "x2": st.lists(_point, max_size=4), "extra": _anything},
)
_document = st.fixed_dictionaries(
    {},
    optional={
        "image_size": st.one_of(st.just([64, 48]), st.lists(_numbers, max_size=3), _anything),
        "views": st.one_of(st.lists(st.text(max_size=3), max_size=4), _anything),
        "matches": st.one_of(st.lists(_match, max_size=4), _anything),
        "tracks": st.one_of(
            st.lists(st.lists(st.one_of(st.none(), _point), max_size=3), max_size=4), _anything
        ),
    },
)
_cell = st.one_of(_numbers.map(str), st.text(alphabet='0123456789.-e,"x ', max_size=6))
_csv = st.lists(st.lists(_cell, min_size=0, max_size=8).map(",".join), max_size=6).map(
    lambda rows: "\n".join(["# image_size: 64 48", "i,j,x1,y1,x2,y2", *rows])
)


def _only_one_line_input_errors(path):
    try:
        c = read_correspondences(path, image_size=(64, 48))
    except InputError as exc:
        assert "\n" not in str(exc) and str(path) in str(exc)
        return
    W, H = c.image_size
    for k in c.keypoints:  # what is accepted lies inside its image
        assert np.all((k >= -1) & (k <= np.array([W, H])))
    assert len(c.names) == c.n_views and all(0 <= i < j < c.n_views for i, j in c.matches)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(doc=_document)
def test_random_json_correspondences_give_one_line_input_errors(tmp_path, doc):
    p = tmp_path / "m.json"
    p.write_text(json.dumps(doc))
    _only_one_line_input_errors(p)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=_csv)
def test_random_csv_correspondences_give_one_line_input_errors(tmp_path, text):
    p = tmp_path / "m.csv"
    p.write_text(text)
    _only_one_line_input_errors(p)


_VALUES = st.one_of(
    st.sampled_from(
        ["-1", "0", "1", "2", "8", "0.5", "1e308", "1e-300", "nan", "inf", "-inf", "abc", "", "10" * 12]
    ),
    st.text(alphabet="0123456789.-e", max_size=5),
)


@st.composite
def _flags(draw):
    """Random values for random options of ``selfcal calibrate`` (each flag at most once)."""
    argv = []
    for leaf in draw(st.lists(st.sampled_from(leaves()), max_size=4, unique_by=lambda leaf: leaf.name)):
        flag = "--" + leaf.name.replace("_", "-")
        if isinstance(leaf.default, bool):
            argv.append(draw(st.sampled_from([flag, "--no-" + flag[2:]] if leaf.default else [flag])))
            continue
        values = st.sampled_from(leaf.choices) | _VALUES if leaf.choices else _VALUES
        argv += [flag] + [draw(values) for _ in range(leaf.nargs or 1)]
    return argv


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(flags=_flags(), as_json=st.booleans())
def test_random_option_values_give_one_line_errors(tmp_path, capsys, flags, as_json):
    rng = np.random.default_rng(len(flags))
    x1 = rng.uniform(0, 47, (30, 2))
    p = tmp_path / "m.json"
    p.write_text(
        json.dumps(
            {
                "image_size": [64, 48],
                "matches": [{"i": 0, "j": 1, "x1": x1.tolist(), "x2": (x1 * 0.9).tolist()}],
            }
        )
    )
    out = tmp_path / "out"
    argv = ["calibrate", str(p), "--out", str(out), "--force", "--quiet", *flags] + (
        ["--json"] if as_json else []
    )
    code = cli.main(argv)
    stdout, err = capsys.readouterr()
    assert code in (0, 2), err
    if code == 2:
        assert len(err.splitlines()) == 1 and "Traceback" not in err, err
        if as_json:
            assert json.loads(stdout)["error"]["code"] not in ("internal-error", "os-error")
