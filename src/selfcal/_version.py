"""The installed selfcal's version, for the files and pages it writes. A leaf (only ``importlib.metadata``):
``selfcal.io`` and ``selfcal.report`` read it here, so neither imports the package root.

Examples
--------
>>> from selfcal._version import VERSION
>>> isinstance(VERSION, str) and VERSION.count(".") >= 1
True
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

__all__ = ["VERSION"]

try:
    VERSION = version("selfcal")
except PackageNotFoundError:  # a source tree that was never installed
    VERSION = "0.0.0"
