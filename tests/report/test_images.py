"""Report pictures: data URIs that decode to the image, epipolar lines that pass through their points."""

from __future__ import annotations

import base64
import re

import cv2
import numpy as np
import pytest

from selfcal.records import Configuration, PairGeometry
from selfcal.report.images import clip_line, data_uri, pair_figure, to_uint8
from selfcal.simulate.luong_faugeras import two_view


def test_data_uri_decodes_to_the_image():
    img = np.zeros((60, 80, 3), np.uint8)
    img[:, 40:] = (0, 0, 255)
    uri = data_uri(img)
    back = cv2.imdecode(np.frombuffer(base64.b64decode(uri.split(",", 1)[1]), np.uint8), cv2.IMREAD_COLOR)
    assert back.shape == img.shape and np.abs(back.astype(int) - img).mean() < 3


def test_data_uri_downscales_and_converts():
    uri = data_uri(np.random.default_rng(0).random((100, 3000)), max_width=300)
    back = cv2.imdecode(np.frombuffer(base64.b64decode(uri.split(",", 1)[1]), np.uint8), cv2.IMREAD_UNCHANGED)
    assert back.shape == (10, 300)
    assert to_uint8(np.ones((4, 4, 2))) is None and data_uri(None) is None


@pytest.mark.parametrize("line", [(1.0, -1.0, 0.0), (0.0, 1.0, -20.0), (1.0, 0.0, -30.0), (0.3, 1.0, -50.0)])
def test_clip_line_endpoints_lie_on_the_line_and_the_border(line):
    x0, y0, x1, y1 = clip_line(line, 100, 80)
    for x, y in ((x0, y0), (x1, y1)):
        assert abs(line[0] * x + line[1] * y + line[2]) < 1e-9
        assert min(abs(x), abs(x - 100), abs(y), abs(y - 80)) < 1e-9
    assert clip_line((1.0, 0.0, 500.0), 100, 80) is None  # x = -500: outside


def test_epipolar_lines_pass_through_the_partner_points():
    s = two_view(np.random.default_rng(2), n_points=40)
    w, h = s.image_size
    pair = PairGeometry(0, 1, s.x1, s.x2, Configuration.GENERAL, F=s.F, F_inliers=np.ones(len(s.x1), bool))
    svg = pair_figure(pair, s.image_size, kind="epipolar")
    scale = 440 / w
    lines = re.findall(
        r'class="epi" stroke="([^"]+)" x1="([\d.-]+)" y1="([\d.-]+)" x2="([\d.-]+)" y2="([\d.-]+)"', svg
    )
    dots = re.findall(r'class="epipt" fill="([^"]+)" cx="([\d.-]+)" cy="([\d.-]+)"', svg)
    assert len(lines) == len(dots) == 20  # 10 correspondences, a line and a point in each view
    for (c1, *seg), (c2, *dot) in zip(lines, dots, strict=True):
        assert c1 == c2
        a, b = np.array(seg[:2], float), np.array(seg[2:], float)
        p = np.array(dot, float)
        u, v = b - a, p - a
        d = abs(u[0] * v[1] - u[1] * v[0]) / np.linalg.norm(u)
        assert d < 0.2  # svg pixels (coordinates are rounded to 0.1)
    assert w * scale == 440


def test_matches_figure_marks_outliers():
    x = np.random.default_rng(0).uniform(0, 100, (30, 2))
    inl = np.arange(30) < 20
    svg = pair_figure(PairGeometry(0, 1, x, x + 1, Configuration.GENERAL, F_inliers=inl), (100, 100))
    assert svg.count('class="mline"') == 20 and svg.count('class="mline out"') == 10
    assert svg.count('class="noimg"') == 2  # no images kept: placeholders
