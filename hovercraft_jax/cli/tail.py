"""``hovercraft-mc tail``: rare-event probabilities P(window-max ||e|| > B) of a study's
cells by subset simulation, with crude Monte Carlo where it reaches."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from ..analyses.tail import SubsetOptions, gaussian_coverage
from ..analyses.tail.run import TAIL_MODELS, TailResult, crude_needed, csv_tables, tail_cell
from ..study.build import check_references
from ..study.parse import load_study, to_toml
from ..util.io import atomic_write_text
from ..util.provenance import environment
from .common import StopOnSignal, UsageError, add_output_options, check_output_dir, enable_x64, positive_float

ORDER = 75

QUICK = {"samples": 200, "coverage_reps": 20, "replicates": 2}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "tail",
        help="rare-event probabilities P(window-max error > B) by subset simulation",
        description="For each cell of a study, estimate P(max ||e|| over [transient, duration) > B) at every "
        "threshold B by subset simulation (Au & Beck 2001) over the standard-normal representation of all of a "
        "vehicle's random inputs (measurement noise sequence, disturbance, start, spreads, fans), with pCN moves, "
        "N samples per level and intermediate thresholds at the 0.9 quantile (p0 = 0.1); a diverged vehicle "
        "exceeds every B. One subset run per cell answers every B. Crude Monte Carlo of the cell's own vehicles "
        "gives P where it reaches, and the interval's coverage is measured on a closed-form Gaussian tail "
        "(p = 1e-6) at the same N. Writes DIR/tail.csv, DIR/crude.csv, DIR/tail.json, DIR/tail.png, DIR/study.toml.",
    )
    p.add_argument("study", type=Path, metavar="STUDY.toml", help="study file (studies/README.md)")
    p.add_argument(
        "--threshold", type=positive_float, nargs="+", required=True, metavar="B", help="thresholds B [m] (> 0)"
    )
    p.add_argument("--samples", type=int, default=None, metavar="N", help="samples per level (default 1000)")
    p.add_argument("--max-levels", type=int, default=8, metavar="M", help="at most M levels (default 8)")
    p.add_argument(
        "--replicates",
        type=int,
        default=None,
        metavar="K",
        help="independent subset runs per cell, their spread the cov and interval (default 4, >= 2)",
    )
    p.add_argument(
        "--crude-vehicles",
        type=int,
        default=None,
        metavar="V",
        help="vehicles of the crude Monte Carlo per cell (default: the study's; 0: none)",
    )
    p.add_argument(
        "--coverage-reps",
        type=int,
        default=None,
        metavar="R",
        help="repetitions of the closed-form coverage check (default 200; 0: skip)",
    )
    p.add_argument("--cells", type=str, default=None, metavar="I,J,...", help="cell indices (default: all)")
    p.add_argument("--seed", type=int, default=None, help="study seed (overrides the study)")
    add_output_options(
        p, quick=f"apply the study's [quick] table, N = {QUICK['samples']}, R = {QUICK['coverage_reps']}"
    )
    p.set_defaults(run=run)


def _options(args: argparse.Namespace) -> tuple[SubsetOptions, int, int]:
    n = args.samples if args.samples is not None else (QUICK["samples"] if args.quick else 1000)
    k = args.replicates if args.replicates is not None else (QUICK["replicates"] if args.quick else 4)
    if k < 2:
        raise UsageError(f"--replicates = {k}: allowed is an integer >= 2")
    reps = args.coverage_reps if args.coverage_reps is not None else (QUICK["coverage_reps"] if args.quick else 200)
    if n < 20 or n % 10:
        raise UsageError(f"--samples = {n}: allowed is a multiple of 10, at least 20")
    if args.max_levels < 1:
        raise UsageError(f"--max-levels = {args.max_levels}: allowed is an integer >= 1")
    if reps < 0:
        raise UsageError(f"--coverage-reps = {reps}: allowed is an integer >= 0")
    return SubsetOptions(n=n, max_levels=args.max_levels), reps, k


def _cells(args: argparse.Namespace, n_cells: int) -> list[int]:
    if args.cells is None:
        return list(range(n_cells))
    try:
        chosen = [int(c) for c in args.cells.split(",")]
    except ValueError:
        raise UsageError(f"--cells = {args.cells!r}: allowed is comma-separated cell indices") from None
    bad = [i for i in chosen if not 0 <= i < n_cells]
    if bad:
        raise UsageError(f"--cells = {args.cells!r}: allowed is cell indices < {n_cells}")
    return chosen


def _figure(results: list[TailResult], out: Path, title: str) -> Path:
    from ..figures import common, tail  # the one lazy import: matplotlib is slow to load

    common.use_agg()
    curves = []
    for r in results:
        e, c = r.estimates, r.crude
        curves.append(
            tail.TailCurve(
                label=", ".join(f"{k} = {v}" for k, v in r.values.items()) or f"cell {r.cell}",
                threshold=np.asarray([x.threshold for x in e]),
                p_hat=np.asarray([x.p_hat for x in e]),
                ci_low=np.asarray([x.ci_low for x in e]),
                ci_high=np.asarray([x.ci_high for x in e]),
                crude_threshold=np.asarray([x.threshold for x in c]),
                p_crude=np.asarray([x.p_crude for x in c]),
                crude_low=np.asarray([x.ci_low for x in c]),
                crude_high=np.asarray([x.ci_high for x in c]),
                crude_vehicles=c[0].vehicles if c else 0,
            )
        )
    return tail.tail_figure(curves, out / "tail.png", title=title)


def run(args: argparse.Namespace) -> int:
    enable_x64(args.x64)
    out: Path = args.out
    opts, reps, k_rep = _options(args)
    study = load_study(args.study, quick=args.quick, overrides={"seed": args.seed})
    s = study.settings
    chosen = _cells(args, len(study.cells()))
    crude_n = s.vehicles if args.crude_vehicles is None else args.crude_vehicles
    if crude_n < 0:
        raise UsageError(f"--crude-vehicles = {crude_n}: allowed is an integer >= 0")
    thresholds = sorted(set(float(b) for b in args.threshold))
    if max(thresholds) >= s.cap:
        raise UsageError(f"--threshold = {max(thresholds)!r}: allowed is < study.cap = {s.cap!r} (divergence)")
    for i in chosen:
        model = study.cells()[i].get("disturbance.model")
        if model not in TAIL_MODELS:
            raise UsageError(
                f"{args.study}: cell {i}: disturbance.model = {model!r}: allowed is one of {', '.join(TAIL_MODELS)} "
                "(piecewise pieces are drawn from a key during the run, outside the inputs subset simulation moves)"
            )
    check_output_dir(out, force=args.force)
    check_references(study)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "study.toml", to_toml(study))
    t0 = time.perf_counter()
    results: list[TailResult] = []
    with StopOnSignal("stopping after this cell ...", interrupt=True):
        for k, i in enumerate(chosen):
            where = f"cell {i} ({k + 1}/{len(chosen)})"

            def level(rep: int, j: int, b: float, beta: float, acc: float, where: str = where) -> None:
                head = f"{where} run {rep + 1}/{k_rep} level {j}"
                if j == 0:
                    print(f"{head}: {opts.n} independent samples", flush=True)
                else:
                    print(f"{head}: b = {b:.4f} m, beta = {beta:.3f}, acceptance = {acc:.2f}", flush=True)

            r = tail_cell(study, i, thresholds, options=opts, replicates=k_rep, crude_vehicles=crude_n, progress=level)
            results.append(r)
            print(
                f"{where}: {k_rep} runs, {max(len(t) for t in r.thresholds) + 1} levels at most, "
                f"{r.simulations} simulations in {r.wall_s:.1f} s"
                + (f"; crude Monte Carlo {crude_n} vehicles in {r.crude_wall_s:.1f} s" if crude_n else ""),
                flush=True,
            )
    coverage = None
    if reps:
        t1 = time.perf_counter()
        cov = gaussian_coverage(
            reps=reps,
            options=opts,
            seed=s.seed,
            replicates=k_rep,
            progress=lambda d, n: print(f"coverage check: {d}/{n} repetitions", flush=True) if d % 50 == 0 else None,
        )
        coverage = {**cov.__dict__, "wall_s": time.perf_counter() - t1}
    for name, text in csv_tables(results).items():
        atomic_write_text(out / name, text)
    meta = {
        **environment(),
        "study": str(args.study),
        "seed": s.seed,
        "options": opts.__dict__,
        "replicates": k_rep,
        "crude_vehicles": crude_n,
        "thresholds": thresholds,
        "wall_s": time.perf_counter() - t0,
        "coverage": coverage,
        "cells": [r.as_dict() for r in results],
    }
    atomic_write_text(out / "tail.json", json.dumps(meta, indent=2, default=_json_default) + "\n")
    written = [out / n for n in csv_tables(results)] + [out / "tail.json"]
    if not args.no_figures and results:
        written.append(_figure(results, out, title=f"{s.name}: rare-event tails"))
    for r in results:
        for e in r.estimates:
            need = crude_needed(e.p_hat, e.cov)
            need_s = "-" if not math.isfinite(need) else f"{need:.3g}"
            print(
                f"cell {r.cell} B = {e.threshold:g} m: p_hat = {e.p_hat:.3g} [{e.ci_low:.3g}, {e.ci_high:.3g}], "
                f"cov {e.cov:.2f}, {e.simulations} simulations (crude MC for that cov: {need_s})"
            )
    if coverage is not None:
        print(
            f"coverage check (p = 1e-6, N = {opts.n}, {reps} repetitions): {coverage['covered']}/{reps} = "
            f"{coverage['coverage']:.3f} at nominal {opts.conf} for one run's interval (uncorrelated-levels "
            f"interval: {coverage['coverage_independent']:.3f}); {k_rep} replicates combined: "
            f"{coverage['covered_replicates']}/{coverage['groups']} = {coverage['coverage_replicates']:.3f}"
        )
    for w in written:
        print(f"wrote {w}")
    sys.stdout.flush()
    return 0


def _json_default(v: object) -> object:
    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(f"not JSON: {type(v).__name__}")
