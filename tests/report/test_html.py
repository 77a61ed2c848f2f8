"""report.html: every figure its data allows, nothing external, warnings in words, robust to odd diagnostics;
and a real headless chromium that loads it, decodes every image and draws every figure."""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess
from html.parser import HTMLParser

import cv2
import numpy as np
import pytest

from selfcal import Intrinsics
from selfcal.errors import InputError
from selfcal.pipeline import CalibrationResult
from selfcal.report import render_html, write_report
from selfcal.report.example import example_result


@pytest.fixture(scope="module")
def moving():
    return example_result("moving", 3)


@pytest.fixture(scope="module")
def zoom():
    return example_result("zoom", 3)


@pytest.fixture
def minimal():
    return CalibrationResult(Intrinsics(700.0, 700.0, 320.0, 240.0), (640, 480), "moving: kruppa", "GENERAL")


class _Tags(HTMLParser):
    """Counts start tags and checks that svg elements are closed."""

    def __init__(self):
        super().__init__()
        self.count: dict[str, int] = {}
        self.open_svg = 0

    def handle_starttag(self, tag, attrs):
        self.count[tag] = self.count.get(tag, 0) + 1
        self.open_svg += tag == "svg"

    def handle_endtag(self, tag):
        self.open_svg -= tag == "svg"


def _tags(page):
    p = _Tags()
    p.feed(page)
    return p


def _sections(page):
    return re.findall(r'<section id="([a-z]+)"', page)


def test_moving_report_has_its_figures(moving):
    page = render_html(moving)
    assert _sections(page) == [
        "warnings",
        "uncertainty",
        "decision",
        "matches",
        "kruppa",
        "residuals",
        "distortion",
        "scene",
        "details",
    ]
    t = _tags(page)
    assert t.open_svg == 0
    assert t.count["svg"] >= 9  # intervals, 2 match pairs, epipolar, kruppa, histogram, 2 distortion, scene
    assert t.count["img"] == 2  # the image as taken and rectified
    fx, s = moving.intrinsics.fx, moving.stddev["fx"]
    assert f"{fx:.2f} ± {2 * s:.3g}" in page
    for w in moving.warnings:
        assert html.escape(w) in page


def test_zoom_report_shows_focal_per_frame_and_mosaic(zoom):
    page = render_html(zoom)
    assert {"zoom", "mosaic"} <= set(_sections(page))
    assert "matches" not in _sections(page) and "scene" not in _sections(page)  # no pairs, a rotating camera
    ratio = zoom.frames[-1].fx / zoom.frames[0].fx
    assert f"varies by a factor {ratio:.2f} over 6 frames" in page


def test_minimal_report_shows_only_what_it_has(minimal):
    page = render_html(minimal)
    assert _sections(page) == ["decision", "details"]
    assert "no warnings" in page and "700.00" in page


def test_self_contained(moving, zoom):
    for page in (render_html(moving), render_html(zoom)):
        assert "<script" not in page and "<link" not in page
        assert not re.search(r'(src|href)="(?!data:)', page)  # every picture inline
        assert not re.search(r"url\(", page)
        srcs = re.findall(r'(?:src|href)="(data:[^"]{0,30})', page)
        assert srcs and all(s.startswith("data:image/jpeg;base64,") for s in srcs)


def test_text_is_escaped(minimal):
    r = CalibrationResult(**{**minimal.__dict__, "warnings": ("<script>alert('x')</script> & more",)})
    page = render_html(r)
    assert "<script>" not in page
    assert "&lt;script&gt;alert(&#x27;x&#x27;)&lt;/script&gt; &amp; more" in page


def test_malformed_diagnostics_become_a_note(minimal):
    bad = {
        "pairs": [{"x1": np.zeros((3, 2)), "x2": np.zeros((4, 2)), "F": "nope"}],
        "kruppa_candidates": ["x"],
        "residuals": {"reprojection": [np.nan, np.nan]},
        "mosaic": np.zeros((2, 2, 7)),
    }
    page = render_html(CalibrationResult(**{**minimal.__dict__, "diagnostics": bad}))
    # pairs and kruppa get a note; the empty residuals and the odd mosaic are simply left out
    assert page.count("could not be drawn") == 2
    assert 'id="residuals"' not in page and 'id="mosaic"' not in page


def test_not_a_result():
    with pytest.raises(TypeError, match="needs a CalibrationResult"):
        render_html({"fx": 1})


def test_write_report_no_overwrite(minimal, tmp_path):
    p = write_report(minimal, tmp_path / "report.html")
    with pytest.raises(InputError, match="refusing to overwrite"):
        write_report(minimal, p)
    assert write_report(minimal, p, force=True) == p


# ----------------------------------------------------------------------------------------- a real browser
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install -y chromium)"
)

# Added to a copy of the page only: the report itself has no script. It records what the browser made of it.
_PROBE = """<script>
window.addEventListener('load', () => {
  const imgs = [...document.images];
  const svgs = [...document.querySelectorAll('svg')];
  const big = e => { const r = e.getBoundingClientRect(); return r.width > 50 && r.height > 50; };
  document.body.setAttribute('data-probe', JSON.stringify({
    images: imgs.length, decoded: imgs.filter(i => i.complete && i.naturalWidth > 0).length,
    svgs: svgs.length, drawn: svgs.filter(big).length,
    svgImages: document.querySelectorAll('svg image').length,
    overflow: document.documentElement.scrollWidth - window.innerWidth}));
});
</script>"""


def _chromium(page_path, tmp_path, *args, width=1200, height=900):
    cmd = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={tmp_path / 'chromium-profile'}",
        "--enable-logging=stderr",
        "--v=0",
        "--hide-scrollbars",
        f"--window-size={width},{height}",
        *args,
        page_path.as_uri(),
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def _probe(page, tmp_path, width=1200):
    path = tmp_path / "probe.html"
    path.write_text(page.replace("</body>", _PROBE + "</body>"), encoding="utf-8")
    run = _chromium(path, tmp_path, "--dump-dom", width=width)
    assert run.returncode == 0, run.stderr[-2000:]
    console = [ln for ln in run.stderr.splitlines() if ":CONSOLE" in ln]
    m = re.search(r'data-probe="([^"]*)"', run.stdout)
    assert m, "the page did not finish loading"
    return json.loads(html.unescape(m.group(1))), console


@pytest.mark.browser
@needs_chromium
def test_browser_detects_a_broken_page(tmp_path):
    """The check itself: a missing image and a script error are caught."""
    probe, console = _probe(
        '<html><body><img src="missing.png"><script>nope();</script></body></html>', tmp_path
    )
    assert probe["images"] == 1 and probe["decoded"] == 0
    assert any("Uncaught" in ln for ln in console)


@pytest.mark.browser
@needs_chromium
@pytest.mark.parametrize("kind", ["moving", "zoom"])
def test_browser_loads_and_draws_every_figure(kind, moving, zoom, tmp_path):
    page = render_html(moving if kind == "moving" else zoom)
    probe, console = _probe(page, tmp_path)
    assert console == []  # no error or message of any kind
    assert probe["decoded"] == probe["images"] == _tags(page).count.get("img", 0)
    assert probe["drawn"] == probe["svgs"] == _tags(page).count["svg"]
    assert probe["svgImages"] == (6 if kind == "moving" else 0)  # views under the match and epipolar overlays
    assert probe["overflow"] <= 0


@pytest.mark.browser
@needs_chromium
def test_browser_fits_a_phone_screen(moving, tmp_path):
    probe, _ = _probe(render_html(moving), tmp_path, width=420)
    assert probe["overflow"] <= 0 and probe["drawn"] == probe["svgs"]


@pytest.mark.browser
@needs_chromium
def test_browser_screenshot_is_not_blank(moving, tmp_path):
    path = tmp_path / "report.html"
    write_report(moving, path)
    shot = tmp_path / "shot.png"
    run = _chromium(path, tmp_path, f"--screenshot={shot}", height=2400)
    assert run.returncode == 0 and shot.is_file(), run.stderr[-2000:]
    img = cv2.imread(str(shot))
    assert img.shape[:2] == (2400, 1200)
    background = np.array([250, 247, 245])  # the page's #f5f7fa, as BGR
    ink = np.abs(img.astype(int) - background).sum(axis=2) > 30
    assert 0.15 < ink.mean() < 0.9  # cards, charts and photos, not an empty or black page
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 2000  # photographs and anti-aliased figures


def test_rectified_preview_from_a_thumbnail(moving):
    from selfcal.distortion import RadialModel
    from selfcal.report.html import _rectified_preview

    m = RadialModel.polynomial((330.0, 235.0), [800.0, 0.0, -4e-4], max_radius=420)
    thumb = np.zeros((240, 320), np.uint8)
    cv2.circle(thumb, (270, 200), 3, 255, -1)  # a dot at thumbnail pixel (270, 200): full-res (540.5, 400.5)
    r = CalibrationResult(**{**moving.__dict__, "distortion": m, "diagnostics": {"thumbnails": [thumb]}})
    page = render_html(r)
    assert page.count("<img") == 2 and 'alt="rectified image"' in page
    orig, rect = _rectified_preview(r)
    assert orig.shape == rect.shape == thumb.shape
    ys, xs = np.nonzero(rect > 128)
    found = np.array([xs.mean(), ys.mean()])
    expected = (m.rectify_points([[540.5, 400.5]])[0] + 0.5) / 2 - 0.5  # the model at full size, scaled down
    assert np.linalg.norm(found - expected) < 0.3
    assert np.linalg.norm(expected - [270, 200]) > 4  # and the dot did move
