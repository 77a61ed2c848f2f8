"""``selfcal.report``: one self-contained ``report.html`` for a calibration (inline SVG figures, no external
resources), rendered from the typed records of :mod:`selfcal.records` (:func:`render_html` returns the page;
``selfcal.io.write_report`` / ``write_outputs`` write it)."""

from .html import render_html

__all__ = ["render_html"]
