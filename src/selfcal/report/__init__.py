"""``selfcal.report``: one self-contained ``report.html`` for a calibration (inline SVG figures, no external
resources)."""

from .html import render_html, write_report

__all__ = ["render_html", "write_report"]
