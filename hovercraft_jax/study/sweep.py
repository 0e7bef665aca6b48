"""Sweeps: run every cell of a study, persist each finished cell, resume, write results.

The run folder is a :class:`~.run_folder.RunFolder` of kind ``"sweep"`` (the lock, ``meta.json``
with ``complete = false`` until the run ends) laid out by :mod:`.store` (``study.toml``,
``cells/``, ``summary.csv``, ``samples.npz``, ``paired.csv``).  Each file is replaced
atomically, so an interrupted run leaves every file valid and ``resume`` recomputes only the
cells without an intact cell file.  Figures are not drawn here: :func:`~.sweep_figures.sweep_figure_data` computes
what they show (the bound series, the error traces, the sample paths) and the caller's ``draw``
draws it, inside the run (an interrupted figure stage leaves ``complete = false``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Protocol

import jax.numpy as jnp
import numpy as np

from ..mc import (
    DEFAULT_ANGLE_THRESHOLDS,
    DEFAULT_THRESHOLDS,
    CellHealth,
    CellSummary,
    cell_health,
    run_cell,
    trace_count,
)
from . import store
from .adaptive import AdaptiveRule, Stopping, run_rounds, stack_padded, stopping_point
from .build import build_cell, cell_margin, cell_summary
from .pairing import paired_rows
from .parse import Study, input_files
from .run_cost import Estimate, SweepClock
from .run_folder import RunFolder
from .schema import CellConfig, StudyError
from .sweep_figures import DrawFigures, SweepFigureData, UltimateSeries, sweep_figure_data

__all__ = [
    "Progress",
    "CellExecutor",
    "SweepResult",
    "UltimateSeries",
    "SweepFigureData",
    "DrawFigures",
    "cell_summary",
    "run_cell_config",
    "run_cell_rounds",
    "run_study",
    "sweep_figure_data",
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
    by this run and those reused from the folder.  The figure stage: ``drew``, the figures drawn
    by this run (None: none drawn); ``missing``, the recorded figures that were missing, which
    made it redraw them all (None: the figure stage was due as a whole); ``finished``: the folder
    is complete (``meta.json`` says so: every cell and, when asked for, every figure)."""

    complete: bool
    rows: dict[int, CellSummary]
    compilations: int
    wall_s: float
    health: dict[int, CellHealth]
    computed: tuple[int, ...] = ()
    reused: tuple[int, ...] = ()
    drew: tuple[str, ...] | None = None
    missing: tuple[str, ...] | None = None
    finished: bool = False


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
    draw: DrawFigures | None = None,
    command: Sequence[str] = (),
    executor: CellExecutor | None = None,
) -> SweepResult:
    """Run (or resume) ``study`` into folder ``out``: a :class:`~.run_folder.RunFolder` of kind
    ``"sweep"`` whose ``meta.json`` records ``command`` (the argv that asked for the run; empty:
    called from Python).  ``stop()`` is polled between chunks; when it turns true the current
    cell is abandoned and every file stays valid (``complete = false``).  ``resume`` needs the
    folder's ``study.toml`` to be the same study (:func:`.store.same_study`) and every file the
    run read unchanged; it reuses the cell files whose checksum matches ``cells/index.json`` and
    recomputes the others (``log`` gets one line for each damaged one); a fresh run removes an
    earlier run's results (:data:`.store.RESULT_NAMES`).  ``progress`` is called after each chunk.
    ``draw(data, folder)``: the figures, drawn from :func:`~.sweep_figures.sweep_figure_data` once every cell is
    finished (unless ``stop()``), returning the files written; a resumed run whose cells are all
    reused redraws only when a recorded figure is missing.  ``executor``: the cells' blocks run as
    tasks there (a :class:`CellExecutor`, e.g. :class:`~.cluster.DaskExecutor`) while this process
    alone writes the folder (``meta.json`` then records ``cluster``); the files are those of an
    in-process run, byte for byte."""
    out = Path(out)
    with store.FolderLock(out):  # the earlier run's meta.json is read under the lock, before it is rewritten
        old_figures = _previous_figures(study, out) if resume else None
        with RunFolder(out, "sweep").open(
            command=command,
            inputs=input_files(study),
            clear=() if resume else store.RESULT_NAMES,
            seed=study.settings.seed,
            cells=len(study.cells()),
            vehicles=study.settings.vehicles,
            chunk=chunk or study.settings.chunk,
            cells_complete=False,
            figures=None,
        ) as run:
            run.write_study(study)
            return _run(study, run, _Hooks(chunk, progress, stop, log, draw, executor), old_figures)


def _previous_figures(study: Study, out: Path) -> list[str] | None:
    """Check that ``out`` may be resumed with ``study`` (its files unchanged, the same study, its
    layout intact) and return the figures its ``meta.json`` records (None: none recorded)."""
    store.check_resume_layout(out)
    meta = store.previous_meta(out)
    store.check_inputs(out, meta or {})  # a file the run read has changed: refuse (one line naming it)
    stored = store.read_study_text(out)
    if stored is not None and not store.same_study(stored, study):
        raise StudyError(
            f"{out / store.STUDY_FILE}: the folder holds a different study; --resume needs the same "
            "study file and options"
        )
    names = (meta or {}).get("figures")
    return names if isinstance(names, list) else None


class CellExecutor(Protocol):
    """Where a sweep's cells run besides this process (:class:`~.cluster.DaskExecutor`): ``setup``
    packs the study and the run's ``meta.json`` ``inputs`` for the workers; ``run_cells`` yields
    ``(cell, arrays, stopping, wall_s)`` as cells finish (arrays: exactly
    :func:`run_cell_rounds`'); ``record`` is ``meta.json``'s ``cluster`` (its task counts those
    since ``counts()`` gave ``since``: one run's, on an executor that serves several)."""

    def setup(self, study: Study, inputs: Mapping[str, Mapping[str, Any]]) -> Any: ...

    def run_cells(
        self,
        setup: Any,
        todo: Sequence[int],
        *,
        chunk: int | None = None,
        stop: Callable[[], bool] | None = None,
        on_block: Callable[[Any], None] | None = None,
    ) -> Iterator[tuple[int, dict[str, np.ndarray], Stopping | None, float]]: ...

    def counts(self) -> dict[str, int]: ...

    def record(self, study: Study, chunk: int | None, *, since: Mapping[str, int] | None = None) -> dict[str, Any]: ...


@dataclass(frozen=True)
class _Hooks:
    """What the caller of :func:`run_study` passed besides the study and the folder."""

    chunk: int | None
    progress: Callable[[Progress], None] | None
    stop: Callable[[], bool] | None
    log: Callable[[str], None] | None
    draw: DrawFigures | None
    executor: CellExecutor | None = None

    def stopped(self) -> bool:
        return self.stop is not None and self.stop()


class _Counter:
    """The running sweep's state for its progress reports: cells finished, vehicles done, the clock."""

    def __init__(self, study: Study, results: dict[int, dict[str, np.ndarray]], chunk: int | None) -> None:
        self.n_cells = len(study.cells())
        self.results = results
        self.max_vehicles = study.settings.vehicles
        self.upto = AdaptiveRule.of(study.settings) is not None
        todo = [i for i in range(self.n_cells) if i not in results]
        self.clock = SweepClock(study, todo, sum(len(results[i]["ult"]) for i in results), chunk)
        self.t0 = time.perf_counter()

    def total(self) -> int:
        """Vehicles in all: finished cells at their count, the others at the most (adaptive: up to)."""
        return self.clock.done_vehicles + (self.n_cells - len(self.results)) * self.max_vehicles

    def report(self, cell: int, vdone: int, now: float, estimate: Estimate | None = None) -> Progress:
        rate = self.clock.rate
        return Progress(
            len(self.results),
            self.n_cells,
            vdone,
            self.total(),
            now - self.t0,
            cell,
            compile_s=self.clock.compile_s,
            rate=rate,
            eta=(self.total() - vdone) / rate if rate else None,
            estimate=estimate,
            upto=self.upto,
        )

    def on_part(
        self, progress: Callable[[Progress], None] | None, i: int, n_samples: int
    ) -> Callable[[int, int], Callable[[int, int, int], None]]:
        """The ``on_part`` of :func:`run_cell_rounds` for cell ``i``: it times each chunk and reports it."""

        def on_part(offset: int, used: int) -> Callable[[int, int, int], None]:
            def on_chunk(done: int, total_chunks: int, size: int) -> None:
                now = self.clock.chunk_done(done, size, n_samples)
                if progress is not None:
                    progress(self.report(i, self.clock.done_vehicles + offset + min(done * size, used), now))

            return on_chunk

        return on_part


def _run(study: Study, run: RunFolder, hooks: _Hooks, old_figures: list[str] | None) -> SweepResult:
    s = study.settings
    cells = study.cells()
    rule = AdaptiveRule.of(s)
    compiles0 = trace_count()
    results = _load_finished(run.path, len(cells), hooks.log)
    reused = tuple(sorted(results))
    stops: dict[int, Stopping] = {i: stopping_point(results[i], rule) for i in results} if rule else {}
    index = store.read_cell_index(run.path)
    margins = [cell_margin(cfg, s) for cfg in cells]
    rows: dict[int, CellSummary] = {i: cell_summary(results[i], s, margins[i]) for i in results}
    cell_times: dict[int, float] = {}
    count = _Counter(study, results, hooks.chunk)

    def keep(i: int, res: dict[str, np.ndarray], stopping: Stopping | None, wall: float) -> Estimate | None:
        """A finished cell: its file, its row, ``summary.csv`` rewritten (each cell as it finishes)."""
        cell_times[i] = wall
        store.write_cell(run.path, i, res, index)
        results[i] = res
        if stopping is not None:
            stops[i] = stopping
        rows[i] = cell_summary(res, s, margins[i])
        store.write_summary(run, study, rows)
        count.clock.done_vehicles += len(res["ult"])
        return count.clock.estimate(res)

    since = None if hooks.executor is None else hooks.executor.counts()
    if hooks.executor is None:
        complete = _in_process(study, count, hooks, keep)
    else:
        complete = _on_executor(study, run, count, hooks, keep)
    store.write_summary(run, study, rows)
    health = {i: cell_health(results[i]) for i in sorted(results)}
    cells_complete = complete and len(results) == len(cells)
    fields = {
        "wall_s": time.perf_counter() - count.t0,
        "compile_s": count.clock.compile_s,
        "compilations": trace_count() - compiles0,
        "cells_done": len(results),
        "cells_computed_this_run": sorted(cell_times),
        "cells_reused": list(reused),
        "cell_wall_s": {str(k): v for k, v in cell_times.items()},
        "adaptive": None if rule is None else rule.record(stops),
        "cells_complete": cells_complete,
        "health": {str(i): h.as_dict() for i, h in health.items()},
    }
    if hooks.executor is not None:
        fields["cluster"] = hooks.executor.record(study, hooks.chunk, since=since)
    if cells_complete:
        store.write_samples(run, _stack_samples(study, results))
        if s.paired:
            store.write_paired(run, study, paired_rows(study, results))
    res = SweepResult(
        complete=cells_complete,
        rows=rows,
        compilations=fields["compilations"],
        wall_s=fields["wall_s"],
        health=health,
        computed=tuple(sorted(cell_times)),
        reused=reused,
    )
    # figures: those of an earlier run stay recorded when no cell changed; otherwise they are due
    return _figure_stage(study, run, hooks, res, old_figures if not cell_times else None, fields)


#: ``keep(cell, arrays, stopping, wall_s)``: store a finished cell (returns the run's estimate, once)
_Keep = Callable[[int, dict[str, np.ndarray], "Stopping | None", float], "Estimate | None"]


def _in_process(study: Study, count: _Counter, hooks: _Hooks, keep: _Keep) -> bool:
    """The cells not yet finished, one after another in this process; whether all finished."""
    s, clock, progress = study.settings, count.clock, hooks.progress
    for i, cfg in enumerate(study.cells()):
        if i in count.results:
            continue
        clock.start_cell()
        if progress is not None and clock.steady_vehicles == 0:
            start = count.report(i, clock.done_vehicles, count.t0)
            progress(replace(start, compile_s=0.0, rate=None, eta=None, compiling=True))
        tc = time.perf_counter()
        on_part = count.on_part(progress, i, int(round(float(s.duration) / float(cfg.run.Ts))))
        got = run_cell_rounds(study, i, cfg, chunk=hooks.chunk, stop=hooks.stop, on_part=on_part)
        if got is None:
            return False
        est = keep(i, got[0], got[1], time.perf_counter() - tc)
        if progress is not None:
            progress(count.report(i, clock.done_vehicles, time.perf_counter(), est))
        if hooks.stopped():
            break
    return len(count.results) == count.n_cells


def _on_executor(study: Study, run: RunFolder, count: _Counter, hooks: _Hooks, keep: _Keep) -> bool:
    """The cells not yet finished as tasks of ``hooks.executor`` (kept as they finish, in any order);
    progress after each block, its rate from the blocks after the first (the compilations apart)."""
    assert hooks.executor is not None
    todo = [i for i in range(count.n_cells) if i not in count.results]
    setup = hooks.executor.setup(study, run.meta.get("inputs") or {})
    done = [count.clock.done_vehicles, 0]  # vehicles of finished blocks, of those after the first
    first: list[float] = []

    def on_block(b: Any) -> None:
        now = time.perf_counter()
        done[0] += b.vehicles
        if first:
            done[1] += b.vehicles
        else:
            first.append(now)
        rate = done[1] / (now - first[0]) if done[1] and now > first[0] else None
        total = count.total()
        if hooks.progress is not None:
            eta = (total - done[0]) / rate if rate else None
            hooks.progress(
                Progress(
                    len(count.results),
                    count.n_cells,
                    done[0],
                    total,
                    now - count.t0,
                    b.cell,
                    0.0,
                    rate,
                    eta,
                    upto=count.upto,
                )
            )

    for i, res, stopping, wall in hooks.executor.run_cells(
        setup, todo, chunk=hooks.chunk, stop=hooks.stop, on_block=on_block
    ):
        keep(i, res, stopping, wall)
    return len(count.results) == count.n_cells


def _figure_stage(
    study: Study,
    run: RunFolder,
    hooks: _Hooks,
    res: SweepResult,
    recorded: list[str] | None,
    fields: dict[str, Any],
) -> SweepResult:
    """Draw the figures that are due (all of them when any is), then record the run in ``meta.json``:
    complete when every cell is finished and the figures, if asked for, are all there."""
    missing = None if recorded is None else [n for n in recorded if not run.file(n).is_file()]
    figures = recorded if not missing else None
    drew = None
    if res.complete and hooks.draw is not None and figures is None and not hooks.stopped():
        run.record(**fields, figures=None, outputs=run.outputs)  # an interrupted figure stage is redone by --resume
        drew = tuple(Path(p).name for p in hooks.draw(sweep_figure_data(study, run.path, res.rows), run.path))
        figures = list(drew)
    finished = res.complete and (hooks.draw is None or figures is not None)
    if finished:
        # no figure stage (None) yet: a later --resume with figures draws them
        run.finish(figures=None if hooks.draw is None else figures or (), **fields)
    else:
        run.record(**fields, figures=figures if hooks.draw is not None else None, outputs=run.outputs)
    return replace(res, drew=drew, missing=None if missing is None else tuple(missing), finished=finished)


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
