"""Every docstring example in ``selfcal`` runs and prints what it says."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import selfcal

MODULES = sorted(
    m.name for m in pkgutil.walk_packages(selfcal.__path__, "selfcal.") if m.name != "selfcal.__main__"
)
# Modules whose public functions are documented by runnable examples: they must keep having some.
MUST_HAVE_EXAMPLES = {
    f"selfcal.twoview.{n}"
    for n in ("configuration", "covariance", "epipolar", "estimate", "fundamental", "homography", "transfer")
}


# Examples that take a minute (a dense plane-based self-calibration): run with -m slow.
SLOW = {"selfcal.distortion.from_motion"}


@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n for n in MODULES]
)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS)
    assert result.failed == 0
    if name in MUST_HAVE_EXAMPLES:
        assert result.attempted > 0
