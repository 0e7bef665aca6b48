"""Sweeps: run every cell of a study, persist each finished cell, resume, write results.

The run folder (``study.toml``, ``cells/``, ``summary.csv``, ``samples.npz``, ``meta.json``)
is read and written by :mod:`.store` only.  Each file is replaced atomically, so an
interrupted run leaves every file valid and ``resume`` recomputes only the cells without
a cell file.  Figures are not drawn here: :func:`figure_data` computes what they show
(the bound series, the error traces, the sample paths) and the caller draws it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax.numpy as jnp
import numpy as np

from ..mc import (
    DEFAULT_ANGLE_THRESHOLDS,
    DEFAULT_THRESHOLDS,
    SUMMARY_CONF,
    CellHealth,
    CellSummary,
    breakdown_level,
    cell_health,
    run_cell,
    simulate_vehicles,
    trace_count,
)
from ..util.provenance import environment
from . import store
from .adaptive import AdaptiveRule, Stopping, run_rounds, stack_padded, stopping_point
from .build import build_cell, cell_margin, cell_summary
from .estimate import Estimate, SweepClock
from .pairing import paired_rows
from .parse import Study, input_files
from .schema import CellConfig, StudyError, axis_label

__all__ = [
    "Progress",
    "SweepResult",
    "UltimateSeries",
    "SweepFigureData",
    "cell_summary",
    "run_cell_config",
    "run_cell_rounds",
    "run_study",
    "figure_data",
]


@dataclass(frozen=True)
class Progress:
    """What the sweep reports after each chunk (the CLI draws the bar): cells and vehicles done
    and in all (``vehicles_done`` counts the finished chunks of the running cell), seconds since
    the start, the running cell; ``compile_s``: seconds spent compiling so far; ``rate``: vehicles
    per second over the steady-state chunks only (None until one has finished) and ``eta`` [s]
    from it; ``compiling``: the chunk function is being compiled now; ``estimate``: the run's
    :class:`~.estimate.Estimate`, reported once, after the first steady-state chunk; ``upto``:
    an adaptive sweep (``vehicles_total`` counts the unfinished cells at their maximum)."""

    cells_done: int
    cells_total: int
    vehicles_done: int
    vehicles_total: int
    elapsed: float
    cell: int
    compile_s: float = 0.0
    rate: float | None = None
    eta: float | None = None
    compiling: bool = False
    estimate: Estimate | None = None
    upto: bool = False


@dataclass(frozen=True)
class SweepResult:
    """The outcome of :func:`run_study`: whether every cell is finished, each finished cell's
    summary and health, the compilations of this run and its wall time [s], the cells computed
    by this run and those reused from the folder."""

    complete: bool
    rows: dict[int, CellSummary]
    compilations: int
    wall_s: float
    health: dict[int, CellHealth]
    computed: tuple[int, ...] = ()
    reused: tuple[int, ...] = ()


def run_cell_config(
    study: Study,
    i: int,
    cfg: CellConfig,
    *,
    chunk: int | None = None,
    stop: Callable[[], bool] | None = None,
    on_chunk: Callable[[int, int, int], None] | None = None,
    vehicles: int | None = None,
    start: int = 0,
) -> dict[str, np.ndarray] | None:
    """Run cell ``i`` of ``study`` (config ``cfg``) and return its per-vehicle results
    (``None`` if ``stop()`` turned true between chunks); ``chunk`` overrides the study's;
    ``on_chunk``: see :func:`~hovercraft_jax.mc.run_cell`.  ``vehicles`` vehicles from index
    ``start``: a cell run in rounds gets the same vehicles as one run of them all.  Without
    ``vehicles`` (and ``start = 0``): the cell as the sweep runs it, the study's vehicles or, with
    ``study.target_ci``, the rounds of :func:`run_cell_rounds` (``on_chunk`` then per round).
    The vehicle keys are those of the cell's :meth:`~.parse.Study.key_index`."""
    s = study.settings
    if vehicles is None and start == 0 and AdaptiveRule.of(s) is not None:
        got = run_cell_rounds(
            study, i, cfg, chunk=chunk, stop=stop, on_part=None if on_chunk is None else lambda *_: on_chunk
        )
        return None if got is None else got[0]
    cell = build_cell(cfg, s)
    trace_every = int(round(s.trace_dt / cfg.run.Ts)) if s.trace_dt else 0
    return run_cell(
        cell,
        seed=s.seed,
        cell_index=study.key_index(i),
        vehicles=s.vehicles if vehicles is None else int(vehicles),
        chunk=chunk or s.chunk,
        trace_every=trace_every,
        stop=stop,
        on_chunk=on_chunk,
        start=start,
    )


def run_cell_rounds(
    study: Study,
    i: int,
    cfg: CellConfig,
    *,
    chunk: int | None = None,
    stop: Callable[[], bool] | None = None,
    on_part: Callable[[int, int], Callable[[int, int, int], None]] | None = None,
) -> tuple[dict[str, np.ndarray], Stopping | None] | None:
    """Cell ``i`` as the sweep runs it: the study's vehicles in one run, or with
    ``study.target_ci`` in the rounds of :mod:`.adaptive` until it stops (its
    :class:`~.adaptive.Stopping`; None for a one-run cell).  ``on_part(done, used)`` gives the
    ``on_chunk`` of the run of each part (``done``: the cell's vehicles before it, ``used``: the
    vehicles of it the cell keeps).  None if ``stop()`` turned true between chunks."""
    s = study.settings
    rule = AdaptiveRule.of(s)
    if rule is None:
        res = run_cell_config(
            study,
            i,
            cfg,
            chunk=chunk,
            stop=stop,
            on_chunk=None if on_part is None else on_part(0, s.vehicles),
            vehicles=s.vehicles,
        )
        return None if res is None else (res, None)

    def part(start: int, n: int, done: int, used: int) -> dict[str, np.ndarray] | None:
        on_chunk = None if on_part is None else on_part(done, used)
        return run_cell_config(study, i, cfg, chunk=chunk, stop=stop, on_chunk=on_chunk, vehicles=n, start=start)

    return run_rounds(part, rule, chunk=int(chunk or s.chunk))


def _load_finished(out: Path, n_cells: int, log: Callable[[str], None] | None) -> dict[int, dict[str, np.ndarray]]:
    """The intact cell files among the ``n_cells`` of ``out`` (checked against
    ``cells/index.json``; a missing, truncated, altered or unrecorded one is reported through
    ``log`` in one line, removed and recomputed); refuses files of another precision."""
    want = np.dtype(jnp.result_type(float))
    index = store.read_cell_index(out)
    results: dict[int, dict[str, np.ndarray]] = {}
    for i in range(n_cells):
        st = store.check_cell(out, i, index)
        if st.state == "absent":
            continue
        if not st.ok or st.arrays is None:
            if log is not None:
                log(f"{out}/{st.problem}; recomputing cell {i}")
            store.discard_cell(out, i)
            continue
        got = st.arrays["ult"].dtype if "ult" in st.arrays else None
        if got != want:
            raise StudyError(
                f"{store.cell_path(out, i)}: holds {got} results but this run computes {want}; allowed is "
                "resuming with the same precision (--x64 or not) as the run that wrote it"
            )
        results[i] = st.arrays
    # the index keeps only the cells kept (a recomputed cell is recorded again when written)
    kept = {k: v for k, v in index.items() if k in {store.cell_path(out, i).name for i in results}}
    if kept != index:
        store.write_cell_index(out, kept)
    return results


def run_study(
    study: Study,
    out: str | Path,
    *,
    resume: bool = False,
    chunk: int | None = None,
    progress: Callable[[Progress], None] | None = None,
    stop: Callable[[], bool] | None = None,
    log: Callable[[str], None] | None = None,
    figures: bool = False,
) -> SweepResult:
    """Run (or resume) ``study`` into folder ``out``, holding its :class:`~.store.FolderLock`.
    ``stop()`` is polled between chunks; when it turns true the current cell is abandoned and
    every file stays valid.  ``resume`` needs the folder's ``study.toml`` to be the same study
    (:func:`.store.same_study`); it reuses the cell files whose checksum matches
    ``cells/index.json`` and recomputes the others (``log`` gets one line for each damaged one).
    ``progress`` is called after each chunk.  Draws no figure (see :func:`figure_data`); with
    ``figures`` the caller will, so ``meta.json`` says ``complete: false`` until
    :func:`.store.record_figures` records them."""
    out = Path(out)
    with store.FolderLock(out):
        if resume:
            store.check_inputs(out)  # a file the run read has changed: refuse (one line naming it)
        stored = store.read_study_text(out) if resume else None
        if stored is not None and not store.same_study(stored, study):
            raise StudyError(
                f"{out / store.STUDY_FILE}: the folder holds a different study; --resume needs the same "
                "study file and options"
            )
        old_figures = _old_figures(out) if resume else None
        store.prepare_folder(out, resume=resume)
        store.write_study(out, study)
        return _run(study, out, chunk=chunk, progress=progress, stop=stop, log=log, figures=figures, old=old_figures)


def _old_figures(out: Path) -> list[str] | None:
    try:
        names = store.read_meta(out).get("figures")
    except store.RunFolderError:
        return None
    return names if isinstance(names, list) else None


def _run(
    study: Study,
    out: Path,
    *,
    chunk: int | None,
    progress: Callable[[Progress], None] | None,
    stop: Callable[[], bool] | None,
    log: Callable[[str], None] | None,
    figures: bool,
    old: list[str] | None,
) -> SweepResult:
    s = study.settings
    cells = study.cells()
    n_cells = len(cells)
    rule = AdaptiveRule.of(s)
    t0 = time.perf_counter()
    compiles0 = trace_count()
    rows: dict[int, CellSummary] = {}
    cell_times: dict[int, float] = {}
    results = _load_finished(out, n_cells, log)
    reused = tuple(sorted(results))
    stops: dict[int, Stopping] = {i: stopping_point(results[i], rule) for i in results} if rule else {}
    index = store.read_cell_index(out)
    margins = [cell_margin(cfg, s) for cfg in cells]
    for i in results:
        rows[i] = cell_summary(results[i], s, margins[i])
    todo = [i for i in range(n_cells) if i not in results]
    clock = SweepClock(study, todo, sum(len(results[i]["ult"]) for i in results), chunk)
    upto = rule is not None

    def total() -> int:  # finished cells at their count, the others at the most (adaptive: up to)
        return clock.done_vehicles + (n_cells - len(results)) * s.vehicles

    complete = True
    for i, cfg in enumerate(cells):
        if i in results:
            continue
        n_samples = int(round(float(s.duration) / float(cfg.run.Ts)))
        clock.start_cell()

        def on_part(offset: int, used: int, i: int = i, n_samples: int = n_samples) -> Callable[[int, int, int], None]:
            def on_chunk(done: int, total_chunks: int, size: int) -> None:
                now = clock.chunk_done(done, size, n_samples)
                if progress is None:
                    return
                vdone = clock.done_vehicles + offset + min(done * size, used)
                rate = clock.rate
                eta = (total() - vdone) / rate if rate else None
                progress(
                    Progress(
                        len(results),
                        n_cells,
                        vdone,
                        total(),
                        now - t0,
                        i,
                        compile_s=clock.compile_s,
                        rate=rate,
                        eta=eta,
                        upto=upto,
                    )
                )

            return on_chunk

        if progress is not None and clock.steady_vehicles == 0:
            progress(Progress(len(results), n_cells, clock.done_vehicles, total(), 0.0, i, compiling=True, upto=upto))
        tc = time.perf_counter()
        got = run_cell_rounds(study, i, cfg, chunk=chunk, stop=stop, on_part=on_part)
        if got is None:
            complete = False
            break
        res, stopping = got
        cell_times[i] = time.perf_counter() - tc
        store.write_cell(out, i, res, index)
        results[i] = res
        if stopping is not None:
            stops[i] = stopping
        rows[i] = cell_summary(res, s, margins[i])
        store.write_summary(out, study, rows)
        clock.done_vehicles += len(res["ult"])
        est = clock.estimate(res)
        if progress is not None:
            rate = clock.rate
            progress(
                Progress(
                    len(results),
                    n_cells,
                    clock.done_vehicles,
                    total(),
                    time.perf_counter() - t0,
                    i,
                    compile_s=clock.compile_s,
                    rate=rate,
                    eta=(total() - clock.done_vehicles) / rate if rate else None,
                    estimate=est,
                    upto=upto,
                )
            )
        if stop is not None and stop():
            complete = len(results) == n_cells
            break
    store.write_summary(out, study, rows)
    wall = time.perf_counter() - t0
    compilations = trace_count() - compiles0
    health = {i: cell_health(results[i]) for i in sorted(results)}
    cells_complete = complete and len(results) == n_cells
    paired = bool(s.paired) and cells_complete
    # figures: those of an earlier run stay recorded when no cell changed; otherwise they are due
    fig_names = old if (old is not None and not cell_times) else None
    meta = {
        **environment(),
        "seed": s.seed,
        "wall_s": wall,
        "compile_s": clock.compile_s,
        "compilations": compilations,
        "cells": n_cells,
        "cells_done": len(results),
        "cells_computed_this_run": sorted(cell_times),
        "cells_reused": list(reused),
        "cell_wall_s": {str(k): v for k, v in cell_times.items()},
        "vehicles": s.vehicles,
        "adaptive": None if rule is None else rule.record(stops),
        "chunk": chunk or s.chunk,
        "cells_complete": cells_complete,
        "outputs": [
            store.SUMMARY_FILE,
            *([store.SAMPLES_FILE] if cells_complete else []),
            *([store.PAIRED_FILE] if paired else []),
        ],
        "figures": fig_names if figures else None,
        "complete": cells_complete and (not figures or fig_names is not None),
        "health": {str(i): h.as_dict() for i, h in health.items()},
        "inputs": store.input_hashes(input_files(study)),
    }
    if cells_complete:
        store.write_samples(out, _stack_samples(study, results))
    if paired:
        store.write_paired(out, study, paired_rows(study, results))
    store.write_meta(out, meta)
    return SweepResult(
        complete=cells_complete,
        rows=rows,
        compilations=compilations,
        wall_s=wall,
        health=health,
        computed=tuple(sorted(cell_times)),
        reused=reused,
    )


def _stack_samples(study: Study, results: dict[int, dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """``samples.npz``: every cell's per-vehicle arrays stacked (cell, vehicle, ...), padded to the
    largest cell (:func:`~.adaptive.stack_padded`), with ``cell_vehicles`` (cells,) int64: each
    cell's own count (read cell ``i`` as ``a[i, :cell_vehicles[i]]``)."""
    n = len(results)
    keys = [k for k in results[0] if k != "trace"]
    arrays = {k: stack_padded([results[i][k] for i in range(n)]) for k in keys}
    arrays["cell_vehicles"] = np.asarray([len(results[i]["ult"]) for i in range(n)], dtype=np.int64)
    bands = [i for i in study.figures.bands if "trace" in results[i]]
    if bands:  # error traces only for the cells the band figure shows (they dominate the size)
        arrays["trace"] = stack_padded([results[i]["trace"] for i in bands])
        arrays["trace_cells"] = np.asarray(bands)
    columns = zip(*[[cv[a] for a in study.axes] for cv in study.cell_values()], strict=True)
    for name, vals in zip(study.axes, columns, strict=True):
        arrays[f"axis:{name}"] = np.asarray(vals)
    arrays["thresholds"] = np.asarray(DEFAULT_THRESHOLDS)
    arrays["angle_thresholds"] = np.asarray(DEFAULT_ANGLE_THRESHOLDS)
    return arrays


# ----------------------------------------------------------------------------- figure data


@dataclass(frozen=True)
class UltimateSeries:
    """The ultimate-bound figure's data: one series per group of cells that differ only in the
    x axis (label: the other swept values).  ``x``: the swept values of the last group;
    ``xs``: each group's; ``series``: label -> ``{"p50", "p90", "max"}`` ultimate bound [m];
    ``margin``: label -> D-feasibility margins (None: not shown); ``diverged``: label ->
    diverged fractions; ``breakdown``: label -> the series' breakdown level (smallest x at which
    fewer than 90 % of the vehicles converge, :func:`hovercraft_jax.mc.breakdown_level`, the
    definition of the Theorem 6 claim 4; NaN: none), None: not marked; ``ci``: label ->
    ``{"p50", "p90"}`` -> (low, high) [m], the ``summary.csv`` intervals of those quantiles
    (confidence ``ci_conf``; NaN ends: too few vehicles), None: not shown."""

    x: np.ndarray
    xlabel: str
    xs: dict[str, np.ndarray]
    series: dict[str, dict[str, np.ndarray]]
    margin: dict[str, np.ndarray] | None
    diverged: dict[str, np.ndarray]
    log_x: bool
    log_y: bool
    breakdown: dict[str, float] | None
    ci: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] | None = None
    ci_conf: float = SUMMARY_CONF


@dataclass(frozen=True)
class SweepFigureData:
    """Everything a sweep's figures show (drawn by :func:`hovercraft_jax.figures.sweep.study_figures`).

    ``name``: the study's name (the files' prefix); ``vehicles``: per cell; ``ultimate``: the
    bound-vs-swept-value figure (None without a numeric axis); ``trace_t`` [s] and ``traces``
    (label -> ``||e(t)||`` [m], vehicles x samples) for the band figure (empty: none);
    ``paths``: label -> (X (vehicles, samples, 2) [m], p_ref (samples, 2) [m]) for the
    sample-path figure (empty: none)."""

    name: str
    vehicles: int
    ultimate: UltimateSeries | None
    trace_t: np.ndarray | None
    traces: dict[str, np.ndarray]
    paths: dict[str, tuple[np.ndarray, np.ndarray]]


def _label(values: dict[str, Any], skip: str) -> str:
    return ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in values.items() if k != skip)


def _ultimate_series(study: Study, rows: dict[int, CellSummary]) -> UltimateSeries | None:
    values = study.cell_values()
    numeric = [a for a in study.axes if all(isinstance(v, (int, float)) for v in study.axes[a])]
    x_axis = study.figures.x or (numeric[0] if numeric else None)
    if x_axis is None:
        return None
    groups: dict[str, list[int]] = {}
    for i, v in enumerate(values):
        groups.setdefault(_label(v, x_axis), []).append(i)
    series, margin, diverged, xs_of, ci, brk = {}, {}, {}, {}, {}, {}
    xs = None
    for label, idx in groups.items():
        idx = sorted(idx, key=lambda i: values[i][x_axis])
        xs = np.asarray([values[i][x_axis] for i in idx], float)
        xs_of[label] = xs
        series[label] = {q: np.asarray([getattr(rows[i], f"ultimate_{q}") for i in idx]) for q in ("p50", "p90", "max")}
        ci[label] = {
            q: tuple(np.asarray([getattr(rows[i], f"ultimate_{q}_ci_{end}") for i in idx]) for end in ("low", "high"))
            for q in ("p50", "p90")
        }
        margin[label] = np.asarray([rows[i].d_margin for i in idx])
        diverged[label] = np.asarray([rows[i].diverged_frac for i in idx])
        n = [int(rows[i].vehicles) for i in idx]
        conv = [int(round(float(rows[i].converged_frac) * m)) if m else 0 for i, m in zip(idx, n, strict=True)]
        a_star = breakdown_level(xs, conv, n).a_star
        brk[label] = float("nan") if a_star is None else a_star
    show_margin = x_axis.startswith("reference.") or x_axis.startswith("vehicle.")
    return UltimateSeries(
        x=xs,
        xlabel=axis_label(x_axis),
        xs=xs_of,
        series=series,
        margin=margin if show_margin else None,
        diverged=diverged,
        log_x=study.figures.log_x,
        log_y=study.figures.log_y,
        breakdown=brk if study.figures.breakdown else None,
        ci=ci,
    )


def figure_data(study: Study, out: str | Path, rows: dict[int, CellSummary]) -> SweepFigureData:
    """The data of the figures of a finished sweep in ``out`` (``rows``: every cell's summary,
    e.g. :attr:`SweepResult.rows`).  The error traces come from the cell files; the sample
    paths are simulated here (:func:`~hovercraft_jax.mc.simulate_vehicles`, the first
    ``figures.paths_vehicles`` vehicles with exactly their Monte Carlo draws)."""
    values = study.cell_values()
    traces: dict[str, np.ndarray] = {}
    for i in study.figures.bands:
        cell = store.load_cell(out, i)
        if "trace" in cell:
            traces[_label(values[i], "") or f"cell {i}"] = cell["trace"]
    trace_t = np.arange(next(iter(traces.values())).shape[1]) * study.settings.trace_dt if traces else None
    paths: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    if study.figures.paths and study.figures.paths_vehicles:
        cells = study.cells()
        for i in study.figures.paths:
            cell = build_cell(cells[i], study.settings)
            rec = simulate_vehicles(
                cell,
                seed=study.settings.seed,
                cell_index=study.key_index(i),
                idx=np.arange(study.figures.paths_vehicles),
            )
            paths[_label(values[i], "") or f"cell {i}"] = (np.asarray(rec.X[..., :2]), np.asarray(rec.p_ref[0]))
    return SweepFigureData(
        name=study.settings.name,
        vehicles=study.settings.vehicles,
        ultimate=_ultimate_series(study, rows),
        trace_t=trace_t,
        traces=traces,
        paths=paths,
    )
