"""The ``worst-case`` run folder written: :func:`write_worst_case` opens the
:class:`~hovercraft_jax.study.run_folder.RunFolder` (lock, ``meta.json``), writes ``study.toml``,
each cell's ``worst_cellNNN.npz`` as it is done and the tables (through the one CSV writer,
:func:`~hovercraft_jax.study.run_folder.table_text`), draws the figures from the folder read back,
and marks it complete."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

from ...study.parse import Study, input_files
from ...study.run_folder import Run, RunFolder
from .options import WorstCaseOptions
from .run import TABLES, CellResult, cell_search, npz_name, run_worst_case, worstcase_run

__all__ = [
    "WorstCaseOutput",
    "stale_outputs",
    "write_worst_case",
    "resolved_toml",
    "write_worstcase_cell",
    "write_tables",
]


@dataclass(frozen=True)
class WorstCaseOutput:
    """A worst-case run written (:func:`write_worst_case`): each cell's ``results``, the ``paths`` of
    the files written (``study.toml``, the npz files, the tables) and of the ``figures``."""

    results: tuple[CellResult, ...]
    paths: tuple[Path, ...]
    figures: tuple[Path, ...] = ()

    def meta_fields(self) -> dict[str, Any]:
        """``meta.json``'s fields of the results: what each cell searched and the stalled cells."""
        return {
            "search": {str(r.cell): list(r.search) for r in self.results},
            "stalled_cells": [r.cell for r in self.results if r.stalled],
        }


def stale_outputs(path: str | Path) -> list[str]:
    """The files an earlier worst-case run left in folder ``path`` that a new run may not rewrite
    (its tables and npz files): cleared when the new run opens the folder."""
    path = Path(path)
    npz = sorted(p.name for p in path.glob("worst_cell*.npz")) if path.is_dir() else []
    return [*TABLES, *npz]


def write_worst_case(
    folder: RunFolder,
    study: Study,
    opts: WorstCaseOptions,
    chosen: Sequence[int],
    *,
    command: Sequence[str],
    log: Callable[[str], None] | None = None,
    progress: Callable[[int, int, int, float], None] | None = None,
    draw: Callable[[Run], list[Path]] | None = None,
) -> WorstCaseOutput:
    """The ``worst-case`` run of the cells ``chosen`` into the checked run ``folder``
    (:meth:`RunFolder.check`): open it (``meta.json``: ``command``, the study's input files, seed,
    options and cells; an earlier run's :func:`stale_outputs` cleared), write ``study.toml`` (the
    resolved study and the ``[worstcase]`` table the cells used, :func:`resolved_toml`), run the
    cells (:func:`run_worst_case`: each npz file as it is done), write the tables
    (:func:`write_tables`), ``draw(run)`` the figures from the folder read back (``None``: none),
    and finish (``complete``, ``wall_s`` [s], :meth:`WorstCaseOutput.meta_fields`)."""
    searches = {i: cell_search(study, opts, i) for i in chosen}
    opened = folder.open(
        command=command,
        inputs=input_files(study),
        clear=stale_outputs(folder.path),
        seed=study.settings.seed,
        options=opts.as_dict(),
        cells=list(chosen),
    )
    with opened as run:
        t0 = time.perf_counter()
        paths = [run.write_study(study, resolved_toml(opts, searches))]
        results = run_worst_case(
            study, opts, chosen, done=partial(write_worstcase_cell, run), log=log, progress=progress
        )
        paths += [run.file(npz_name(r.cell)) for r in results]
        paths += write_tables(run, results)
        figures = draw(worstcase_run(run.path)) if draw is not None and results else []
        written = WorstCaseOutput(results=tuple(results), paths=tuple(paths), figures=tuple(figures))
        run.finish(figures=figures, wall_s=time.perf_counter() - t0, **written.meta_fields())
    return written


def resolved_toml(opts: WorstCaseOptions, searches: Mapping[int, tuple[str, ...]]) -> str:
    """The resolved ``[worstcase]`` table: the search list the cells used (one for all, or a
    comment where it differs by cell: worstcase.csv's search column says which)."""
    kinds = set(searches.values())
    if opts.search is None and len(kinds) == 1:
        return dataclasses.replace(opts, search=kinds.pop()).toml()
    text = opts.toml()
    if opts.search is None:
        text += "# search: by cell (noise and disturbance where the cell has noise): see worstcase.csv\n"
    return text


def write_worstcase_cell(run: RunFolder, result: CellResult) -> Path:
    """Write ``worst_cellNNN.npz`` (:meth:`CellResult.arrays`); returns its path."""
    return run.write_npz(npz_name(result.cell), result.arrays())


def write_tables(run: RunFolder, results: Sequence[CellResult]) -> list[Path]:
    """Write ``worstcase.csv`` (one row per cell) and ``history.csv`` (one row per cell and
    generation), and with a method comparison ``runs.csv`` (one row per cell, method and seed) and
    ``curves.csv`` (best so far against the budget); returns their paths."""
    tables = [[r.row() for r in results], [h for r in results for h in r.history_rows()]]
    runs = [row for r in results for row in r.run_rows()]
    if runs:
        tables += [runs, [row for r in results for row in r.curve_rows()]]
    return [run.write_table(name, rows) for name, rows in zip(TABLES, tables, strict=False)]
