"""report.html on REAL results (``selfcal.calibrate`` on rendered images, ``tests/conftest.py``): every figure
README promises is drawn from the result's own data (the histogram's bars are the binning of the real residuals,
the zoom's error bars are its frame_stddev), every warning with its code, nothing external, and a figure without
data is listed as not shown; and a real headless chromium that loads the page, decodes every image, draws every
figure inside its viewBox."""

from __future__ import annotations

import dataclasses
import functools
import html
import json
import re
import shutil
import subprocess
from html.parser import HTMLParser

import cv2
import numpy as np
import pytest

import selfcal
from selfcal import Intrinsics
from selfcal.determinacy import Determinacy
from selfcal.distortion import RadialModel, plumbline
from selfcal.errors import InputError
from selfcal.io import write_report
from selfcal.lens import LensModel, undistort_pixels
from selfcal.reasons import Note, Reason
from selfcal.records import CalibrationResult, Configuration, Diagnostics
from selfcal.report import render_html
from selfcal.report.html import HISTOGRAM_BINS, _lens_rectified, _rectified_preview
from selfcal.report.svg import histogram_bins
from selfcal.simulate import lens_zoom_sequence, radial_camera, random_lines


@pytest.fixture(scope="module")
def moving(real_moving):
    return real_moving.with_truth()


@pytest.fixture(scope="module")
def zoom(real_rotating):
    return real_rotating.with_truth()


@pytest.fixture(scope="module")
def webcam(real_lens):
    return real_lens.with_truth()


@functools.cache
def _zoom_lens_run(path):
    """``selfcal.calibrate`` on a correspondence file of a rotating camera zooming 2.5x through a lens whose k1
    fades from -0.2 to 0 (5 frames, matches of neighbours and next neighbours; about 10 s of CPU)."""
    z = lens_zoom_sequence(
        4, k1=-0.2, k1_tele=0.0, n_frames=5, n_points=40, zoom=2.5, rotation_deg=5.0, sweep_deg=30
    )
    pairs = [(j, k) for k in range(1, z.n_frames) for j in (k - 2, k - 1) if j >= 0]
    matches = []
    for j, k in pairs:
        a, b = z.matches(j, k)
        matches.append({"i": j, "j": k, "x1": a.tolist(), "x2": b.tolist()})
    path.write_text(json.dumps({"image_size": list(z.image_size), "matches": matches}))
    return z, selfcal.calibrate(str(path), progress=False, seed=0)


@pytest.fixture(scope="module")
def zoom_lens(tmp_path_factory):
    return _zoom_lens_run(tmp_path_factory.mktemp("zoom_lens") / "matches.json")


@pytest.fixture
def minimal():
    return CalibrationResult(
        Intrinsics(700.0, 700.0, 320.0, 240.0), (640, 480), "moving", Configuration.GENERAL
    )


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


def _dots(svg):
    """Data markers of the first series (the legend's glyph has radius 4)."""
    return len(re.findall(r'class="s0 dot(?: hi)?" cx="[^"]+" cy="[^"]+" r="(?:3\.5|6\.5)"', svg))


def _sections(page):
    return re.findall(r'<section id="([a-z-]+)"', page)


def _svg(page, title):
    """The SVG whose <title> is ``title``."""
    m = re.search(r"<svg[^>]*><title>" + re.escape(title) + r"</title>.*?</svg>", page)
    assert m, f"no figure titled {title!r}"
    return m.group(0)


def test_moving_report_draws_the_real_data(moving):
    page = render_html(moving)
    assert {"uncertainty", "decision", "matches", "kruppa", "residuals", "scene", "details"} <= set(
        _sections(page)
    )
    t = _tags(page)
    assert t.open_svg == 0
    d = moving.diagnostics
    # the residual histogram: one bar per non-empty bin of the real residuals
    counts, _ = histogram_bins(d.residuals, HISTOGRAM_BINS)
    bars = _svg(page, "residuals").count('class="s0 bar"')
    assert bars == np.count_nonzero(counts) > 3
    assert f"{np.isfinite(d.residuals).sum()} residuals" in page
    # Kruppa: every real candidate, with its votes
    assert f"Kruppa candidates ({len(d.kruppa_candidates)})" in page
    assert _dots(_svg(page, "Kruppa candidates")) == len(d.kruppa_candidates)
    assert _dots(_svg(page, "Kruppa residual per displacement")) == len(d.kruppa_residuals)
    # matches and epipolar lines of real pairs
    assert page.count('class="pair"') == 3 and "Epipolar lines of views" in page
    best = max(d.pairs, key=lambda p: p.n_matches)
    assert f"Views {best.i} and {best.j}: {best.n_matches} matches, {best.n_inliers} inliers" in page
    # uncertainty of each parameter, with the determinacy policy's word
    fx, s = moving.intrinsics.fx, moving.stddev["fx"]
    assert f"{fx:.2f} ± {2 * s:.3g}" in page
    assert _svg(page, "uncertainty of each parameter").count('class="band2"') == len(moving.stddev)
    for name, level in moving.determinacy.items():
        assert name in moving.stddev and Determinacy(level).name.lower() in page
    assert 'id="absent"' not in page or "residual histogram" not in page


def test_zoom_error_bars_are_the_frame_stddev(zoom):
    page = render_html(zoom)
    assert {"zoom", "mosaic"} <= set(_sections(page))
    assert "matches" in _sections(page) and "scene" not in _sections(page)  # a rotating camera: no scene
    ratio = max(f.fx for f in zoom.frames) / min(f.fx for f in zoom.frames)
    assert f"varies by a factor {ratio:.2f} over {len(zoom.frames)} frames" in page
    chart = _svg(page, "zoom")
    bars = re.findall(r'<line class="s0 err" x1="[^"]+" y1="([^"]+)" x2="[^"]+" y2="([^"]+)"/>', chart)
    sd = np.array([s["fx"] for s in zoom.diagnostics.frame_stddev])
    assert len(bars) == len(zoom.frames) == len(sd)
    length = np.array([float(a) - float(b) for a, b in bars])  # pixels of 4 sigma each
    px_per_px = length / (4 * sd)
    np.testing.assert_allclose(px_per_px, px_per_px.mean(), atol=0.1 / (4 * sd.min()) + 1e-9)
    assert "fx ± 2σ" in chart
    # the truth drawn beside the estimate
    assert 'class="s2 dash line"' in chart


def test_every_warning_with_its_code(minimal, moving):
    notes = (
        Note(Reason.WEAK_PARAMETER, "cy is weakly determined (±14 px)", parameters=("cy",)),
        Note(Reason.FALLBACK, "the Kruppa equations failed; started from the focal guess"),
    )
    for r in (
        dataclasses.replace(minimal, warnings=notes),
        dataclasses.replace(moving, warnings=notes + moving.warnings),
    ):
        page = render_html(r)
        for w in r.warnings:
            assert f'<span class="code">{w.code.value}</span>{html.escape(w)}' in page
        assert "no warnings" not in page
        assert f"{len(r.warnings)} warnings</span>" in page


def test_badge(minimal, moving):
    """The green badge only on a real answer with nothing to say against it; a degenerate configuration, a
    fallback, a warning, a weak parameter or a missing uncertainty each turn it amber, naming why."""
    assert not moving.warnings and moving.stddev
    assert '<span class="badge ok">no warnings</span>' in render_html(moving)
    cases = {
        "degenerate configuration": dataclasses.replace(moving, configuration=Configuration.DEGENERATE),
        "fallback: 1 warning": dataclasses.replace(
            moving, warnings=(Note(Reason.FALLBACK, "the moving path refused; the rotating path answered"),)
        ),
        "weak: cy": dataclasses.replace(moving, determinacy={**moving.determinacy, "cy": Determinacy.WEAK}),
        "no uncertainty": dataclasses.replace(moving, covariance=None, stddev={}),
        "no uncertainty ": minimal,  # (a record with no covariance at all)
    }
    for words, r in cases.items():
        page = render_html(r)
        assert "no warnings" not in page, words
        assert f'<span class="badge warn">{words.strip()}</span>' in page


def test_minimal_report_says_what_it_does_not_show(minimal):
    page = render_html(minimal)
    assert _sections(page) == ["decision", "absent", "details"]
    assert "no uncertainty" in page and "700.00" in page
    for line in ("matches and epipolar lines", "Kruppa candidates", "residual histogram", "uncertainty"):
        assert line in page


def test_absent_residuals_are_not_drawn(moving):
    r = dataclasses.replace(moving, diagnostics=dataclasses.replace(moving.diagnostics, residuals=None))
    page = render_html(r)
    assert "title>residuals</title>" not in page
    assert "residual histogram: the path recorded no residuals" in page


def test_self_contained(moving, zoom):
    for page in (render_html(moving), render_html(zoom)):
        assert "<script" not in page and "<link" not in page
        assert not re.search(r'(src|href)="(?!data:)', page)  # every picture inline
        assert not re.search(r"url\(", page)
        srcs = re.findall(r'(?:src|href)="(data:[^"]{0,30})', page)
        assert srcs and all(s.startswith("data:image/jpeg;base64,") for s in srcs)


def test_text_is_escaped(minimal):
    r = dataclasses.replace(minimal, warnings=(Note(Reason.OTHER, "<script>alert('x')</script> & more"),))
    page = render_html(r)
    assert "<script>" not in page
    assert "&lt;script&gt;alert(&#x27;x&#x27;)&lt;/script&gt; &amp; more" in page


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
    outside: svgs.flatMap(svg => {
      const vb = svg.viewBox.baseVal;
      return [...svg.querySelectorAll('line, circle, rect, polyline, path, image')].filter(e => {
        const b = e.getBBox();
        return b.x < vb.x - 1 || b.y < vb.y - 1 || b.x + b.width > vb.x + vb.width + 1
          || b.y + b.height > vb.y + vb.height + 1;
      }).map(e => (svg.querySelector('title') || {}).textContent + ': ' + e.outerHTML.slice(0, 80));
    }),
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
@pytest.mark.parametrize("kind", ["moving", "zoom", "webcam"])
def test_browser_loads_and_draws_every_figure(kind, request, tmp_path):
    page = render_html(request.getfixturevalue(kind))
    probe, console = _probe(page, tmp_path)
    assert console == []  # no error or message of any kind
    assert probe["decoded"] == probe["images"] == _tags(page).count.get("img", 0)
    assert probe["drawn"] == probe["svgs"] == _tags(page).count["svg"]
    assert probe["svgImages"] == 2 * page.count('class="pair"') > 0  # the views under the match overlays
    assert probe["outside"] == []  # every mark inside its figure's viewBox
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
    m = RadialModel.polynomial((330.0, 235.0), [800.0, 0.0, -4e-4], max_radius=420)
    thumb = np.zeros((240, 320), np.uint8)
    cv2.circle(thumb, (270, 200), 3, 255, -1)  # a dot at thumbnail pixel (270, 200): full-res (540.5, 400.5)
    r = dataclasses.replace(
        moving, distortion=m, diagnostics=Diagnostics(thumbnails=(thumb,), thumbnail_scale=0.5)
    )
    page = render_html(r)
    assert page.count("<img") == 2 and 'alt="rectified image"' in page
    orig, rect = _rectified_preview(r)
    assert orig.shape == rect.shape == thumb.shape
    ys, xs = np.nonzero(rect > 128)
    found = np.array([xs.mean(), ys.mean()])
    expected = (m.rectify_points([[540.5, 400.5]])[0] + 0.5) / 2 - 0.5  # the model at full size, scaled down
    assert np.linalg.norm(found - expected) < 0.3
    assert np.linalg.norm(expected - [270, 200]) > 4  # and the dot did move


def test_zoom_lens_is_drawn_against_the_focal(zoom_lens):
    """Issue 15: each frame's k1 against its focal, with its 2 sigma from the frame's lens covariance, and the
    table of every frame's lens; the real run follows the zoom (measured: k1 within 0.006 of the truth)."""
    z, r = zoom_lens
    assert r.method == "rotating" and len(r.frame_lenses) == len(r.frames) == z.n_frames
    k1 = np.array([x.params[0] for x in r.frame_lenses])
    assert np.abs(k1 - z.coefficients[:, 0]).max() < 0.02 and k1[0] < k1[-1] - 0.1  # the barrel fades
    page = render_html(r)
    assert "zoom-lens" in _sections(page)
    chart = _svg(page, "lens against the focal length")
    bars = re.findall(r'<line class="s0 err" x1="([^"]+)" y1="([^"]+)" x2="[^"]+" y2="([^"]+)"/>', chart)
    assert len(bars) == z.n_frames and "k1 ± 2σ" in chart
    sd = np.array([np.sqrt(x.covariance[0, 0]) for x in r.frame_lenses])
    order = np.argsort([f.fx for f in r.frames])
    length = np.array([float(a) - float(b) for _, a, b in bars])  # 4 sigma each, frames by focal
    np.testing.assert_allclose(length / (4 * sd[order]), length[0] / (4 * sd[order][0]), rtol=0.02)
    assert np.all(np.diff([float(x) for x, _, _ in bars]) > 0)  # drawn along the focal
    section = re.search(r'<section id="zoom-lens">.*?</section>', page, re.S).group(0)
    assert "following the zoom" in section
    for x in r.frame_lenses:
        assert f"<td>{x.params[0]:+.5f}</td>" in section


def test_no_zoom_lens_figure_without_a_distorting_lens(zoom):
    assert "zoom-lens" not in _sections(render_html(zoom))


def _polyline(svg, cls="s0 line"):
    """The points of the first polyline of class ``cls`` in pixels of the SVG, ``(N, 2)``."""
    m = re.search(r'<polyline class="' + re.escape(cls) + r'" points="([^"]+)"', svg)
    return np.array([[float(v) for v in p.split(",")] for p in m.group(1).split()])


def test_lens_section_draws_the_real_lens(webcam):
    r, lens = webcam, webcam.lens
    page = render_html(r)
    assert "lens" in _sections(page) and "distortion" not in _sections(page)
    lens_html = re.search(r'<section id="lens">.*?</section>', page, re.S).group(0)
    assert "<b>RADIAL3</b>" in lens_html
    for reason in lens.reasons:  # why this model, in the evidence's words
        assert html.escape(reason) in lens_html
    # the curve: the displacement of the farthest corner, computed here with OpenCV from the written vector
    i, (w, h) = r.intrinsics, r.image_size
    corner = np.array([[w - 1.0, h - 1.0]]) if i.cx < w / 2 else np.array([[0.0, h - 1.0]])
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-10)
    rect = cv2.undistortPoints(corner.reshape(-1, 1, 2), i.K, np.array(lens.opencv), P=i.K, criteria=crit)
    c = np.array([i.cx, i.cy])
    r_end = np.hypot(*(corner[0] - c))
    disp_end = np.hypot(*(rect.reshape(2) - c)) - r_end
    assert 60 < disp_end < 120  # pixels: the webcam's barrel, rectified outward
    m = re.search(
        r"moves an observed pixel along its radius \(outward positive\): ([-+0-9.]+) px at r = (\d+) px", page
    )
    assert abs(float(m.group(1)) - disp_end) < 0.05 and abs(int(m.group(2)) - r_end) < 0.5
    pts = _polyline(_svg(page, "lens displacement"))
    assert len(pts) == 129 and np.all(np.diff(pts[:, 0]) > 0)
    assert pts[-1, 1] < pts[0, 1] - 100  # rising: the displacement grows to the corner (SVG y points down)
    assert page.count('alt="lens: rectified image"') == 1


def test_lens_rectified_thumbnail_moves_a_dot_as_the_lens(webcam):
    r = webcam
    s = 0.6
    thumb = np.zeros((360, 480), np.uint8)
    cv2.circle(thumb, (440, 330), 3, 255, -1)  # near the bottom-right corner: full-res (733.9, 550.6)
    r = dataclasses.replace(r, diagnostics=dataclasses.replace(r.diagnostics, thumbnails=(thumb,)))
    orig, rect = _lens_rectified(r, r.lens)
    assert orig.shape == rect.shape == thumb.shape
    ys, xs = np.nonzero(rect > 128)
    found = np.array([xs.mean(), ys.mean()])
    full = undistort_pixels(
        np.array([[(440 + 0.5) / s - 0.5, (330 + 0.5) / s - 0.5]]), r.intrinsics.K, r.lens.params
    )
    expected = (full[0] + 0.5) * s - 0.5  # the lens at full size, scaled down
    assert np.linalg.norm(found - expected) < 0.5
    assert np.linalg.norm(expected - [440, 330]) > 20  # and the dot did move


def test_no_lens_section_for_a_pinhole(moving):
    page = render_html(dataclasses.replace(moving, lens=LensModel("PINHOLE", reasons=("pinhole by BIC",))))
    assert "lens" not in _sections(page)


@pytest.fixture(scope="module")
def distortion_path(real_moving):
    """A result as ``calibrate(mode="distortion")`` fills it (``pipeline.stages.lens.distortion_only``: the
    intrinsics are the radial model's virtual pinhole, no covariance of its own, no reprojection residuals),
    around a REAL plumbline calibration of an 8 mm lens from 8 noisy line images (about 3 s)."""
    cam = radial_camera("8mm")
    sample = random_lines(cam, n_lines=8, n_points=30, noise=0.3, rng=0)
    model = plumbline(sample.lines, model="polynomial")
    f0 = float(model.f(np.array([0.0]))[0])
    r = real_moving.result
    diag = Diagnostics(names=r.diagnostics.names, pairs=r.diagnostics.pairs)
    return dataclasses.replace(
        r,
        intrinsics=Intrinsics(f0, f0, *model.centre),
        image_size=cam.image_size,
        method="distortion",
        covariance=None,
        stddev={},
        determinacy={},
        poses=None,
        points=None,
        lens=None,
        distortion=model,
        rms=model.rms,
        diagnostics=diag,
    )


def test_distortion_path_has_uncertainty_and_residuals(distortion_path):
    r, m = distortion_path, distortion_path.distortion
    assert set(m.stddev) == {"cx", "cy"} and len(m.line_residuals) == 8
    page = render_html(r)
    assert {"uncertainty", "residuals", "distortion"} <= set(_sections(page))
    # the centre's two sigmas, on the page as drawn
    assert _svg(page, "uncertainty of each parameter").count('class="band2"') == 2
    assert f"{r.intrinsics.cx:.2f} ± {2 * m.stddev['cx']:.3g}" in page
    # the lens fit's residuals: one bar per non-empty bin of the real line residuals (milliradians)
    angles = 1e3 * np.abs(np.concatenate([np.ravel(a) for a in m.line_residuals]))
    counts, _ = histogram_bins(angles, HISTOGRAM_BINS)
    assert _svg(page, "residuals").count('class="s0 bar"') == np.count_nonzero(counts) > 3
    assert f"{angles.size} rays of the lens fit's lines" in page and f"{m.rms:.3g} px rms" in page
    absent = page[page.index('id="absent"') :] if 'id="absent"' in page else ""
    assert "uncertainty of each parameter" not in absent and "residual histogram" not in absent
    assert "no uncertainty" not in page  # the centre has one
