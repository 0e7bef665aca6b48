"""``hovercraft-mc sweep``: run a study file's cells and write its results."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time
from pathlib import Path
from typing import Any

from ..analyses.study_file import load_study_file
from ..study import (
    Progress,
    Study,
    SweepFigureData,
    check_references,
    run_study,
)
from ..study.adaptive import AdaptiveRule
from ..study.build import cell_warning, reference_note
from ..study.cluster import ClusterError, DaskExecutor, cluster_size, tasks_of
from ..study.run_cost import extrapolate, on_workers, probe, with_costs
from ..study.run_folder import RunFolder
from ..study.schema import ANALYSIS_TABLES
from ..study.store import check_resumable
from ..util.io import DiskFullError
from .common import (
    StopOnSignal,
    UsageError,
    add_cluster_options,
    add_dry_run,
    add_output_options,
    cluster_options,
    command_seconds,
    enable_x64,
    eprint,
    estimate_lines,
    figure_module,
    human_seconds,
    positive_count,
    positive_float,
)
from .processes import process_group

ORDER = 30
#: the command name and its line in ``hovercraft-mc --help`` (read without importing this module)
COMMAND = "sweep"
HELP = "run a study (TOML) and write summary.csv, samples.npz, figures"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        COMMAND,
        help=HELP,
        description="Run every cell of a study file (studies/README.md) with N vehicles each and write "
        "DIR/summary.csv, DIR/samples.npz, DIR/study.toml, DIR/meta.json and figures. Finished cells "
        "are kept in DIR/cells/; --resume continues an interrupted run.",
    )
    p.add_argument("study", type=Path, metavar="STUDY.toml", help="study file")
    p.add_argument(
        "--vehicles",
        type=int,
        default=None,
        metavar="N",
        help="vehicles per cell (overrides the study; with --target-ci the most per cell, MAX)",
    )
    p.add_argument(
        "--target-ci",
        type=positive_float,
        default=None,
        metavar="W",
        help="adaptive: each cell adds rounds of study.round_vehicles vehicles until the 95%% interval of "
        "its p90 window-max ||e|| is narrower than W [m], or MAX vehicles (overrides study.target_ci)",
    )
    p.add_argument("--chunk", type=int, default=None, metavar="C", help="vehicles per compiled chunk")
    p.add_argument("--seed", type=int, default=None, help="random seed (overrides the study)")
    add_output_options(p, resume=True, quick="apply the study's [quick] table (small, for CI)")
    add_dry_run(p)
    add_cluster_options(p)
    p.set_defaults(run=run, multiprocess=True)  # may run as one process of a group (cli/processes.py)


def _bar(done: int, total: int, width: int = 24) -> str:
    filled = int(width * done / max(total, 1))
    return "[" + "#" * filled + "." * (width - filled) + "]"


def warn_d_infeasible(study: Study) -> None:
    """One warning line per cell whose nominal reference is not D-feasible; for a waypoint path,
    one note line per cell with its largest D-feasible speed."""
    for i, cfg in enumerate(study.cells()):
        note = reference_note(cfg)
        if note:
            eprint(f"note: {study.path}: {study.cell_label(i)}: {note}")
        warning = cell_warning(study, i)
        if warning:
            eprint(warning)


class _Bar:
    """The progress line: per chunk, vehicles/s and ETA from the steady-state chunks only,
    the compile time apart; the run's estimate once."""

    def __init__(self) -> None:
        self.tty = sys.stderr.isatty()
        self.open = False
        self._cells: int | None = None

    def line(self, text: str) -> None:
        if self.tty:
            eprint("\r\033[K" + text, end="", flush=True)
            self.open = True
        else:
            eprint(text, flush=True)

    def note(self, text: str) -> None:
        self.end()
        eprint(text, flush=True)

    def end(self) -> None:
        if self.open:
            eprint()
            self.open = False

    def __call__(self, p: Progress) -> None:
        if p.estimate is not None:
            what = "to compute (adaptive, at most): " if p.upto else "to compute: "
            self.note("\n".join(estimate_lines(p.estimate, what=what)))
        comp = f"compiled in {p.compile_s:.1f} s" if p.compile_s else ""
        if p.compiling:
            if self.tty or p.vehicles_done == 0:
                self.line(f"{_bar(p.cells_done, p.cells_total)} cells {p.cells_done}/{p.cells_total} | compiling ...")
            return
        speed = f"{p.rate:,.0f} vehicles/s | ETA {human_seconds(p.eta or 0.0)}" if p.rate else "measuring speed"
        if p.upto:
            speed = speed.replace("ETA", "ETA at most")
        text = (
            f"{_bar(p.vehicles_done, p.vehicles_total)} cells {p.cells_done}/{p.cells_total}, vehicles "
            f"{p.vehicles_done:,}/{'up to ' if p.upto else ''}{p.vehicles_total:,} | {speed}"
            + (f" | {comp}" if comp else "")
        )
        if self.tty or p.cells_done != self._cells:
            self.line(text)  # not a terminal: one line per finished cell
        self._cells = p.cells_done


def run(args: argparse.Namespace) -> int:
    positive_count("vehicles", args.vehicles)
    positive_count("chunk", args.chunk)
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed = {args.seed}: allowed is an integer >= 0")
    cluster = cluster_options(args, group=process_group(os.environ) is not None)
    overrides = {"vehicles": args.vehicles, "chunk": args.chunk, "seed": args.seed, "target_ci": args.target_ci}
    study = load_study_file(args.study, quick=args.quick, overrides=overrides)
    rule = AdaptiveRule.of(study.settings)
    RunFolder(args.out, "sweep").check(resume=args.resume, force=args.force, resumable=True)
    if study.analysis_tables:
        tables = ", ".join(f"[{t}]" for t in study.analysis_tables)
        users = ", ".join(f"hovercraft-mc {ANALYSIS_TABLES[t]}" for t in study.analysis_tables)
        print(f"note: {args.study}: sweep checks {tables} but runs no analysis (read by {users})", file=sys.stderr)
    if args.resume:
        check_resumable(args.out, study, args.x64)
    enable_x64(args.x64)
    with StopOnSignal("stopping after the current chunk (finished cells are kept; use --resume) ...") as stopper:
        check_references(study)  # the first JAX arrays: after the precision is set
        warn_d_infeasible(study)
        if args.dry_run:
            setup = command_seconds()  # the run repeats the start and the checks, not the probe
            est = with_costs(extrapolate(study, probe(study, chunk=args.chunk), chunk=args.chunk), setup_s=setup)
            if cluster is not None:
                est = _on_cluster(est, study, cluster, args.chunk)
            if rule is not None:
                print(f"{args.study}: adaptive: {rule.describe()}; the estimate is for the most")
            print("\n".join(estimate_lines(est, what=f"{args.study}: ")))
            print(f"dry run: nothing written to {args.out}")
            return 0
        return _sweep(args, study, stopper, cluster)


def _on_cluster(est: Any, study: Study, cluster: Any, chunk: int | None) -> Any:
    """The dry run's estimate on the cluster: its worker count (a scheduler's, counted now) and devices."""
    workers, devices = cluster_size(cluster)
    block = int(cluster.block or chunk or study.settings.chunk)
    tasks = tasks_of(study, block)
    print(
        f"{study.path}: on {workers} worker(s) of {devices} device(s) each, {tasks} task(s) of at most "
        f"{block} vehicles (an estimate: workers as fast as this machine's devices)"
    )
    return on_workers(est, workers=workers, worker_devices=devices, tasks=tasks)


def _sweep(args: argparse.Namespace, study: Study, stopper: StopOnSignal, cluster: Any = None) -> int:
    """The run itself (its figure stage included: the folder stays locked; with ``cluster``, its
    cells as tasks of a :class:`~hovercraft_jax.study.cluster.DaskExecutor`) and its report."""
    n_cells = len(study.cells())
    bar = _Bar()

    def draw(data: SweepFigureData, folder: Path) -> list[Path]:
        bar.end()
        return figure_module("sweep").study_figures(data, folder)

    t_start = time.perf_counter()
    try:
        with DaskExecutor(cluster, log=bar.note) if cluster is not None else contextlib.nullcontext() as ex:
            res = run_study(
                study,
                args.out,
                resume=args.resume,
                chunk=args.chunk,
                progress=bar,
                stop=stopper,
                log=bar.note,
                draw=None if args.no_figures else draw,
                command=args.command_line,
                executor=ex,
            )
    except ClusterError as exc:
        bar.end()
        eprint(
            f"hovercraft-mc sweep: error: {exc}; finished cells are kept in {args.out / 'cells'}; rerun with --resume"
        )
        return 1
    except OSError as exc:
        bar.end()
        full = isinstance(exc, DiskFullError)
        eprint(
            f"hovercraft-mc sweep: error: {exc if full else f'cannot write to {args.out}: {exc}'}; finished "
            f"cells are kept in {args.out / 'cells'}; {'free some space and ' if full else ''}rerun with --resume"
        )
        return 1
    bar.end()
    wall = time.perf_counter() - t_start
    for i in sorted(res.health):
        h = res.health[i]
        if h.diverged or h.nonfinite_metrics:
            eprint(
                f"warning: {study.cell_label(i)}: {h.diverged}/{h.vehicles} vehicles diverged (non-finite "
                f"state or ||e|| > cap = {study.settings.cap:g} m); {h.nonfinite_metrics} with non-finite "
                "metrics"
            )
        if h.bad_commands:
            eprint(
                f"warning: {study.cell_label(i)}: {h.bad_commands}/{h.vehicles} vehicles got a fan command outside "
                f"the law's declared set ({study.cells()[i].controller.partition('@')[0]}) at some sample"
            )
    if not res.finished:
        eprint(f"interrupted: {len(res.rows)}/{n_cells} cells kept in {args.out}; rerun with --resume")
        return stopper.status
    n_div = sum(h.diverged for h in res.health.values())
    if res.drew is None:
        figs = ""
    elif res.missing is None:
        figs = f"; drew {len(res.drew)} figure(s)"
    else:
        figs = f"; redrew {', '.join(res.missing)} (all {len(res.drew)} figures drawn again)"
    reused = f", {len(res.reused)} reused" if args.resume else ""
    if AdaptiveRule.of(study.settings) is None:
        size = f"{study.settings.vehicles} vehicles"
    else:
        used = sum(r.vehicles for r in res.rows.values())
        size = f"up to {study.settings.vehicles} vehicles ({used} in all, adaptive)"
    # on a cluster the workers compile; this process's count would read as none
    compiled = "compiled on the workers" if cluster is not None else f"{res.compilations} compilation(s)"
    print(
        f"{n_cells} cells x {size}: {len(res.computed)} cells computed{reused} in "
        f"{wall:.1f} s ({compiled}), {n_div} diverged vehicle(s){figs}; wrote "
        f"{args.out / 'summary.csv'}"
    )
    return stopper.status if stopper() else 0
