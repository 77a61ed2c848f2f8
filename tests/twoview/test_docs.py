"""The docstring examples of ``selfcal.twoview`` run and print what they say."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["configuration", "covariance", "epipolar", "estimate", "fundamental", "homography", "transfer"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(f"selfcal.twoview.{name}")
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0
