"""``hovercraft-mc sweep``: run a study file's cells and write its results."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path
from typing import Any

from ..study import (
    Progress,
    Study,
    cell_margin,
    check_references,
    figure_data,
    load_study,
    read_study_text,
    run_study,
    same_study,
    stored_x64,
)
from ..util.io import DiskFullError
from .common import UsageError, add_output_options, check_output_dir, enable_x64, positive_count

ORDER = 30
#: the command that reads each analysis table of a study file
_ANALYSIS_COMMANDS = {"worstcase": "hovercraft-mc worst-case", "tune": "hovercraft-mc tune"}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a study (TOML) and write summary.csv, samples.npz, figures",
        description="Run every cell of a study file (studies/README.md) with N vehicles each and write "
        "DIR/summary.csv, DIR/samples.npz, DIR/study.toml, DIR/meta.json and figures. Finished cells "
        "are kept in DIR/cells/; --resume continues an interrupted run.",
    )
    p.add_argument("study", type=Path, metavar="STUDY.toml", help="study file")
    p.add_argument("--vehicles", type=int, default=None, metavar="N", help="vehicles per cell (overrides the study)")
    p.add_argument("--chunk", type=int, default=None, metavar="C", help="vehicles per compiled chunk")
    p.add_argument("--seed", type=int, default=None, help="random seed (overrides the study)")
    add_output_options(p, resume=True, quick="apply the study's [quick] table (small, for CI)")
    p.set_defaults(run=run)


class _Stopper:
    """SIGINT/SIGTERM: finish the running chunk, abandon the cell, leave files valid."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def __call__(self) -> bool:
        return self.signum is not None

    def handler(self, signum: int, frame: Any) -> None:
        if self.signum is not None:  # second signal: stop now
            raise KeyboardInterrupt
        self.signum = signum
        print("\nstopping after the current chunk (finished cells are kept; use --resume) ...", file=sys.stderr)


def _bar(done: int, total: int, width: int = 24) -> str:
    filled = int(width * done / max(total, 1))
    return "[" + "#" * filled + "." * (width - filled) + "]"


def check_resume(out: Path, study: Study, x64: bool) -> None:
    """``--resume`` only continues the same study (the chunk size may differ) at the same precision."""
    stored = read_study_text(out)
    if stored is not None and not same_study(stored, study):
        raise UsageError(
            f"--resume: {out / 'study.toml'} holds a different study (or different --quick, "
            "--vehicles, --seed); allowed is the same study file and options"
        )
    was = stored_x64(out)
    if was is not None:
        if was != x64:
            raise UsageError(
                f"--x64 = {x64}: {out} was run with x64 = {was}; allowed is the same precision as "
                f"the run being resumed ({'add' if was else 'drop'} --x64)"
            )


def run(args: argparse.Namespace) -> int:
    positive_count("vehicles", args.vehicles)
    positive_count("chunk", args.chunk)
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed = {args.seed}: allowed is an integer >= 0")
    study = load_study(
        args.study, quick=args.quick, overrides={"vehicles": args.vehicles, "chunk": args.chunk, "seed": args.seed}
    )
    check_output_dir(args.out, resume=args.resume, force=args.force, resumable=True)
    if study.analysis_tables:
        tables = ", ".join(f"[{t}]" for t in study.analysis_tables)
        users = ", ".join(_ANALYSIS_COMMANDS[t] for t in study.analysis_tables)
        print(f"note: {args.study}: sweep ignores {tables} (read by {users})", file=sys.stderr)
    if args.resume:
        check_resume(args.out, study, args.x64)
    enable_x64(args.x64)
    check_references(study)  # the first JAX arrays: after the precision is set
    cells = study.cells()
    n_cells = len(cells)
    for i, cfg in enumerate(cells):
        m = cell_margin(cfg, study.settings)
        if m <= 0:
            print(
                f"warning: {args.study}: {study.cell_label(i)}: the reference is not D-feasible "
                f"(margin {m:+.4f} <= 0); Theorem 6 does not cover it",
                file=sys.stderr,
            )
    stopper = _Stopper()
    old = {s: signal.signal(s, stopper.handler) for s in (signal.SIGINT, signal.SIGTERM)}
    tty = sys.stderr.isatty()
    t_start = time.perf_counter()

    def progress(p: Progress) -> None:
        rate = p.vehicles_done / max(p.elapsed, 1e-9)
        eta = (p.vehicles_total - p.vehicles_done) / max(rate, 1e-9)
        line = (
            f"{_bar(p.cells_done, p.cells_total)} cells {p.cells_done}/{p.cells_total} | "
            f"{rate:,.0f} vehicles/s | ETA {eta:,.0f} s"
        )
        print(("\r" + line) if tty else line, end="" if tty else "\n", file=sys.stderr, flush=True)

    try:
        res = run_study(
            study,
            args.out,
            resume=args.resume,
            chunk=args.chunk,
            progress=progress,
            stop=stopper,
        )
        if res.complete and not args.no_figures:
            from ..figures.sweep import study_figures  # the one lazy import: matplotlib is slow to load

            study_figures(figure_data(study, args.out, res.rows), args.out)
    except OSError as exc:
        if tty:
            print(file=sys.stderr)
        full = isinstance(exc, DiskFullError)
        print(
            f"hovercraft-mc sweep: error: {exc if full else f'cannot write to {args.out}: {exc}'}; finished "
            f"cells are kept in {args.out / 'cells'}; {'free some space and ' if full else ''}rerun with --resume",
            file=sys.stderr,
        )
        return 1
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    if tty:
        print(file=sys.stderr)
    wall = time.perf_counter() - t_start
    for i in sorted(res.health):
        h = res.health[i]
        if h.diverged or h.nonfinite_metrics:
            print(
                f"warning: {study.cell_label(i)}: {h.diverged}/{h.vehicles} vehicles diverged (non-finite "
                f"state or ||e|| > cap = {study.settings.cap:g} m); {h.nonfinite_metrics} with non-finite "
                "metrics",
                file=sys.stderr,
            )
    if not res.complete:
        print(f"interrupted: {len(res.rows)}/{n_cells} cells kept in {args.out}; rerun with --resume", file=sys.stderr)
        return 130 if stopper.signum == signal.SIGINT else 143
    n_div = sum(h.diverged for h in res.health.values())
    print(
        f"{n_cells} cells x {study.settings.vehicles} vehicles in {wall:.1f} s, "
        f"{res.compilations} compilation(s), {n_div} diverged vehicle(s); wrote {args.out / 'summary.csv'}"
    )
    return 0
