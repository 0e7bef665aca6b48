"""Sweeps: run every cell of a study, persist each finished cell, resume, write results.

Output folder layout::

    DIR/study.toml     the resolved study (what `verify` and `--resume` rebuild from)
    DIR/cells/NNNNN.npz per-vehicle results of each finished cell (atomic)
    DIR/summary.csv    one row per finished cell: swept values + SUMMARY_COLUMNS
    DIR/samples.npz    all cells' per-vehicle metrics and draws (written at the end)
    DIR/meta.json      versions, device, seed, git commit, wall time, compilations
    DIR/*.png          the study's figures

Each file is replaced atomically, so an interrupted run leaves every file valid and
``--resume`` recomputes only the cells without a cell file.
"""

from __future__ import annotations

import csv
import io
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..mc import (
    DEFAULT_ANGLE_THRESHOLDS,
    DEFAULT_THRESHOLDS,
    SUMMARY_COLUMNS,
    cell_health,
    run_cell,
    summarise_cell,
    trace_count,
)
from ..util.io import atomic_write_bytes, atomic_write_text
from ..util.provenance import environment
from .build import build_cell, cell_margin
from .parse import Study, StudyError, load_study, parse_study, to_toml

__all__ = [
    "build_cell",
    "reference_from",
    "run_study",
    "run_cell_config",
    "summary_csv",
    "Progress",
    "cell_margin",
    "SweepResult",
    "cell_health",
    "load_output_study",
    "load_study",
    "parse_study",
]


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    return str(v)


def summary_csv(study: Study, rows: dict[int, dict[str, float]]) -> str:
    """summary.csv text: swept values (dotted names) then :data:`SUMMARY_COLUMNS`, finished cells only."""
    values = study.cell_values()
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([*study.axes, *SUMMARY_COLUMNS])
    for i in sorted(rows):
        w.writerow([_fmt(values[i][a]) for a in study.axes] + [_fmt(rows[i][c]) for c in SUMMARY_COLUMNS])
    return buf.getvalue()


@dataclass
class Progress:
    """What the sweep reports after each chunk (the CLI draws the bar)."""

    cells_done: int
    cells_total: int
    vehicles_done: int
    vehicles_total: int
    elapsed: float
    cell: int


@dataclass
class SweepResult:
    complete: bool
    rows: dict[int, dict[str, float]]
    compilations: int
    wall_s: float
    #: per finished cell: vehicles, diverged (non-finite state or ||e|| > cap), nonfinite_metrics
    health: dict[int, dict[str, int]] = field(default_factory=dict)


def _npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def _cell_path(out: Path, i: int) -> Path:
    return out / "cells" / f"{i:05d}.npz"


def _load_cell(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def run_cell_config(
    study: Study, i: int, cfg: dict[str, Any], *, chunk: int | None = None, stop: Callable[[], bool] | None = None
) -> dict[str, np.ndarray] | None:
    """Run cell ``i`` of ``study`` (config ``cfg``) and return its per-vehicle results."""
    s = study.settings
    cell = build_cell(cfg, s)
    trace_every = int(round(s.trace_dt / cfg.run.Ts)) if s.trace_dt else 0
    return run_cell(
        cell, seed=s.seed, cell_index=i, vehicles=s.vehicles, chunk=chunk or s.chunk, trace_every=trace_every, stop=stop
    )


def run_study(
    study: Study,
    out: str | Path,
    *,
    resume: bool = False,
    chunk: int | None = None,
    progress: Callable[[Progress], None] | None = None,
    stop: Callable[[], bool] | None = None,
    figures: bool = True,
) -> SweepResult:
    """Run (or resume) ``study`` into folder ``out``.  ``stop()`` is polled between
    chunks; when it turns true the current cell is abandoned and every file stays valid."""
    import jax

    out = Path(out)
    resolved = to_toml(study)

    def same_results(text: str) -> str:  # the chunk size does not change any number
        return "\n".join(line for line in text.splitlines() if not line.startswith("chunk = "))

    if resume and (out / "study.toml").exists():
        if same_results((out / "study.toml").read_text()) != same_results(resolved):
            raise StudyError(
                f"{out / 'study.toml'}: the folder holds a different study; --resume needs the same "
                "study file and options"
            )
    out.mkdir(parents=True, exist_ok=True)
    (out / "cells").mkdir(exist_ok=True)
    for tmp in [*out.glob(".*.tmp"), *(out / "cells").glob(".*.tmp")]:  # left by a killed write
        tmp.unlink(missing_ok=True)
    if not resume:  # a fresh run never reuses another run's cells
        for old in [*(out / "cells").glob("*.npz"), out / "summary.csv", out / "samples.npz", out / "meta.json"]:
            old.unlink(missing_ok=True)
    atomic_write_text(out / "study.toml", resolved)
    s = study.settings
    cells = study.cells()
    n_cells = len(cells)
    t0 = time.perf_counter()
    compiles0 = trace_count()
    rows: dict[int, dict[str, float]] = {}
    results: dict[int, dict[str, np.ndarray]] = {}
    cell_times: dict[int, float] = {}
    for i, cfg in enumerate(cells):
        path = _cell_path(out, i)
        if path.exists():
            try:
                results[i] = _load_cell(path)
            except (OSError, ValueError, EOFError, KeyError):
                results.pop(i, None)  # unreadable: recompute
                continue
            want = np.dtype(jax.numpy.result_type(float))
            got = results[i]["ult"].dtype if "ult" in results[i] else None
            if got != want:
                raise StudyError(
                    f"{path}: holds {got} results but this run computes {want}; allowed is resuming "
                    "with the same precision (--x64 or not) as the run that wrote it"
                )
    margins = [cell_margin(cfg, s) for cfg in cells]
    for i in results:
        rows[i] = _summary(results[i], cells[i], s, margins[i])
    done_vehicles = len(results) * s.vehicles
    total_vehicles = n_cells * s.vehicles
    complete = True
    for i, cfg in enumerate(cells):
        if i in results:
            continue
        tc = time.perf_counter()
        res = run_cell_config(study, i, cfg, chunk=chunk, stop=stop)
        if res is None:
            complete = False
            break
        cell_times[i] = time.perf_counter() - tc
        atomic_write_bytes(_cell_path(out, i), _npz_bytes(res))
        results[i] = res
        rows[i] = _summary(res, cfg, s, margins[i])
        atomic_write_text(out / "summary.csv", summary_csv(study, rows))
        done_vehicles += s.vehicles
        if progress:
            progress(Progress(len(results), n_cells, done_vehicles, total_vehicles, time.perf_counter() - t0, i))
        if stop is not None and stop():
            complete = len(results) == n_cells
            break
    atomic_write_text(out / "summary.csv", summary_csv(study, rows))
    wall = time.perf_counter() - t0
    compilations = trace_count() - compiles0
    meta = {
        **environment(),
        "seed": s.seed,
        "wall_s": wall,
        "compilations": compilations,
        "cells": n_cells,
        "cells_done": len(results),
        "cells_computed_this_run": sorted(cell_times),
        "cell_wall_s": {str(k): v for k, v in cell_times.items()},
        "vehicles": s.vehicles,
        "chunk": chunk or s.chunk,
        "complete": complete and len(results) == n_cells,
        "health": {str(i): cell_health(results[i]) for i in sorted(results)},
    }
    atomic_write_text(out / "meta.json", json.dumps(meta, indent=2) + "\n")
    if meta["complete"]:
        atomic_write_bytes(out / "samples.npz", _npz_bytes(_stack_samples(study, results)))
        if figures:
            from ..figures.sweep import study_figures

            study_figures(study, out, results, rows, margins)
    return SweepResult(
        complete=bool(meta["complete"]),
        rows=rows,
        compilations=compilations,
        wall_s=wall,
        health={i: cell_health(results[i]) for i in sorted(results)},
    )


def _summary(res: dict[str, np.ndarray], cfg: dict[str, Any], s: dict[str, Any], margin: float) -> dict[str, float]:
    return summarise_cell(
        res, thresholds=DEFAULT_THRESHOLDS, duration=float(s.duration), transient=float(s.transient), d_margin=margin
    )


def _stack_samples(study: Study, results: dict[int, dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    keys = [k for k in results[0] if k != "trace"]
    arrays = {k: np.stack([results[i][k] for i in range(len(results))]) for k in keys}
    bands = [i for i in study.figures.bands if "trace" in results[i]]
    if bands:  # error traces only for the cells the band figure shows (they dominate the size)
        arrays["trace"] = np.stack([results[i]["trace"] for i in bands])
        arrays["trace_cells"] = np.asarray(bands)
    for name, vals in zip(study.axes, zip(*[[cv[a] for a in study.axes] for cv in study.cell_values()])):
        arrays[f"axis:{name}"] = np.asarray(vals)
    arrays["thresholds"] = np.asarray(DEFAULT_THRESHOLDS)
    arrays["angle_thresholds"] = np.asarray(DEFAULT_ANGLE_THRESHOLDS)
    return arrays


def load_output_study(out: str | Path) -> Study:
    """The study stored in an output folder's ``study.toml``."""
    return load_study(Path(out) / "study.toml")
