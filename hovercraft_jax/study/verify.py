"""Re-run a sample of a sweep's cells and check them against the stored numbers.

Results are bit-reproducible: vehicle ``i`` of cell ``c`` draws everything from
``vehicle_key(seed, c, i)``, whatever its chunk, so re-running a cell from
``DIR/study.toml`` at the precision recorded in ``DIR/meta.json`` must give the
same ``summary.csv`` row, digit for digit (every float is written with ``repr``),
and the same arrays as ``DIR/cells/NNNNN.npz``.  :func:`verify_output` does that for a
deterministic sample of the finished cells (or all of them) and reports every mismatch
per column; it also checks every stored cell file against its SHA-256 in
``DIR/cells/index.json`` (missing, truncated, altered: reported).  JAX's precision must
already match ``meta["x64"]`` (the ``verify`` command switches it before any array exists).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import jax
import numpy as np

from ..util.provenance import git_commit, git_dirty
from . import store
from .build import cell_margin
from .schema import StudyError
from .store import RunFolderError, read_meta
from .sweep import cell_summary, run_cell_config

__all__ = ["RunFolderError", "CellCheck", "VerifyReport", "read_meta", "select_cells", "verify_output"]


@dataclass(frozen=True)
class CellCheck:
    """One re-run cell: its index and label, the columns that differ as
    ``(column, stored, recomputed)``, the arrays of its cell file that differ
    (``None`` if there is no cell file) and the re-run's wall time [s]."""

    cell: int
    label: str
    mismatches: tuple[tuple[str, str, str], ...] = ()
    array_mismatches: tuple[str, ...] | None = None
    wall_s: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.mismatches and not self.array_mismatches


@dataclass(frozen=True)
class VerifyReport:
    """What :func:`verify_output` found: the folder, precision and chunk of the re-runs, the
    cells in the study and in ``summary.csv``, one :class:`CellCheck` per re-run cell, and the
    git commit (and whether the checkout had uncommitted changes) that wrote DIR / re-ran it."""

    out: Path
    x64: bool
    chunk: int
    cells_total: int
    cells_stored: int
    checks: tuple[CellCheck, ...]
    stored_code: tuple[str | None, bool | None] = (None, None)
    current_code: tuple[str | None, bool | None] = (None, None)
    damaged: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        """Every re-run cell matches and no cell file is damaged (``damaged``: one line each)."""
        return all(c.ok for c in self.checks) and not self.damaged


def select_cells(stored: list[int], k: int | None) -> list[int]:
    """``k`` cells spread evenly over ``stored`` (first and last included), or all if ``k`` is None."""
    stored = sorted(stored)
    if k is None or k >= len(stored):
        return stored
    if k <= 1:
        return stored[: max(k, 0)]
    picks = {round(j * (len(stored) - 1) / (k - 1)) for j in range(k)}
    return [stored[j] for j in sorted(picks)]


def _array_mismatches(stored: dict[str, np.ndarray], res: dict[str, np.ndarray]) -> tuple[str, ...]:
    keys = sorted(set(stored) | set(res))
    return tuple(
        k
        for k in keys
        if k not in stored
        or k not in res
        or stored[k].dtype != np.asarray(res[k]).dtype
        or not np.array_equal(stored[k], res[k], equal_nan=np.issubdtype(stored[k].dtype, np.inexact))
    )


def verify_output(
    out: str | Path,
    *,
    cells: int | None = 2,
    chunk: int | None = None,
    progress: Callable[[CellCheck], None] | None = None,
) -> VerifyReport:
    """Re-run ``cells`` finished cells of the sweep in ``out`` (all if None) and compare.

    ``chunk`` overrides the stored chunk size (the results must not depend on it).
    Raises :class:`RunFolderError` for an unusable folder or a precision that does not
    match ``meta.json``."""
    out = Path(out)
    if not out.is_dir():
        raise RunFolderError(f"DIR = {str(out)!r}: not a folder; allowed is the output folder of a sweep")
    meta = read_meta(out)
    store.check_inputs(out, meta)
    x64 = bool(jax.config.read("jax_enable_x64"))
    if x64 != meta["x64"]:
        raise RunFolderError(
            f"{out / store.META_FILE}: x64 = {str(meta['x64']).lower()}, but JAX runs with x64 = "
            f"{str(x64).lower()}; allowed is verifying at the precision of the run"
        )
    try:
        study = store.load_stored_study(out)
    except StudyError as exc:
        raise RunFolderError(str(exc)) from None
    rows = store.read_summary(out, study)
    if not rows:
        raise RunFolderError(f"{out / store.SUMMARY_FILE}: holds no finished cell; nothing to verify")
    if chunk is None:
        chunk = int(meta.get("chunk") or study.settings.chunk)
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise RunFolderError(f"chunk = {chunk!r}: allowed is an integer >= 1")
    cfgs = study.cells()
    checks = []
    columns = store.summary_header(study)
    index = store.read_cell_index(out)
    status = {i: store.check_cell(out, i, index) for i in sorted(rows)}
    damaged = tuple(st.problem for st in status.values() if st.state not in ("ok", "absent"))
    for i in select_cells(list(rows), cells):
        t0 = time.perf_counter()
        cfg = cfgs[i]
        res = run_cell_config(study, i, cfg, chunk=chunk)
        assert res is not None
        fresh = store.summary_fields(study, i, cell_summary(res, study.settings, cell_margin(cfg, study.settings)))
        st = status[i]
        array_mismatches = _array_mismatches(st.arrays, res) if st.ok and st.arrays is not None else None
        check = CellCheck(
            cell=i,
            label=study.cell_label(i),
            mismatches=tuple((c, a, b) for c, a, b in zip(columns, rows[i], fresh, strict=False) if a != b),
            array_mismatches=array_mismatches,
            wall_s=time.perf_counter() - t0,
        )
        checks.append(check)
        if progress is not None:
            progress(check)
    return VerifyReport(
        out=out,
        x64=x64,
        chunk=chunk,
        cells_total=len(cfgs),
        cells_stored=len(rows),
        checks=tuple(checks),
        stored_code=(meta.get("git_commit"), meta.get("git_dirty")),
        current_code=(git_commit(), git_dirty()),
        damaged=damaged,
    )
