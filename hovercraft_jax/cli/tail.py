"""``hovercraft-mc tail``: rare-event probabilities P(window-max ||e|| > B) of a study's
cells by subset simulation, with crude Monte Carlo where it reaches."""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

from ..analyses.study_file import load_study_file
from ..analyses.tail import SubsetOptions
from ..analyses.tail.cost import TailProbe, probe_tail
from ..analyses.tail.run import (
    TAIL_MODELS,
    TAIL_OUTPUTS,
    TailPlan,
    TailProgress,
    TailResult,
    TailRun,
    crude_needed,
    run_tail,
    save_tail,
)
from ..study.build import build_cell, check_references
from ..study.parse import input_files
from ..study.run_cost import (
    Estimate,
    WorkCost,
    compile_key,
    extrapolate,
    probe,
    with_costs,
    work_estimate,
)
from ..study.run_folder import META_FILE, RunFolder
from .common import (
    StopOnSignal,
    UsageError,
    add_output_options,
    command_seconds,
    enable_x64,
    estimate_lines,
    figure_module,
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
        "(p = 1e-6) at the same N. Writes DIR/tail.csv, DIR/crude.csv, DIR/tail.json, DIR/tail.png, DIR/study.toml, "
        "DIR/meta.json.",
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


def _estimate(plan: TailPlan, tp: TailProbe, crude: Estimate | None) -> Estimate:
    """The run's estimate at ``tp.levels`` levels per run (module :mod:`~hovercraft_jax.analyses.tail.cost`)."""
    s = plan.study.settings
    cells = plan.study.cells()
    shapes = {compile_key(c, c.run.n_samples(), 0, 0) for c in (build_cell(cells[i], s) for i in plan.cells)}
    n_runs = len(plan.cells) * plan.replicates
    costs = [WorkCost("subset levels", n_runs * tp.levels, tp.level_s, len(shapes), tp.compile_s)]
    if plan.coverage_reps:
        costs.append(WorkCost("coverage repetitions", plan.coverage_reps, tp.coverage_s, 1, tp.coverage_compile_s))
    base = crude or work_estimate("probes: a subset level, coverage repetitions", cells=len(plan.cells))
    return with_costs(dataclasses.replace(base, disk_bytes=0.0), costs, disk_bytes=600.0 * n_runs)


def _estimate_lines(args: argparse.Namespace, plan: TailPlan) -> list[str]:
    """The dry run's estimate: probes of a subset level (the plan's first cell), of the crude Monte
    Carlo's chunks and of the coverage check; the run itself probes nothing."""
    setup = command_seconds()
    study, opts, chosen, k_rep = plan.study, plan.options, plan.cells, plan.replicates
    crude = None
    if plan.crude_vehicles:
        cs = dataclasses.replace(study, settings=dataclasses.replace(study.settings, vehicles=plan.crude_vehicles))
        crude = extrapolate(cs, probe(cs, budget=None, traces=False), cells=list(chosen), traces=False)
    tp = probe_tail(
        study, chosen[0], plan.thresholds, options=opts, coverage=bool(plan.coverage_reps), replicates=k_rep
    )
    est = with_costs(_estimate(plan, tp, crude), setup_s=setup)
    most = with_costs(_estimate(plan, dataclasses.replace(tp, levels=opts.max_levels), crude), setup_s=setup)
    sims = len(chosen) * k_rep * tp.levels * opts.n
    head = (
        f"{args.study}: {len(chosen)} cells x {k_rep} runs x ~{tp.levels} levels x {opts.n} samples = ~{sims:,} "
        f"simulations (levels from cell {tp.cell}'s probe: P(max ||e|| > {max(plan.thresholds):g} m) ~ "
        f"{tp.p_target:.2g}; at most {opts.max_levels} levels: wall ~ {human_seconds(most.wall_s)}); crude Monte "
        f"Carlo {plan.crude_vehicles:,} vehicles per cell; coverage check {plan.coverage_reps} repetitions"
    )
    return estimate_lines(est, head=head)


def _plan(args: argparse.Namespace) -> TailPlan:
    """The run the arguments ask for, validated (:class:`UsageError` in one line)."""
    opts, reps, k_rep = _options(args)
    study = load_study_file(args.study, quick=args.quick, overrides={"seed": args.seed})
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
    return TailPlan(
        study=study,
        cells=tuple(chosen),
        thresholds=tuple(thresholds),
        options=opts,
        replicates=k_rep,
        crude_vehicles=crude_n,
        coverage_reps=reps,
    )


def _progress(plan: TailPlan) -> TailProgress:
    """The run's progress lines: per level, per cell and every 50 coverage repetitions."""
    k_rep, n = plan.replicates, plan.options.n

    def where(k: int) -> str:
        return f"cell {plan.cells[k]} ({k + 1}/{len(plan.cells)})"

    def level(k: int, rep: int, j: int, b: float, beta: float, acc: float) -> None:
        head = f"{where(k)} run {rep + 1}/{k_rep} level {j}"
        if j == 0:
            print(f"{head}: {n} independent samples", flush=True)
        else:
            print(f"{head}: b = {b:.4f} m, beta = {beta:.3f}, acceptance = {acc:.2f}", flush=True)

    def cell(k: int, r: TailResult) -> None:
        crude = plan.crude_vehicles
        print(
            f"{where(k)}: {k_rep} runs, {max(len(t) for t in r.thresholds) + 1} levels at most, "
            f"{r.simulations} simulations in {r.wall_s:.1f} s"
            + (f"; crude Monte Carlo {crude} vehicles in {r.crude_wall_s:.1f} s" if crude else ""),
            flush=True,
        )

    def coverage(d: int, total: int) -> None:
        if d % 50 == 0:
            print(f"coverage check: {d}/{total} repetitions", flush=True)

    return TailProgress(level=level, cell=cell, coverage=coverage)


def _report(result: TailRun) -> None:
    """Print each cell's estimate per threshold and the coverage check."""
    for r in result.results:
        for e in r.estimates:
            need = crude_needed(e.p_hat, e.cov)
            need_s = "-" if not math.isfinite(need) else f"{need:.3g}"
            print(
                f"cell {r.cell} B = {e.threshold:g} m: p_hat = {e.p_hat:.3g} [{e.ci_low:.3g}, {e.ci_high:.3g}], "
                f"cov {e.cov:.2f}, {e.simulations} simulations (crude MC for that cov: {need_s})"
            )
    cov, opts, reps = result.coverage, result.plan.options, result.plan.coverage_reps
    if cov is not None:
        print(
            f"coverage check (p = 1e-6, N = {opts.n}, {reps} repetitions): {cov.covered}/{reps} = "
            f"{cov.coverage:.3f} at nominal {opts.conf} for one run's interval (uncorrelated-levels "
            f"interval: {cov.coverage_independent:.3f}); {result.plan.replicates} replicates combined: "
            f"{cov.covered_replicates}/{cov.groups} = {cov.coverage_replicates:.3f}"
        )


def run(args: argparse.Namespace) -> int:
    enable_x64(args.x64)
    plan = _plan(args)
    folder = RunFolder(args.out, "tail")
    folder.check(force=args.force)
    check_references(plan.study)
    if args.dry_run:
        print("\n".join(_estimate_lines(args, plan)), flush=True)
        print(f"dry run: nothing written to {args.out}")
        return 0
    inputs = input_files(plan.study)
    with folder.open(command=args.command_line, inputs=inputs, clear=TAIL_OUTPUTS, **plan.fields()) as run_folder:
        run_folder.write_study(plan.study)
        with StopOnSignal("stopping after this cell ...", interrupt=True):
            result = run_tail(plan, _progress(plan))
        written = save_tail(run_folder, result)
        figures = []
        if not args.no_figures and result.results:
            title = f"{plan.study.settings.name}: rare-event tails"
            path = run_folder.figure_path("tail.png")
            figures.append(figure_module("tail").cells_figure(result.results, path, title=title))
        run_folder.finish(figures=figures, wall_s=result.wall_s)
    _report(result)
    for w in [*written, *figures, run_folder.file(META_FILE)]:
        print(f"wrote {w}")
    sys.stdout.flush()
    return 0
