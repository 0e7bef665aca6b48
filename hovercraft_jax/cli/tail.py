"""``hovercraft-mc tail``: rare-event probabilities P(window-max ||e|| > B) of a study's
cells by subset simulation, with crude Monte Carlo where it reaches."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from ..analyses.tail import SubsetOptions, gaussian_coverage
from ..analyses.tail.cost import TailProbe, probe_tail
from ..analyses.tail.run import TAIL_MODELS, TailResult, crude_needed, csv_tables, tail_cell
from ..study.build import build_cell, check_references
from ..study.estimate import (
    Cost,
    Estimate,
    compile_key,
    extrapolate,
    probe,
    with_costs,
    work_estimate,
)
from ..study.parse import Study, load_study, to_toml
from ..util.io import atomic_write_text
from ..util.provenance import environment
from .common import (
    StopOnSignal,
    UsageError,
    add_output_options,
    check_output_dir,
    command_seconds,
    enable_x64,
    estimate_lines,
    human_seconds,
    positive_float,
)

ORDER = 75
#: the command name and its line in ``hovercraft-mc --help`` (read without importing this module)
COMMAND = "tail"
HELP = "rare-event probabilities P(window-max error > B) by subset simulation"

QUICK = {"samples": 200, "coverage_reps": 20, "replicates": 2}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        COMMAND,
        help=HELP,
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
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="validate, then print the cells, samples and simulations and the estimated wall time, peak memory "
        "and disk (from short timed probes: a subset level, crude Monte Carlo chunks, coverage repetitions); "
        "writes nothing",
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


def _estimate(
    study: Study, chosen: list[int], tp: TailProbe, opts: SubsetOptions, reps: int, k_rep: int, crude: Estimate | None
) -> Estimate:
    """The run's estimate at ``tp.levels`` levels per run (module :mod:`~hovercraft_jax.analyses.tail.cost`)."""
    s = study.settings
    cells = study.cells()
    shapes = {compile_key(c, c.run.n_samples(), 0, 0) for c in (build_cell(cells[i], s) for i in chosen)}
    costs = [Cost("subset levels", len(chosen) * k_rep * tp.levels, tp.level_s, len(shapes), tp.compile_s)]
    if reps:
        costs.append(Cost("coverage repetitions", reps, tp.coverage_s, 1, tp.coverage_compile_s))
    base = crude or work_estimate("probes: a subset level, coverage repetitions", cells=len(chosen))
    return with_costs(dataclasses.replace(base, disk_bytes=0.0), costs, disk_bytes=600.0 * len(chosen) * k_rep)


def _estimate_lines(
    args: argparse.Namespace,
    study: Study,
    chosen: list[int],
    thresholds: list[float],
    opts: SubsetOptions,
    reps: int,
    k_rep: int,
    crude_n: int,
) -> list[str]:
    """The dry run's estimate: probes of a subset level (cell ``chosen[0]``), of the crude Monte
    Carlo's chunks and of the coverage check; the run itself probes nothing."""
    setup = command_seconds()
    s = study.settings
    crude = None
    if crude_n:
        cs = dataclasses.replace(study, settings=dataclasses.replace(s, vehicles=crude_n))
        crude = extrapolate(cs, probe(cs, budget=None, traces=False), cells=chosen, traces=False)
    tp = probe_tail(study, chosen[0], thresholds, options=opts, coverage=bool(reps), replicates=k_rep)
    est = with_costs(_estimate(study, chosen, tp, opts, reps, k_rep, crude), setup_s=setup)
    most = _estimate(study, chosen, dataclasses.replace(tp, levels=opts.max_levels), opts, reps, k_rep, crude)
    most = with_costs(most, setup_s=setup)
    sims = len(chosen) * k_rep * tp.levels * opts.n
    head = (
        f"{args.study}: {len(chosen)} cells x {k_rep} runs x ~{tp.levels} levels x {opts.n} samples = ~{sims:,} "
        f"simulations (levels from cell {tp.cell}'s probe: P(max ||e|| > {max(thresholds):g} m) ~ {tp.p_target:.2g}; "
        f"at most {opts.max_levels} levels: wall ~ {human_seconds(most.wall_s)}); crude Monte Carlo "
        f"{crude_n:,} vehicles per cell; coverage check {reps} repetitions"
    )
    return estimate_lines(est, head=head)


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
    if args.dry_run:
        print("\n".join(_estimate_lines(args, study, chosen, thresholds, opts, reps, k_rep, crude_n)), flush=True)
        print(f"dry run: nothing written to {out}")
        return 0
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
