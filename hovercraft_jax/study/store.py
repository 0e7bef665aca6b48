"""A sweep's layout in its run folder (:class:`~.run_folder.RunFolder` of kind ``"sweep"``).

Layout::

    DIR/study.toml       the resolved study (what ``verify`` and ``--resume`` rebuild from)
    DIR/cells/NNNNN.npz  per-vehicle results of each finished cell
    DIR/cells/index.json the SHA-256 and size of every finished cell file (rewritten atomically
                         as each cell finishes): ``--resume`` and ``verify`` check each cell against it
    DIR/.lock            the advisory lock (``fcntl.flock``) of the process writing DIR, with its pid
                         (removed when the writer ends normally)
    DIR/summary.csv      one row per finished cell: swept values + SUMMARY_COLUMNS
    DIR/samples.npz      all cells' per-vehicle metrics and draws (written at the end; cells with
                         fewer vehicles padded, ``cell_vehicles`` gives each cell's count)
    DIR/paired.csv       with ``study.paired``: each cell vs its reference cell (:mod:`.pairing`)
    DIR/meta.json        the run folder's common fields (kind ``"sweep"``, command, started,
                         finished, provenance, ``inputs``: the SHA-256 of every file the study
                         reads, ``complete``) and the sweep's own: seed, wall time, compilations,
                         ``cells_complete``, ``figures``, ``health``, ...
    DIR/*.png            the study's figures

The top-level files are written through the run folder (:class:`~.run_folder.RunFolder`, which
holds the lock and writes ``meta.json``); the cell files and their index here, atomically, so an
interrupted run leaves every file valid.  Also here: the typed per-cell records
(:class:`~hovercraft_jax.mc.CellSummary`, :class:`~hovercraft_jax.mc.CellHealth`) re-exported,
the text of a value in ``summary.csv`` (:func:`fmt_value`), the one comparison of a stored study
with a study (:func:`same_study`: the chunk size never counts), and the sweep's readers
(:func:`read_meta` refuses a folder of another kind in one line); :func:`check_cell` says
whether a cell file is missing, truncated, altered or intact.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import shutil
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..mc import SUMMARY_COLUMNS, CellHealth, CellSummary
from ..util.io import atomic_write_bytes, atomic_write_text
from .pairing import PAIRED_COLUMNS, PairedRow
from .parse import Study, load_study, to_toml
from .run_folder import (
    LOCK_FILE,
    META_FILE,
    STUDY_FILE,
    FolderLock,
    RunFolder,
    RunFolderError,
    _sha256,
    csv_text,
    fmt_value,
    input_hashes,
    load_run,
    npz_bytes,
)

__all__ = [
    "STUDY_FILE",
    "SUMMARY_FILE",
    "SAMPLES_FILE",
    "PAIRED_FILE",
    "META_FILE",
    "CELLS_DIR",
    "INDEX_FILE",
    "LOCK_FILE",
    "RESULT_NAMES",
    "RunFolderError",
    "FolderLock",
    "CellStatus",
    "check_cell",
    "read_cell_index",
    "record_cell",
    "write_cell_index",
    "discard_cell",
    "remove_cells",
    "check_resumable",
    "check_resume_layout",
    "input_hashes",
    "check_inputs",
    "CellSummary",
    "CellHealth",
    "fmt_value",
    "same_study",
    "holds_finished",
    "cell_path",
    "load_cell",
    "write_cell",
    "summary_header",
    "summary_csv",
    "summary_fields",
    "write_summary",
    "read_summary",
    "write_samples",
    "write_paired",
    "read_samples",
    "previous_meta",
    "read_meta",
    "stored_x64",
    "read_study_text",
    "load_stored_study",
]

SUMMARY_FILE = "summary.csv"
SAMPLES_FILE = "samples.npz"
PAIRED_FILE = "paired.csv"
CELLS_DIR = "cells"
INDEX_FILE = "index.json"
#: an earlier run's results, removed when a fresh (not resumed) sweep opens the folder
RESULT_NAMES = (CELLS_DIR, SUMMARY_FILE, SAMPLES_FILE, PAIRED_FILE)


# ----------------------------------------------------------------------------- typed records


def same_study(stored_text: str, study: Study) -> bool:
    """Whether a stored ``study.toml`` text describes ``study``: the resolved text equal line by line,
    ignoring the ``chunk = `` line (the chunk size changes no number; the device count is not stored)."""

    def results_lines(text: str) -> list[str]:
        return [line for line in text.splitlines() if not line.startswith("chunk = ")]

    return results_lines(stored_text) == results_lines(to_toml(study))


def holds_finished(out: str | Path, study: Study) -> bool:
    """Whether ``DIR`` holds a finished sweep of ``study``: its ``samples.npz`` written (the sweep's
    last result) and its ``study.toml`` the same study (:func:`same_study`)."""
    out = Path(out)
    stored = read_study_text(out) if (out / SAMPLES_FILE).is_file() else None
    return stored is not None and same_study(stored, study)


def check_inputs(out: str | Path, meta: Mapping[str, Any] | None = None) -> None:
    """Refuse (:class:`RunFolderError`, one line naming the file) when a file the run in ``out`` read
    (``meta.json``'s ``inputs``; ``meta``: that file's content, default read it) is missing or no
    longer has the SHA-256 recorded there; nothing to check without a ``meta.json``."""
    out = Path(out)
    if meta is None:
        meta = previous_meta(out)
        if meta is None:
            return
    inputs = meta.get("inputs", {})
    if not isinstance(inputs, dict):
        raise RunFolderError(f"{out / META_FILE}: inputs = {inputs!r}: allowed is the map a sweep writes")
    for label, rec in inputs.items():
        if not isinstance(rec, dict) or not isinstance(rec.get("path"), str):
            raise RunFolderError(f"{out / META_FILE}: inputs.{label} = {rec!r}: allowed is the record a sweep writes")
        now = _sha256(Path(rec["path"]))
        if now != rec.get("sha256"):
            state = "is missing or unreadable" if now is None else "has changed (its SHA-256 differs)"
            raise RunFolderError(
                f"{rec['path']}: {state} since the run in {out} read it as {label!r} ({META_FILE} inputs); "
                "allowed is the same file (restore it, or run the study into a new folder)"
            )


def check_resumable(out: str | Path, study: Study, x64: bool) -> None:
    """Refuse (:class:`RunFolderError`) to resume ``study`` at precision ``x64`` in ``out`` unless every
    file the run read is unchanged (:func:`check_inputs`), the folder's ``study.toml`` is the same
    study (:func:`same_study`) and its ``meta.json`` (if readable) a sweep's, of the same precision."""
    out = Path(out)
    check_resume_layout(out)
    check_inputs(out)
    stored = read_study_text(out)
    if stored is not None and not same_study(stored, study):

        def keys(text: str) -> dict[str, Any]:  # "table.key" -> value; the [study] keys bare
            flat: dict[str, Any] = {}
            for table, values in tomllib.loads(text).items():
                for k, v in values.items() if isinstance(values, dict) else [("", values)]:
                    flat[k if table == "study" else f"{table}.{k}".rstrip(".")] = v
            flat.pop("chunk", None)  # the chunk size changes no number
            return flat

        try:
            was, now = keys(stored), keys(to_toml(study))
        except (tomllib.TOMLDecodeError, AttributeError):
            was = now = {}
        missing = "(not set)"
        diff = [
            f"{k} = {was.get(k, missing)!r}, the run asks {k} = {now.get(k, missing)!r}"
            for k in [*was, *(k for k in now if k not in was)]
            if was.get(k, missing) != now.get(k, missing)
        ]
        what = "; ".join(diff) if diff else "its comments or layout differ"
        raise RunFolderError(
            f"{out / STUDY_FILE}: {what}: the folder holds a different study; --resume needs the same study file "
            "and options (--quick, --vehicles, --seed, --target-ci; --chunk may differ); allowed is the same "
            "study, or a new folder for this one"
        )
    was = stored_x64(out)
    if was is not None and was != x64:
        raise RunFolderError(
            f"--x64 = {x64}: {out} was run with x64 = {was}; allowed is the same precision as the run "
            f"being resumed ({'add' if was else 'drop'} --x64)"
        )


# ----------------------------------------------------------------------------- cell files


def _load_npz(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def cell_path(out: str | Path, i: int) -> Path:
    """``DIR/cells/NNNNN.npz`` of cell ``i``."""
    return Path(out) / CELLS_DIR / f"{i:05d}.npz"


def _rel(out: str | Path, i: int) -> str:
    return f"{CELLS_DIR}/{i:05d}.npz"


def load_cell(out: str | Path, i: int) -> dict[str, np.ndarray]:
    """The per-vehicle arrays of cell ``i``'s file (raises what :func:`numpy.load` raises)."""
    return _load_npz(cell_path(out, i))


def read_cell_index(out: str | Path) -> dict[str, dict[str, Any]]:
    """``DIR/cells/index.json``: cell file name -> ``{"sha256", "bytes"}`` (empty when the file is
    missing or unreadable: every cell file then counts as unrecorded)."""
    try:
        index = json.loads((Path(out) / CELLS_DIR / INDEX_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    if not isinstance(index, dict):
        return {}
    return {
        k: v
        for k, v in index.items()
        if isinstance(v, dict) and isinstance(v.get("sha256"), str) and isinstance(v.get("bytes"), int)
    }


def write_cell_index(out: str | Path, index: Mapping[str, Any]) -> None:
    """Rewrite ``DIR/cells/index.json`` (atomically) with ``index``."""
    atomic_write_text(Path(out) / CELLS_DIR / INDEX_FILE, json.dumps(dict(sorted(index.items())), indent=1) + "\n")


def record_cell(out: str | Path, i: int, data: bytes | None, index: dict[str, dict[str, Any]]) -> None:
    """Record cell ``i``'s file bytes in ``index`` (None: forget it) and rewrite ``cells/index.json``."""
    name = f"{i:05d}.npz"
    if data is None:
        index.pop(name, None)
    else:
        index[name] = {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)}
    write_cell_index(out, index)


def write_cell(
    out: str | Path, i: int, arrays: Mapping[str, np.ndarray], index: dict[str, dict[str, Any]] | None = None
) -> None:
    """Write cell ``i``'s per-vehicle arrays (compressed, atomically), then its checksum into
    ``cells/index.json`` (``index``: the index as held by the caller, updated in place; None: read it)."""
    data = npz_bytes(arrays)
    atomic_write_bytes(cell_path(out, i), data)
    record_cell(out, i, data, read_cell_index(out) if index is None else index)


@dataclass(frozen=True)
class CellStatus:
    """What :func:`check_cell` found for one cell: ``state`` is ``"ok"``, ``"absent"`` (no file and
    none recorded: not computed yet), ``"missing"`` (recorded in the index, no file), ``"truncated"``,
    ``"altered"`` (checksum differs), ``"unreadable"`` or ``"unrecorded"`` (a file with no checksum,
    e.g. written by a run killed before it recorded it); ``problem``: one line saying which;
    ``arrays``: the cell's data when ``state == "ok"``."""

    cell: int
    state: str
    problem: str = ""
    arrays: dict[str, np.ndarray] | None = None

    @property
    def ok(self) -> bool:
        return self.state == "ok"


def check_cell(out: str | Path, i: int, index: Mapping[str, Mapping[str, Any]]) -> CellStatus:
    """Check cell ``i``'s file against ``index`` (:func:`read_cell_index`) and load it if intact."""
    path = cell_path(out, i)
    rel = _rel(out, i)
    rec = index.get(path.name)
    if not path.exists() and not path.is_symlink():
        if rec is None:
            return CellStatus(i, "absent")
        return CellStatus(i, "missing", f"{rel}: missing (recorded in {CELLS_DIR}/{INDEX_FILE})")
    try:
        data = path.read_bytes()
    except OSError as exc:
        return CellStatus(i, "unreadable", f"{rel}: unreadable ({exc.strerror or exc})")
    if rec is None:
        why = f"{rel}: no checksum in {CELLS_DIR}/{INDEX_FILE} (written by an interrupted run?)"
        return CellStatus(i, "unrecorded", why)
    if hashlib.sha256(data).hexdigest() != rec["sha256"]:
        if len(data) < rec["bytes"]:
            return CellStatus(i, "truncated", f"{rel}: truncated ({len(data)} of {rec['bytes']} bytes)")
        return CellStatus(i, "altered", f"{rel}: altered (SHA-256 differs from {CELLS_DIR}/{INDEX_FILE})")
    try:
        with np.load(io.BytesIO(data)) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:  # noqa: BLE001 - any content of a file: numpy raises many types
        return CellStatus(i, "unreadable", f"{rel}: unreadable ({type(exc).__name__})")
    return CellStatus(i, "ok", arrays=arrays)


def discard_cell(out: str | Path, i: int) -> None:
    """Remove cell ``i``'s file (or whatever occupies its name) before it is recomputed."""
    path = cell_path(out, i)
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)


def remove_cells(out: str | Path) -> None:
    """Remove ``DIR/cells`` (a finished sweep whose ``samples.npz`` holds the same data keeps no cell
    files; ``verify`` then re-runs cells against ``summary.csv`` alone)."""
    shutil.rmtree(Path(out) / CELLS_DIR, ignore_errors=True)


def check_resume_layout(out: str | Path) -> None:
    """Refuse (:class:`RunFolderError`, one line) to resume in ``out`` when ``cells/`` is not a folder
    or a file the sweep writes is one (nothing is changed)."""
    out = Path(out)
    cells = out / CELLS_DIR
    if cells.exists() and not cells.is_dir():
        raise RunFolderError(f"{cells}: is not a folder; allowed is the cells/ folder a sweep writes")
    for name in (STUDY_FILE, SUMMARY_FILE, SAMPLES_FILE, META_FILE, f"{CELLS_DIR}/{INDEX_FILE}", PAIRED_FILE):
        path = out / name
        if path.is_dir() and not path.is_symlink():
            raise RunFolderError(
                f"{path}: is a folder; allowed is the file a sweep writes there (move it away, or --force)"
            )


# ----------------------------------------------------------------------------- summary.csv


def summary_header(study: Study) -> list[str]:
    """The ``summary.csv`` header: the swept names (dotted), then :data:`SUMMARY_COLUMNS`."""
    return [*study.axes, *SUMMARY_COLUMNS]


def summary_csv(study: Study, rows: Mapping[int, CellSummary]) -> str:
    """``summary.csv`` text: the header, then one row per finished cell in cell order."""
    values = study.cell_values()
    return csv_text(
        summary_header(study), ([values[i][a] for a in study.axes] + list(rows[i].values()) for i in sorted(rows))
    )


def summary_fields(study: Study, i: int, row: CellSummary) -> list[str]:
    """Cell ``i``'s ``summary.csv`` row as the fields a CSV reader gives back."""
    return next(csv.reader(summary_csv(study, {i: row}).splitlines()[1:]))


def write_summary(run: RunFolder, study: Study, rows: Mapping[int, CellSummary]) -> Path:
    """Write ``summary.csv`` into the open run folder ``run``."""
    return run.write_text(SUMMARY_FILE, summary_csv(study, rows))


def read_summary(out: str | Path, study: Study) -> dict[int, list[str]]:
    """The rows of ``DIR/summary.csv`` by cell index (fields as written); :class:`RunFolderError`
    if the file is missing, its header is not ``study``'s, or a row is no cell of ``study``."""
    path = Path(out) / SUMMARY_FILE
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
        rows = list(csv.reader(lines))
    except FileNotFoundError:
        raise RunFolderError(f"{path}: no such file; allowed is the output folder of a sweep") from None
    except (OSError, ValueError, csv.Error) as exc:
        raise RunFolderError(f"{path}: unreadable ({exc}); allowed is the summary.csv a sweep writes") from None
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


def write_samples(run: RunFolder, arrays: Mapping[str, np.ndarray]) -> Path:
    """Write ``samples.npz`` (compressed) into the open run folder ``run``."""
    return run.write_npz(SAMPLES_FILE, arrays)


def write_paired(run: RunFolder, study: Study, rows: list[PairedRow]) -> Path:
    """Write ``paired.csv`` into the open run folder ``run``: the swept values of each compared cell,
    then :data:`~.pairing.PAIRED_COLUMNS` (values as in ``summary.csv``)."""
    values = study.cell_values()
    table = ([values[row.cell][a] for a in study.axes] + list(row.values()) for row in rows)
    return run.write_csv(PAIRED_FILE, [*study.axes, *PAIRED_COLUMNS], table)


def read_samples(out: str | Path) -> dict[str, np.ndarray]:
    """The arrays of ``DIR/samples.npz``."""
    return _load_npz(Path(out) / SAMPLES_FILE)


def previous_meta(out: str | Path) -> dict[str, Any] | None:
    """``DIR/meta.json`` of an earlier sweep as a dict, None when there is none readable (a resumed
    run then trusts its cell checksums alone); :class:`RunFolderError` when DIR holds a run of
    another kind."""
    try:
        run = load_run(out)
    except RunFolderError:
        return None
    return _sweep_fields(run.path, run.kind, run.meta.fields)


def _sweep_fields(out: Path, kind: str, fields: Mapping[str, Any]) -> dict[str, Any]:
    if kind != "sweep":
        raise RunFolderError(f"{out}: holds a {kind} run, not a sweep; allowed is the output folder of a sweep")
    return dict(fields)


def read_meta(out: str | Path) -> dict[str, Any]:
    """``DIR/meta.json`` of a sweep as a dict (read by :func:`~.run_folder.load_run`);
    :class:`RunFolderError` in one line if missing or malformed, of a run of another kind, or
    without a boolean ``x64``."""
    run = load_run(out)
    meta = _sweep_fields(run.path, run.kind, run.meta.fields)
    if not isinstance(meta.get("x64"), bool):
        raise RunFolderError(f"{run.path / META_FILE}: x64 = {meta.get('x64')!r}: allowed is true or false")
    return meta


def stored_x64(out: str | Path) -> bool | None:
    """The precision recorded in ``DIR/meta.json`` (a missing ``x64`` reads as false); None when
    there is no readable ``meta.json``."""
    meta = previous_meta(out)
    return None if meta is None else bool(meta.get("x64", False))


def read_study_text(out: str | Path) -> str | None:
    """The text of ``DIR/study.toml`` (None if there is none)."""
    path = Path(out) / STUDY_FILE
    if not path.exists():
        return None
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, ValueError) as exc:
        raise RunFolderError(f"{path}: unreadable ({exc}); allowed is the study.toml a sweep writes") from None


def load_stored_study(out: str | Path) -> Study:
    """The study stored in ``DIR/study.toml`` (raises :class:`~.schema.StudyError` when invalid,
    :class:`RunFolderError` when unreadable)."""
    path = Path(out) / STUDY_FILE
    if path.is_dir():
        raise RunFolderError(f"{path}: is a folder; allowed is the study.toml a sweep writes")
    return load_study(path)
