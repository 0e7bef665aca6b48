"""The run folder of a sweep: the only code that reads or writes it.

Layout::

    DIR/study.toml       the resolved study (what ``verify`` and ``--resume`` rebuild from)
    DIR/cells/NNNNN.npz  per-vehicle results of each finished cell
    DIR/summary.csv      one row per finished cell: swept values + SUMMARY_COLUMNS
    DIR/samples.npz      all cells' per-vehicle metrics and draws (written at the end)
    DIR/meta.json        versions, device, seed, git commit, wall time, compilations
    DIR/*.png            the study's figures (written by the caller)

Every file is replaced atomically, so an interrupted run leaves every file valid.
Also here: the typed per-cell records (:class:`~hovercraft_jax.mc.CellSummary`,
:class:`~hovercraft_jax.mc.CellHealth`) re-exported, the text of a value in ``summary.csv``
(:func:`fmt_value`), and the one comparison of a stored study with a study
(:func:`same_study`: the chunk size never counts).
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..mc import SUMMARY_COLUMNS, CellHealth, CellSummary
from ..util.io import atomic_write_bytes, atomic_write_text
from .parse import Study, load_study, to_toml

__all__ = [
    "STUDY_FILE",
    "SUMMARY_FILE",
    "SAMPLES_FILE",
    "META_FILE",
    "CELLS_DIR",
    "RunFolderError",
    "CellSummary",
    "CellHealth",
    "fmt_value",
    "same_study",
    "cell_path",
    "load_cell",
    "write_cell",
    "prepare_folder",
    "summary_header",
    "summary_csv",
    "summary_fields",
    "write_summary",
    "read_summary",
    "write_samples",
    "read_samples",
    "write_meta",
    "read_meta",
    "stored_x64",
    "write_study",
    "read_study_text",
    "load_stored_study",
]

STUDY_FILE = "study.toml"
SUMMARY_FILE = "summary.csv"
SAMPLES_FILE = "samples.npz"
META_FILE = "meta.json"
CELLS_DIR = "cells"


class RunFolderError(ValueError):
    """A run folder cannot be used (missing or malformed files): bad input, exit 2."""


# ----------------------------------------------------------------------------- typed records


def fmt_value(v: Any) -> str:
    """The text of a value in ``summary.csv``: ``repr`` of a float (every digit), ``str`` otherwise."""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def same_study(stored_text: str, study: Study) -> bool:
    """Whether a stored ``study.toml`` text describes ``study``: the resolved text equal line by line,
    ignoring the ``chunk = `` line (the chunk size changes no number)."""

    def results_lines(text: str) -> list[str]:
        return [line for line in text.splitlines() if not line.startswith("chunk = ")]

    return results_lines(stored_text) == results_lines(to_toml(study))


# ----------------------------------------------------------------------------- cell files


def _npz_bytes(arrays: Mapping[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def _load_npz(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def cell_path(out: str | Path, i: int) -> Path:
    """``DIR/cells/NNNNN.npz`` of cell ``i``."""
    return Path(out) / CELLS_DIR / f"{i:05d}.npz"


def load_cell(out: str | Path, i: int) -> dict[str, np.ndarray]:
    """The per-vehicle arrays of cell ``i``'s file (raises what :func:`numpy.load` raises)."""
    return _load_npz(cell_path(out, i))


def write_cell(out: str | Path, i: int, arrays: Mapping[str, np.ndarray]) -> None:
    """Write cell ``i``'s per-vehicle arrays (compressed, atomically)."""
    atomic_write_bytes(cell_path(out, i), _npz_bytes(arrays))


def prepare_folder(out: str | Path, *, resume: bool) -> None:
    """Create ``DIR`` and ``DIR/cells``, remove temporary files left by a killed write, and unless
    ``resume`` remove an earlier run's cells and results (a fresh run never reuses them)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / CELLS_DIR).mkdir(exist_ok=True)
    for tmp in [*out.glob(".*.tmp"), *(out / CELLS_DIR).glob(".*.tmp")]:
        tmp.unlink(missing_ok=True)
    if not resume:
        for old in [*(out / CELLS_DIR).glob("*.npz"), out / SUMMARY_FILE, out / SAMPLES_FILE, out / META_FILE]:
            old.unlink(missing_ok=True)


# ----------------------------------------------------------------------------- summary.csv


def summary_header(study: Study) -> list[str]:
    """The ``summary.csv`` header: the swept names (dotted), then :data:`SUMMARY_COLUMNS`."""
    return [*study.axes, *SUMMARY_COLUMNS]


def summary_csv(study: Study, rows: Mapping[int, CellSummary]) -> str:
    """``summary.csv`` text: the header, then one row per finished cell in cell order."""
    values = study.cell_values()
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(summary_header(study))
    for i in sorted(rows):
        w.writerow([fmt_value(values[i][a]) for a in study.axes] + [fmt_value(v) for v in rows[i].values()])
    return buf.getvalue()


def summary_fields(study: Study, i: int, row: CellSummary) -> list[str]:
    """Cell ``i``'s ``summary.csv`` row as the fields a CSV reader gives back."""
    return next(csv.reader(summary_csv(study, {i: row}).splitlines()[1:]))


def write_summary(out: str | Path, study: Study, rows: Mapping[int, CellSummary]) -> None:
    """Write ``DIR/summary.csv`` (atomically)."""
    atomic_write_text(Path(out) / SUMMARY_FILE, summary_csv(study, rows))


def read_summary(out: str | Path, study: Study) -> dict[int, list[str]]:
    """The rows of ``DIR/summary.csv`` by cell index (fields as written); :class:`RunFolderError`
    if the file is missing, its header is not ``study``'s, or a row is no cell of ``study``."""
    path = Path(out) / SUMMARY_FILE
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise RunFolderError(f"{path}: no such file; allowed is the output folder of a sweep") from None
    rows = list(csv.reader(lines))
    header = summary_header(study)
    if not rows or rows[0] != header:
        raise RunFolderError(f"{path}: header = {rows[0] if rows else []!r}: allowed is {header!r}")
    by_values = {tuple(fmt_value(v[a]) for a in study.axes): i for i, v in enumerate(study.cell_values())}
    out_rows: dict[int, list[str]] = {}
    n_axes = len(study.axes)
    for line_no, fields in enumerate(rows[1:], start=2):
        i = by_values.get(tuple(fields[:n_axes]))
        if i is None or len(fields) != len(header):
            raise RunFolderError(
                f"{path}: line {line_no} = {','.join(fields)!r}: allowed is a row of a cell of {Path(out) / STUDY_FILE}"
            )
        out_rows[i] = fields
    return out_rows


# ----------------------------------------------------------------------------- samples.npz, meta.json, study.toml


def write_samples(out: str | Path, arrays: Mapping[str, np.ndarray]) -> None:
    """Write ``DIR/samples.npz`` (compressed, atomically)."""
    atomic_write_bytes(Path(out) / SAMPLES_FILE, _npz_bytes(arrays))


def read_samples(out: str | Path) -> dict[str, np.ndarray]:
    """The arrays of ``DIR/samples.npz``."""
    return _load_npz(Path(out) / SAMPLES_FILE)


def write_meta(out: str | Path, meta: Mapping[str, Any]) -> None:
    """Write ``DIR/meta.json`` (indented JSON, atomically)."""
    atomic_write_text(Path(out) / META_FILE, json.dumps(meta, indent=2) + "\n")


def read_meta(out: str | Path) -> dict[str, Any]:
    """``DIR/meta.json`` as a dict; :class:`RunFolderError` if missing, malformed or without a
    boolean ``x64``."""
    path = Path(out) / META_FILE
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RunFolderError(f"{path}: no such file; allowed is the output folder of a sweep") from None
    except (OSError, ValueError) as exc:
        raise RunFolderError(f"{path}: unreadable ({exc}); allowed is the meta.json a sweep writes") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("x64"), bool):
        raise RunFolderError(
            f"{path}: x64 = {meta.get('x64') if isinstance(meta, dict) else meta!r}: allowed is true or false"
        )
    return meta


def stored_x64(out: str | Path) -> bool | None:
    """The precision recorded in ``DIR/meta.json`` (a missing ``x64`` reads as false); None when
    there is no readable ``meta.json``."""
    path = Path(out) / META_FILE
    if not path.exists():
        return None
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return bool(meta.get("x64", False)) if isinstance(meta, dict) else None


def write_study(out: str | Path, study: Study) -> None:
    """Write the resolved study to ``DIR/study.toml`` (atomically)."""
    atomic_write_text(Path(out) / STUDY_FILE, to_toml(study))


def read_study_text(out: str | Path) -> str | None:
    """The text of ``DIR/study.toml`` (None if there is none)."""
    path = Path(out) / STUDY_FILE
    return path.read_text(encoding="utf-8") if path.exists() else None


def load_stored_study(out: str | Path) -> Study:
    """The study stored in ``DIR/study.toml`` (raises :class:`~.schema.StudyError` when invalid)."""
    return load_study(Path(out) / STUDY_FILE)
