"""``hovercraft-mc sweep``: run a study file's cells and write its results."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path
from typing import Any

from .common import UsageError, enable_x64

ORDER = 30


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a study (TOML) and write summary.csv, samples.npz, figures",
        description="Run every cell of a study file (studies/README.md) with N vehicles each and write "
        "DIR/summary.csv, DIR/samples.npz, DIR/study.toml, DIR/meta.json and figures. Finished cells "
        "are kept in DIR/cells/; --resume continues an interrupted run.",
    )
    p.add_argument("study", type=Path, metavar="STUDY.toml", help="study file")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    p.add_argument("--vehicles", type=int, default=None, metavar="N", help="vehicles per cell (overrides the study)")
    p.add_argument("--chunk", type=int, default=None, metavar="C", help="vehicles per compiled chunk")
    p.add_argument("--seed", type=int, default=None, help="random seed (overrides the study)")
    p.add_argument("--quick", action="store_true", help="apply the study's [quick] table (small, for CI)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted run in DIR")
    p.add_argument("--force", action="store_true", help="write into a non-empty DIR, replacing its results")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--x64", action="store_true", help="run in float64")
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


def check_out_dir(out: Path, *, resume: bool, force: bool) -> None:
    """Refuse an unusable output folder before anything is computed."""
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out: {out} exists and is not a folder")
    if out.exists() and any(out.iterdir()) and not (resume or force):
        raise UsageError(f"--out: {out} is not empty; use --resume to continue or --force to replace")
    if resume and not (out / "study.toml").exists():
        raise UsageError(f"--resume: {out} holds no study.toml to resume")
    probe = out if out.exists() else next((p for p in out.parents if p.exists()), Path("."))
    import os

    if not os.access(probe, os.W_OK):
        raise UsageError(f"--out: {probe} is not writable")


def run(args: argparse.Namespace) -> int:
    from ..study import load_study

    for name in ("vehicles", "chunk"):
        v = getattr(args, name)
        if v is not None and v < 1:
            raise UsageError(f"--{name}: got {v}; must be an integer >= 1")
    study = load_study(args.study, quick=args.quick,
                       overrides={"vehicles": args.vehicles, "chunk": args.chunk, "seed": args.seed})
    check_out_dir(args.out, resume=args.resume, force=args.force)
    enable_x64(args.x64)
    from ..sweep import cell_margin, run_study

    n_cells = len(study.cells())
    for i, cfg in enumerate(study.cells()):
        m = cell_margin(cfg, study.settings)
        if m <= 0:
            print(f"warning: {args.study}: cell {i} reference is not D-feasible (margin {m:+.3f}); "
                  "Theorem 6 does not cover it", file=sys.stderr)
    stopper = _Stopper()
    old = {s: signal.signal(s, stopper.handler) for s in (signal.SIGINT, signal.SIGTERM)}
    tty = sys.stderr.isatty()
    t_start = time.perf_counter()

    def progress(p: Any) -> None:
        rate = p.vehicles_done / max(p.elapsed, 1e-9)
        eta = (p.vehicles_total - p.vehicles_done) / max(rate, 1e-9)
        line = (f"{_bar(p.cells_done, p.cells_total)} cells {p.cells_done}/{p.cells_total} | "
                f"{rate:,.0f} vehicles/s | ETA {eta:,.0f} s")
        print(("\r" + line) if tty else line, end="" if tty else "\n", file=sys.stderr, flush=True)

    try:
        res = run_study(study, args.out, resume=args.resume, chunk=args.chunk, progress=progress, stop=stopper,
                        figures=not args.no_figures)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    if tty:
        print(file=sys.stderr)
    wall = time.perf_counter() - t_start
    if not res.complete:
        print(f"interrupted: {len(res.rows)}/{n_cells} cells kept in {args.out}; rerun with --resume",
              file=sys.stderr)
        return 130 if stopper.signum == signal.SIGINT else 143
    print(f"{n_cells} cells x {study.settings['vehicles']} vehicles in {wall:.1f} s, "
          f"{res.compilations} compilation(s); wrote {args.out / 'summary.csv'}")
    return 0
