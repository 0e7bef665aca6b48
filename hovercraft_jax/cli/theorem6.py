"""``hovercraft-mc check-theorem6``: test the claims of Theorem 6 (MODEL.md §6)."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from .common import UsageError, enable_x64

ORDER = 40


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "check-theorem6",
        help="run the Theorem 6 sweeps and write a report with verdicts",
        description="Run the studies of studies/theorem6/ and write DIR/theorem6.md (report with figures), "
        "DIR/theorem6.json and DIR/theorem6_*.png: one verdict (supported, violated, inconclusive) per claim "
        "of MODEL.md §6, each computed by a stated rule. Sub-sweeps go to DIR/sweeps/NAME (cells/ removed).",
    )
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    p.add_argument("--quick", action="store_true", help="small sweeps (the studies' [quick] tables), < 3 min")
    p.add_argument("--vehicles", type=int, default=None, metavar="N", help="vehicles per cell in every sub-study")
    p.add_argument("--force", action="store_true", help="write into a non-empty DIR")
    p.add_argument("--reuse", action="store_true",
                   help="keep finished sub-sweeps in DIR/sweeps whose study.toml matches (implies --force)")
    p.add_argument("--x64", action="store_true", help="run in float64")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if args.vehicles is not None and args.vehicles < 1:
        raise UsageError(f"--vehicles: got {args.vehicles}; must be an integer >= 1")
    out: Path = args.out
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out: {out} exists and is not a folder")
    if out.exists() and any(p.name != ".gitignore" for p in out.iterdir()) and not (args.force or args.reuse):
        raise UsageError(f"--out: {out} is not empty; use --force to replace its results")
    probe = out if out.exists() else next((p for p in out.parents if p.exists()), Path("."))
    if not os.access(probe, os.W_OK):
        raise UsageError(f"--out: {probe} is not writable")
    enable_x64(args.x64)
    from ..theorem6 import check_theorem6

    t0 = time.perf_counter()
    report = check_theorem6(out, quick=args.quick, vehicles=args.vehicles,
                            log=lambda m: print(m, file=sys.stderr, flush=True), reuse=args.reuse)
    for num, c in report["claims"].items():
        print(f"claim {num} ({c['title']}): {c['verdict']} -- {c['key']}")
    print(f"wrote {out / 'theorem6.md'} and {out / 'theorem6.json'} in {time.perf_counter() - t0:.1f} s")
    return 0
