"""The summary of a batch in its ``--out`` folder: ``summary.csv`` (one row per sequence), ``summary.json``
(every record, and whether the batch finished) and ``index.html`` (a table linking each sequence's report), all
three written atomically together (:func:`write_summary`), as sequences finish (at most once a second:
``selfcal.batch.runner.SUMMARY_EVERY``) and once more at the end, so that an interrupted batch still says what
it finished.

Examples
--------
>>> import tempfile, pathlib
>>> from selfcal.batch.job import SequenceRecord
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> records = [SequenceRecord("a", ("a/",), "ok", method="moving", fx=800.0, fy=801.0, fx_sd=2.0, fy_sd=2.1),
...            SequenceRecord("b", ("b.json",), "refused", reason="pure translation: ...", code="pure-translation")]
>>> sorted(p.name for p in write_summary(records, d, finished=True))
['index.html', 'summary.csv', 'summary.json']
>>> print((d / "summary.csv").read_text().splitlines()[2])
b,refused,,,,,,,0,pure-translation,pure translation: ...,,b.json
>>> write_summary(records, d / "summary.csv", finished=True)
Traceback (most recent call last):
...
selfcal.errors.InputError: ...
"""

from __future__ import annotations

import csv
import html
import io
import json
from collections import Counter
from pathlib import Path

from ..io import write_atomically
from .job import SequenceRecord

__all__ = ["write_summary", "SUMMARY_FILES", "SUMMARY_SCHEMA", "CSV_COLUMNS"]

SUMMARY_FILES = ("summary.csv", "summary.json", "index.html")
SUMMARY_SCHEMA = "selfcal.batch/1"
CSV_COLUMNS = (
    "name",
    "status",
    "method",
    "fx",
    "fx_sd",
    "fy",
    "fy_sd",
    "rms",
    "warnings",
    "code",
    "reason",
    "seconds",
    "input",
)


def _number(v, digits: int = 3) -> str:
    return "" if v is None else f"{v:.{digits}f}"


def _row(r: SequenceRecord) -> list[str]:
    return [
        r.name,
        r.status,
        r.method or "",
        _number(r.fx),
        _number(r.fx_sd),
        _number(r.fy),
        _number(r.fy_sd),
        _number(r.rms, 4),
        str(len(r.warnings)),
        r.code,
        r.reason,
        _number(r.seconds, 2) if r.seconds else "",
        " ".join(r.inputs),
    ]


def _csv(records) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    w.writerows(_row(r) for r in records)
    return buf.getvalue()


def _json(records, finished: bool) -> str:
    counts = Counter(r.status for r in records)
    doc = {
        "schema": SUMMARY_SCHEMA,
        "finished": bool(finished),
        "counts": {s: counts.get(s, 0) for s in ("ok", "refused", "failed")},
        "skipped": sum(r.skipped for r in records),
        "sequences": [r.to_dict() for r in records],
    }
    return json.dumps(doc, indent=2, default=str) + "\n"


_STYLE = (
    "body{font-family:system-ui,sans-serif;margin:2em}table{border-collapse:collapse}"
    "td,th{padding:.25em .6em;border-bottom:1px solid #ddd;text-align:left}"
    ".ok{color:#176317}.refused{color:#8a5a00}.failed{color:#a11}td.n{text-align:right}"
)


def _html(records, finished: bool) -> str:
    e = html.escape
    counts = Counter(r.status for r in records)
    head = ", ".join(f"{counts.get(s, 0)} {s}" for s in ("ok", "refused", "failed"))
    state = "" if finished else " (interrupted: the sequences not listed did not finish)"
    rows = []
    for r in records:
        report = "report.html" in r.outputs
        link = f'<a href="{e(r.name)}/report.html">{e(r.name)}</a>' if report else e(r.name)
        focal = (
            "" if r.fx is None else f"{r.fx:.1f}" + ("" if r.fx_sd is None else f" &plusmn; {r.fx_sd:.1f}")
        )
        note = e(r.reason) if r.reason else "<br>".join(e(w) for w in r.warnings)
        rows.append(
            f'<tr><td>{link}</td><td class="{e(r.status)}">{e(r.status)}{" (earlier run)" * r.skipped}</td>'
            f'<td>{e(r.method or "")}</td><td class="n">{focal}</td><td class="n">{_number(r.seconds, 1)}</td>'
            f"<td>{note}</td></tr>"
        )
    return (
        '<!doctype html><html><head><meta charset="utf-8"><title>selfcal batch</title>'
        f"<style>{_STYLE}</style></head><body><h1>selfcal batch</h1><p>{len(records)} sequences: {head}{state}</p>"
        "<table><tr><th>sequence</th><th>status</th><th>method</th><th>fx &plusmn; 1&sigma; (px)</th>"
        f"<th>time (s)</th><th>reason / warnings</th></tr>{''.join(rows)}</table></body></html>\n"
    )


def write_summary(records, out_dir, *, finished: bool) -> list[Path]:
    """Write ``summary.csv``, ``summary.json`` and ``index.html`` of ``records`` (in their order) in ``out_dir``,
    replacing earlier ones; ``finished`` says whether every sequence of the batch is among them.

    Raises
    ------
    InputError
        ``out_dir`` cannot be written (nothing is then changed).
    """
    out = Path(out_dir)
    records = list(records)
    files = {
        out / "summary.csv": _csv(records),
        out / "summary.json": _json(records, finished),
        out / "index.html": _html(records, finished),
    }
    return write_atomically(files, force=True)
