"""Re-run a sample of a sweep's cells and check them against the stored numbers.

Results are bit-reproducible: vehicle ``i`` of cell ``c`` draws everything from
``vehicle_key(seed, c, i)``, whatever its chunk, so re-running a cell from
``DIR/study.toml`` at the precision recorded in ``DIR/meta.json`` must give the
same ``summary.csv`` row, digit for digit (every float is written with ``repr``),
and the same arrays as ``DIR/cells/NNNNN.npz``.  :func:`verify_output` does that
for a deterministic sample of the finished cells (or all of them) and reports every
mismatch per column.  JAX's precision must already match ``meta["x64"]`` (the
``verify`` command switches it before any array exists).
"""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..mc import SUMMARY_COLUMNS
from ..util.provenance import git_commit, git_dirty
from .parse import Study, StudyError, load_study

__all__ = ["VerifyError", "CellCheck", "VerifyReport", "read_meta", "select_cells", "stored_rows", "verify_output"]


class VerifyError(ValueError):
    """The folder cannot be verified (missing or malformed files): bad input, exit 2."""


@dataclass
class CellCheck:
    """One re-run cell: its index and label, the columns that differ as
    ``(column, stored, recomputed)``, and the arrays of its cell file that differ
    (``None`` if there is no cell file)."""

    cell: int
    label: str
    mismatches: list[tuple[str, str, str]] = field(default_factory=list)
    array_mismatches: list[str] | None = None
    wall_s: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.mismatches and not self.array_mismatches


@dataclass
class VerifyReport:
    out: Path
    x64: bool
    chunk: int
    cells_total: int
    cells_stored: int
    checks: list[CellCheck]
    #: git commit (and whether the checkout had uncommitted changes) that wrote DIR / that re-ran it
    stored_code: tuple[str | None, bool | None] = (None, None)
    current_code: tuple[str | None, bool | None] = (None, None)

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)


def read_meta(out: str | Path) -> dict[str, Any]:
    """``DIR/meta.json`` as a dict (:class:`VerifyError` if missing or malformed)."""
    path = Path(out) / "meta.json"
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise VerifyError(f"{path}: no such file; allowed is the output folder of a sweep") from None
    except (OSError, ValueError) as exc:
        raise VerifyError(f"{path}: unreadable ({exc}); allowed is the meta.json a sweep writes") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("x64"), bool):
        raise VerifyError(
            f"{path}: x64 = {meta.get('x64') if isinstance(meta, dict) else meta!r}: allowed is true or false"
        )
    return meta


def _row_text(study: Study, i: int, row: dict[str, float]) -> list[str]:
    from .sweep import summary_csv

    return next(csv.reader(summary_csv(study, {i: row}).splitlines()[1:]))


def stored_rows(study: Study, out: str | Path) -> dict[int, list[str]]:
    """The rows of ``DIR/summary.csv`` by cell index (fields as written)."""
    path = Path(out) / "summary.csv"
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise VerifyError(f"{path}: no such file; allowed is the output folder of a sweep") from None
    rows = list(csv.reader(lines))
    header = [*study.axes, *SUMMARY_COLUMNS]
    if not rows or rows[0] != header:
        raise VerifyError(f"{path}: header = {rows[0] if rows else []!r}: allowed is {header!r}")
    from .sweep import _fmt

    by_values = {tuple(_fmt(v[a]) for a in study.axes): i for i, v in enumerate(study.cell_values())}
    out_rows: dict[int, list[str]] = {}
    n_axes = len(study.axes)
    for line_no, fields in enumerate(rows[1:], start=2):
        i = by_values.get(tuple(fields[:n_axes]))
        if i is None or len(fields) != len(header):
            raise VerifyError(
                f"{path}: line {line_no} = {','.join(fields)!r}: allowed is a row of a cell of "
                f"{Path(out) / 'study.toml'}"
            )
        out_rows[i] = fields
    return out_rows


def select_cells(stored: list[int], k: int | None) -> list[int]:
    """``k`` cells spread evenly over ``stored`` (first and last included), or all if ``k`` is None."""
    stored = sorted(stored)
    if k is None or k >= len(stored):
        return stored
    if k <= 1:
        return stored[: max(k, 0)]
    picks = {round(j * (len(stored) - 1) / (k - 1)) for j in range(k)}
    return [stored[j] for j in sorted(picks)]


def verify_output(
    out: str | Path,
    *,
    cells: int | None = 2,
    chunk: int | None = None,
    progress: Callable[[CellCheck], None] | None = None,
) -> VerifyReport:
    """Re-run ``cells`` finished cells of the sweep in ``out`` (all if None) and compare.

    ``chunk`` overrides the stored chunk size (the results must not depend on it).
    Raises :class:`VerifyError` for an unusable folder or a precision that does not
    match ``meta.json``."""
    import time

    import jax

    from .build import cell_margin
    from .sweep import _cell_path, _load_cell, _summary, run_cell_config

    out = Path(out)
    if not out.is_dir():
        raise VerifyError(f"DIR = {str(out)!r}: not a folder; allowed is the output folder of a sweep")
    meta = read_meta(out)
    x64 = bool(jax.config.read("jax_enable_x64"))
    if x64 != meta["x64"]:
        raise VerifyError(
            f"{out / 'meta.json'}: x64 = {str(meta['x64']).lower()}, but JAX runs with x64 = "
            f"{str(x64).lower()}; allowed is verifying at the precision of the run"
        )
    try:
        study = load_study(out / "study.toml")
    except StudyError as exc:
        raise VerifyError(str(exc)) from None
    rows = stored_rows(study, out)
    if not rows:
        raise VerifyError(f"{out / 'summary.csv'}: holds no finished cell; nothing to verify")
    if chunk is None:
        chunk = int(meta.get("chunk") or study.settings.chunk)
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise VerifyError(f"chunk = {chunk!r}: allowed is an integer >= 1")
    cfgs = study.cells()
    checks = []
    columns = [*study.axes, *SUMMARY_COLUMNS]
    for i in select_cells(list(rows), cells):
        t0 = time.perf_counter()
        cfg = cfgs[i]
        res = run_cell_config(study, i, cfg, chunk=chunk)
        assert res is not None
        row = _summary(res, cfg, study.settings, cell_margin(cfg, study.settings))
        fresh = _row_text(study, i, row)
        check = CellCheck(cell=i, label=study.cell_label(i))
        check.mismatches = [(c, a, b) for c, a, b in zip(columns, rows[i], fresh) if a != b]
        path = _cell_path(out, i)
        if path.exists():
            try:
                stored = _load_cell(path)
            except (OSError, ValueError, EOFError) as exc:
                raise VerifyError(f"{path}: unreadable ({exc})") from None
            keys = sorted(set(stored) | set(res))
            check.array_mismatches = [
                k
                for k in keys
                if k not in stored
                or k not in res
                or stored[k].dtype != np.asarray(res[k]).dtype
                or not np.array_equal(stored[k], res[k], equal_nan=np.issubdtype(stored[k].dtype, np.inexact))
            ]
        check.wall_s = time.perf_counter() - t0
        checks.append(check)
        if progress is not None:
            progress(check)
    return VerifyReport(
        out=out,
        x64=x64,
        chunk=chunk,
        cells_total=len(cfgs),
        cells_stored=len(rows),
        checks=checks,
        stored_code=(meta.get("git_commit"), meta.get("git_dirty")),
        current_code=(git_commit(), git_dirty()),
    )
