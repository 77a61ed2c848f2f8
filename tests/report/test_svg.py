"""The SVG charts: ticks, coordinates, bars, intervals — numbers that a wrong mapping would break."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from selfcal.report.svg import Frame, histogram, interval_rows, line_chart, nice_ticks

NS = "{http://www.w3.org/2000/svg}"


@pytest.mark.parametrize(("lo", "hi"), [(0, 1), (812.3, 829.9), (-3e-4, 7e-4), (0, 1e6), (5, 5)])
def test_nice_ticks_are_round_and_cover(lo, hi):
    t = nice_ticks(lo, hi)
    assert 2 <= len(t) <= 11
    step = np.diff(t)
    np.testing.assert_allclose(step, step[0], rtol=1e-9)
    mantissa = step[0] / 10 ** np.floor(np.log10(step[0]))
    assert min(abs(mantissa - m) for m in (1, 2, 5, 10)) < 1e-9
    assert t[0] >= lo - 1e-9 * max(1, abs(lo)) and t[0] - step[0] < lo + 1e-9


def test_frame_maps_corners():
    f = Frame(400, 300, (0.0, 10.0), (-1.0, 1.0), left=50, right=10, top=10, bottom=40)
    assert float(f.px(0)) == 50 and float(f.px(10)) == 390
    assert float(f.py(-1)) == 260 and float(f.py(1)) == 10


def test_line_chart_is_valid_svg_with_its_points():
    x = np.arange(5.0)
    svg = line_chart(
        [
            {"x": x, "y": x**2, "label": "square"},
            {"x": x, "y": -x, "markers": True, "line": False, "label": "minus"},
        ]
    )
    root = ET.fromstring(svg)
    (poly,) = root.iter(NS + "polyline")
    pts = np.array([p.split(",") for p in poly.get("points").split()], float)
    assert pts.shape == (5, 2)
    assert np.all(np.diff(pts[:, 0]) > 0) and np.all(np.diff(pts[:, 1]) < 0)  # rising curve: y pixels fall
    dots = [c for c in root.iter(NS + "circle") if "dot" in c.get("class")]
    assert len(dots) == 5 + 1  # the markers of series 2 and its legend glyph
    assert "square" in svg


def test_histogram_bar_heights_follow_counts():
    v = np.r_[np.zeros(10), np.ones(5) * 0.5, [1.0]]
    root = ET.fromstring(histogram(v, bins=4))
    bars = [r for r in root.iter(NS + "rect") if "bar" in (r.get("class") or "")]
    heights = sorted(float(b.get("height")) for b in bars)
    assert len(bars) == 3
    np.testing.assert_allclose(np.array(heights) / heights[-1], [1 / 10, 5 / 10, 1.0], rtol=1e-2)


def test_histogram_ignores_non_finite_values():
    svg = histogram([np.nan, np.inf, 1.0, 2.0])
    assert len(re.findall(r'class="s0 bar"', svg)) == 2


def test_interval_rows_bar_widths_are_four_sigma():
    rows = [
        {"name": "fx", "value": 800.0, "sigma": 2.0},
        {"name": "cx", "value": 320.0, "sigma": 1.0, "truth": 321.5},
    ]
    root = ET.fromstring(interval_rows(rows))
    bands = [float(r.get("width")) for r in root.iter(NS + "rect") if r.get("class") == "band2"]
    assert bands[0] == pytest.approx(2 * bands[1], rel=1e-2)
    assert len([p for p in root.iter(NS + "path") if p.get("class") == "truth"]) == 1
