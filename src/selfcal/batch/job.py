"""One sequence of a batch, as a worker runs it (:func:`run_sequence`): calibrate, write the outputs
``selfcal calibrate`` writes in the sequence's folder, then the completion marker :data:`MARKER`, atomically
and last; its :class:`SequenceRecord` (status, focal length and its standard deviation, method, warnings,
time, and the reason of a refusal or failure) is what the summary lists.

A refusal (``DegenerateError``) is status ``"refused"`` and a bad input (``InputError``) ``"failed"``, each
with its reason: they are answers about the sequence, not errors of the batch. Anything else (a bug, a
``MemoryError``) propagates, so that the scheduler retries the sequence once and the runner records it.

The marker holds the record with the inputs and options it was made from: a sequence is complete
(:func:`completed`) when its marker says so for the same inputs and options and its outputs are there, so a
rerun skips it. A refusal is complete too (the same input is refused again); a failure is not (a file may
have been repaired). A folder holding outputs but no marker was not written by a batch that finished it: it
is not replaced without ``force``.

Examples
--------
>>> import json, tempfile, pathlib
>>> from selfcal.simulate import rotating_sequence
>>> seq = rotating_sequence(0, n_views=3, n_points=150, zoom=(1.0, 1.3), image_size=(320, 240))
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> tracks = [[None if v[0] != v[0] else [float(c) for c in v] for v in seq.observations[:, n]]
...           for n in range(seq.observations.shape[1])]
>>> _ = (d / "pan.json").write_text(json.dumps({"image_size": [320, 240], "tracks": tracks}))
>>> rec = run_sequence(Sequence("pan", (str(d / "pan.json"),)), d / "out", report=False)
>>> rec.status, rec.method, round(rec.fx)
('ok', 'rotating', 224)
>>> completed(Sequence("pan", (str(d / "pan.json"),)), d / "out").status
'ok'

A camera that does not move is refused, with its reason:

>>> _ = (d / "still.json").write_text(json.dumps({"image_size": [320, 240],
...     "tracks": [[t[0], t[0], t[0]] for t in tracks if t[0] is not None]}))
>>> rec = run_sequence(Sequence("still", (str(d / "still.json"),)), d / "out", report=False)
>>> rec.status, rec.code
('refused', ...)
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import DegenerateError, InputError
from ..io import OUTPUT_FILES, write_atomically, write_outputs
from ..pipeline.calibrate import calibrate
from ..reasons import Note
from .manifest import Sequence

__all__ = ["SequenceRecord", "run_sequence", "completed", "MARKER", "STATUSES"]

#: The completion marker in a sequence's folder, written after every output.
MARKER = ".selfcal-batch.json"
MARKER_SCHEMA = "selfcal.batch-sequence/1"
#: ``ok``: calibrated; ``refused``: the input cannot determine the camera; ``failed``: it could not be read or
#: the run broke (a bug, a worker lost twice); ``skipped``: complete from an earlier run (the record is that
#: run's, with ``skipped`` set instead).
STATUSES = ("ok", "refused", "failed")


@dataclass(frozen=True)
class SequenceRecord:
    """What became of one sequence: its ``name`` and ``inputs``; ``status`` (:data:`STATUSES`); on success the
    ``method``, the intrinsics ``fx, fy, cx, cy`` with the standard deviations ``fx_sd``, ``fy_sd`` (None where
    a parameter is held fixed), ``rms`` (pixels); ``warnings`` (``"code: message"`` each); on a refusal or a
    failure its ``reason`` (one line) and ``code`` (a :class:`selfcal.reasons.Reason` value, ``"input-error"``
    or ``"internal-error"``); ``seconds`` of calibration; ``outputs``, the files written (relative to the
    sequence's folder); ``skipped``, True when a rerun found it complete."""

    name: str
    inputs: tuple[str, ...]
    status: str
    method: str | None = None
    fx: float | None = None
    fy: float | None = None
    cx: float | None = None
    cy: float | None = None
    fx_sd: float | None = None
    fy_sd: float | None = None
    rms: float | None = None
    warnings: tuple[str, ...] = ()
    reason: str = ""
    code: str = ""
    seconds: float = 0.0
    outputs: tuple[str, ...] = ()
    skipped: bool = False
    options: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready fields (lists for tuples)."""
        out = dataclasses.asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in out.items()}

    @classmethod
    def from_dict(cls, doc: dict) -> SequenceRecord:
        names = {f.name for f in dataclasses.fields(cls)}
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in doc.items() if k in names}
        return cls(**values)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _warning(w) -> str:
    code = w.code.value if isinstance(w, Note) else "other"
    return f"{code}: {_one_line(w)}"


def _marker(seq: Sequence, record: SequenceRecord) -> str:
    doc = {
        "schema": MARKER_SCHEMA,
        "inputs": list(seq.inputs),
        "options": seq.options,
        "record": record.to_dict(),
    }
    return json.dumps(doc, indent=2, default=str) + "\n"


def _read_marker(folder: Path) -> dict | None:
    try:
        doc = json.loads((folder / MARKER).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return doc if isinstance(doc, dict) and doc.get("schema") == MARKER_SCHEMA else None


def completed(seq: Sequence, out_dir) -> SequenceRecord | None:
    """The record of ``seq`` from an earlier run in ``out_dir`` when it is complete (the module's docstring),
    else None."""
    folder = Path(out_dir) / seq.name
    doc = _read_marker(folder)
    if doc is None or doc.get("inputs") != list(seq.inputs):
        return None
    if json.loads(json.dumps(seq.options, default=str)) != doc.get("options"):
        return None  # made with other options: to be redone
    try:
        record = SequenceRecord.from_dict(doc["record"])
    except (KeyError, TypeError):
        return None
    if record.status == "failed" or not all((folder / name).is_file() for name in record.outputs):
        return None
    return dataclasses.replace(record, skipped=True)


def _clear(folder: Path, force: bool) -> None:
    """Remove the outputs of an earlier run before this one: ours (a marker is there) or, with ``force``,
    any; outputs without a marker are refused."""
    present = [folder / name for name in OUTPUT_FILES if (folder / name).is_file()]
    if present and not force and _read_marker(folder) is None:
        raise InputError(
            f"{present[0]} exists and no finished batch wrote it: use --force to replace the outputs in {folder}"
        )
    (folder / MARKER).unlink(missing_ok=True)  # first: a run cut short leaves no marker behind
    for p in present:
        p.unlink()


def run_sequence(seq: Sequence, out_dir, *, report: bool = True, force: bool = False) -> SequenceRecord:
    """Calibrate ``seq`` (its options over the defaults), write its outputs in ``out_dir/seq.name/`` and the
    marker last; return its record. Refusals and bad input are records (the module's docstring)."""
    folder = Path(out_dir) / seq.name
    t0 = time.perf_counter()
    base = SequenceRecord(seq.name, seq.inputs, "failed", options=dict(seq.options))
    try:
        _clear(folder, force)
        inputs = seq.inputs[0] if len(seq.inputs) == 1 else list(seq.inputs)
        result = calibrate(inputs, progress=False, **seq.options)
        written = write_outputs(result, folder, force=True, report=report)
    except DegenerateError as exc:
        record = dataclasses.replace(base, status="refused", reason=_one_line(exc), code=exc.code.value)
    except InputError as exc:
        record = dataclasses.replace(base, reason=_one_line(exc), code="input-error")
    else:
        sd = result.stddev
        record = dataclasses.replace(
            base,
            status="ok",
            method=result.method,
            fx=float(result.intrinsics.fx),
            fy=float(result.intrinsics.fy),
            cx=float(result.intrinsics.cx),
            cy=float(result.intrinsics.cy),
            fx_sd=None if sd.get("fx") is None else float(sd["fx"]),
            fy_sd=None if sd.get("fy") is None else float(sd["fy"]),
            rms=None if result.rms is None else float(result.rms),
            warnings=tuple(_warning(w) for w in result.warnings),
            outputs=tuple(sorted(written)),
        )
    record = dataclasses.replace(record, seconds=round(time.perf_counter() - t0, 3))
    # a failure leaves no marker: it is run again, and a folder that is not ours stays so
    if record.status != "failed":
        write_atomically({folder / MARKER: _marker(seq, record)}, force=True)
    return record
