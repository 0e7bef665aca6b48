"""``hovercraft-mc bench``: throughput of the JAX engine (float32, float64) and the NumPy oracle."""

from __future__ import annotations

import argparse
import json
import sys
from contextlib import nullcontext
from pathlib import Path

from ..perf.bench import run_benchmark
from ..perf.report import BENCH_FILES, report_markdown, save_bench
from ..study.run_folder import RunFolder
from .common import UsageError

ORDER = 60
#: the command name and its line in ``hovercraft-mc --help`` (read without importing this module)
COMMAND = "bench"
HELP = "time the JAX Monte Carlo engine against the NumPy implementation"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        COMMAND,
        help=HELP,
        description="Time the Monte Carlo engine (run_cell: the real path with streaming metrics) in float32 "
        "and float64 and the NumPy oracle on the default radius-study scenario (R = 2 m, v = 0.5 m/s, noise and "
        "constant disturbance 0.05) for N = 1024, 8192, 65536 vehicles over 20 s (500 samples x 4 RK4 "
        "substeps), plus N = 8192 over 80 s; each configuration runs in its own child process (median of 3 "
        "after a warm-up; compile time apart; peak RSS of that child). Prints vehicle-control-steps per "
        "second, the JAX/NumPy ratios, a roofline (FLOPs, transcendentals and bytes per step counted from the "
        "compiled chunk, this machine's FMA, sin and memory peaks, the fraction of each reached) and the machine; "
        "with --out DIR it also writes the run folder DIR: benchmarks.json (the report), benchmarks.md "
        "(rendered from it) and meta.json (the committed one: --out results/bench; one folder per machine).",
    )
    p.add_argument("--json", action="store_true", help="print the JSON report instead of the table")
    p.add_argument("--quick", action="store_true", help="tiny sizes and horizon (well under a minute; for CI)")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="write the run folder DIR: benchmarks.json, benchmarks.md, meta.json (default: write nothing, only print)",
    )
    p.add_argument("--force", action="store_true", help="write into a non-empty DIR, replacing its results")
    p.add_argument(
        "--devices",
        type=int,
        default=None,
        metavar="K",
        help="JAX devices of the JAX runs (CPU: forced host devices; default: this process's "
        "device count, one per core through the CLI's default)",
    )
    p.set_defaults(run=run)


def _line(r: dict) -> str:
    if r["impl"] == "roofline":
        ps, fma = r["per_step"], r["peaks"]["fma"]
        return (
            f"roofline N={r['vehicles']:6d}: {ps['flops']:.0f} FLOPs, {ps['transcendentals']:.1f} transcendentals, "
            f"{ps['bytes']:.0f} bytes per step; FMA peak {fma['process'] / 1e9:.1f} GFLOP/s"
        )
    return (
        f"{r['impl']:8s} devices={r.get('devices', '-')!s:2s} N={r['vehicles']:6d} T={r['horizon_s']:5g}s "
        f"{r['steps_per_s'] / 1e6:8.3f} M steps/s  compile {r['compile_s']:5.2f}s  "
        f"peak {r['peak_rss_mb']:7.0f} MB"
    )


def run(args: argparse.Namespace) -> int:
    if args.devices is not None and args.devices < 1:
        raise UsageError(f"--devices = {args.devices}: allowed is an integer >= 1")
    if args.force and args.out is None:
        raise UsageError("--force without --out: allowed only with --out DIR (the run folder it may replace)")
    folder = None if args.out is None else RunFolder(args.out, "bench")
    if folder is not None:
        folder.check(force=args.force)

    def progress(r: dict) -> None:
        print(_line(r), file=sys.stderr, flush=True)

    held = nullcontext() if folder is None else folder.open(command=args.command_line, clear=BENCH_FILES)
    with held as out:
        report = run_benchmark(quick=args.quick, devices=args.devices, progress=None if args.json else progress)
        if out is not None:
            save_bench(out, report)
            out.finish(quick=report["quick"], wall_s=report["wall_s"])
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(report_markdown(report), end="")
    return 0
