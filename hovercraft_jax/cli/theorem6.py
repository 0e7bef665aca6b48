"""``hovercraft-mc check-theorem6``: test the claims of Theorem 6 (MODEL.md §6)."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

from ..analyses.theorem6 import CLAIMS, QUICK_PLAN, Theorem6Options, check_theorem6, load_sub_studies
from ..study.build import check_references
from ..study.cluster import ClusterError, DaskExecutor, cluster_size, tasks_of
from ..study.parse import Study
from ..study.run_cost import Estimate, Rates, combine_estimates, extrapolate, on_workers, probe, with_costs
from ..study.run_folder import RunFolder
from .common import (
    StopOnSignal,
    UsageError,
    add_cluster_options,
    add_dry_run,
    add_output_options,
    cluster_options,
    command_seconds,
    enable_x64,
    estimate_lines,
    figure_module,
    positive_count,
)
from .processes import process_group

ORDER = 40
#: the command name and its line in ``hovercraft-mc --help`` (read without importing this module)
COMMAND = "check-theorem6"
HELP = "run the Theorem 6 sweeps and write a report with verdicts"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        COMMAND,
        help=HELP,
        description="Run the studies of studies/theorem6/ and write DIR/theorem6.md (report with figures), "
        "DIR/theorem6.json and DIR/theorem6_*.png: one verdict (supported, violated, inconclusive) per claim "
        "of MODEL.md §6, each computed by a stated rule. Sub-sweeps go to DIR/sweeps/NAME (cells/ removed).",
    )
    add_output_options(
        p,
        quick="sequential check: the full run's cells, durations and windows with at most "
        f"{QUICK_PLAN.fractions[-1]:.0%}% of its vehicles, each claim decided at spent confidence (< 3 min)",
        figures=False,
    )
    p.add_argument("--vehicles", type=int, default=None, metavar="N", help="vehicles per cell in every sub-study")
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        metavar="S",
        help="reseed every sub-study (its seed derived from S and its own seed): a held-out seed check",
    )
    p.add_argument(
        "--reuse",
        action="store_true",
        help="keep finished sub-sweeps in DIR/sweeps whose study.toml matches (implies --force)",
    )
    p.add_argument(
        "--worst-case",
        type=Path,
        default=None,
        metavar="DIR",
        help="a worst-case run folder (hovercraft-mc worst-case) for the report's section on the bound's supremum",
    )
    p.add_argument(
        "--tail",
        type=Path,
        default=None,
        metavar="DIR",
        help="a tail run folder (hovercraft-mc tail) for the same section (needs --worst-case)",
    )
    add_dry_run(p)
    add_cluster_options(p)
    p.set_defaults(run=run)


def _checked_studies(vehicles: int | None) -> dict[str, Study]:
    """The full run's sub-studies, their references checked (a bad one is a one-line error)."""
    studies = load_sub_studies(vehicles=vehicles)
    for study in studies.values():
        check_references(study)
    return studies


def _quick_estimate(studies: dict[str, Study], rates: Rates, looks: int) -> Estimate:
    """The sub-sweeps of ``--quick``'s first ``looks`` looks (every cell of every sub-study at each
    look, as :func:`~hovercraft_jax.analyses.theorem6.run_sequential` runs them: the look's new
    vehicles in chunks of the sub-study's round chunk)."""
    parts = []
    for st in studies.values():
        full = int(st.settings.vehicles)
        sizes = [min(full, QUICK_PLAN.vehicles(j, full)) for j in range(len(QUICK_PLAN.fractions))]
        steps = [b - a for a, b in zip([0, *sizes[:-1]], sizes, strict=True)]
        chunk = math.gcd(*[d for d in steps if d > 0])
        for d in steps[:looks]:
            if d > 0:
                look = dataclasses.replace(st, settings=dataclasses.replace(st.settings, vehicles=d, chunk=chunk))
                parts.append(extrapolate(look, rates, traces=False))
    return combine_estimates(parts)


def _on_cluster(est: Estimate, studies: dict[str, Study], cluster: Any) -> Estimate:
    """``est`` of the full run's sub-sweeps priced on ``cluster``'s workers (None: as it is)."""
    if cluster is None:
        return est
    workers, devices = cluster_size(cluster)
    tasks = sum(tasks_of(st, int(cluster.block or st.settings.chunk)) for st in studies.values())
    return on_workers(est, workers=workers, worker_devices=devices, tasks=tasks)


def _estimate_lines(quick: bool, vehicles: int | None, cluster: Any = None) -> list[str]:
    """The estimate of the sub-sweeps: one probe of the largest sub-study, its rates for all.
    The full run repeats the probe (it prints this estimate at its start), so its compilation
    and time are the run's too; ``--quick`` (which does not probe) is estimated for its first
    look and for all of them (it stops once every claim is decided); with ``cluster``, the full
    run priced on its workers."""
    studies = _checked_studies(vehicles)
    work = {n: len(st.cells()) * st.settings.vehicles * st.settings.duration for n, st in studies.items()}
    biggest = max(work, key=work.__getitem__)
    before = command_seconds()
    rates = probe(studies[biggest])
    if not quick:
        est = combine_estimates([extrapolate(st, rates, compiled={rates.key}) for st in studies.values()])
        est = _on_cluster(with_costs(est, setup_s=command_seconds()), studies, cluster)
        where = "" if cluster is None else f" on {'/'.join(map(str, cluster_size(cluster)))} workers/devices"
        return estimate_lines(est, what=f"{len(studies)} sub-studies{where}: ")
    full = combine_estimates([extrapolate(st, rates, compiled={rates.key}) for st in studies.values()])
    full = estimate_lines(with_costs(full, setup_s=command_seconds()))  # the full run repeats the probe
    lines = [f"{len(studies)} sub-studies, full run: {full[0]}", f"full run: {full[1]}"]
    for looks, what in ((1, "if every claim is decided at the first look"), (len(QUICK_PLAN.fractions), "at most")):
        est = with_costs(_quick_estimate(studies, rates, looks), setup_s=before)
        est = dataclasses.replace(est, disk_bytes=0.0)  # the quick check writes no sub-sweep
        head = f"quick, {what} ({looks} look(s), {est.vehicle_samples:,} vehicle-samples)"
        lines.append(f"{head}: {estimate_lines(est)[1]}")
    return lines


def _quick_plan_line(vehicles: int | None) -> str:
    """What ``--quick`` will do, in one line (no probe: the estimate is ``--quick --dry-run``'s)."""
    studies = _checked_studies(vehicles)
    runs = sum(len(st.cells()) * int(st.settings.vehicles) for st in studies.values())
    looks = ", ".join(f"{f:.0%}" for f in QUICK_PLAN.fractions)
    return (
        f"quick: sequential check of {len(studies)} sub-studies, looks at {looks} of each cell's vehicles, "
        f"at most {QUICK_PLAN.fractions[-1]:.0%} of the full run's {runs:,} vehicle-runs"
    )


def _check_section_folders(worstcase: Path | None, tail: Path | None) -> None:
    """Refuse a --worst-case / --tail folder without its table, and --tail alone (exit 2)."""
    if tail is not None and worstcase is None:
        raise UsageError(f"--tail = {tail}: allowed only with --worst-case DIR (the section compares the two)")
    for option, folder, table in (("--worst-case", worstcase, "worstcase.csv"), ("--tail", tail, "tail.csv")):
        if folder is not None and not (folder / table).is_file():
            raise UsageError(f"{option} = {folder}: allowed is a run folder with {table} (none there)")


def run(args: argparse.Namespace) -> int:
    positive_count("vehicles", args.vehicles)
    if args.seed is not None and not 0 <= args.seed < 2**31:
        raise UsageError(f"--seed = {args.seed}: allowed is an integer in [0, 2**31)")
    cluster = cluster_options(args, group=process_group(os.environ) is not None)
    _check_section_folders(args.worst_case, args.tail)
    out: Path = args.out
    RunFolder(out, "theorem6").check(force=args.force or args.reuse, keep=(".gitignore",))
    enable_x64(args.x64)
    if args.quick and not args.dry_run:  # the probe would cost the quick check a compilation; --dry-run estimates
        lines = _quick_plan_line(args.vehicles)
    else:
        lines = "\n".join(_estimate_lines(args.quick, args.vehicles, cluster))
    if args.dry_run:
        print(f"{lines}\ndry run: nothing written to {out}")
        return 0
    print(lines, file=sys.stderr, flush=True)
    figures = figure_module("theorem6")  # matplotlib loads slowly: only a real run draws
    names = {c.number: c.figure for c in CLAIMS}
    options = Theorem6Options(
        quick=args.quick,
        vehicles=args.vehicles,
        seed=args.seed,
        reuse=args.reuse,
        worstcase=args.worst_case,
        tail=args.tail,
    )
    t0 = time.perf_counter()

    def log(m: str) -> None:
        print(m, file=sys.stderr, flush=True)

    try:
        with (
            StopOnSignal("stopping (finished sub-sweeps are kept; rerun with --reuse) ...", interrupt=True),
            DaskExecutor(cluster, log=log) if cluster is not None else contextlib.nullcontext() as ex,
        ):
            report = check_theorem6(
                out,
                options,
                command=args.command_line,
                log=log,
                draw=lambda plot, folder: figures.theorem6_figures(plot, folder, names),
                executor=ex,
            )
    except ClusterError as exc:
        print(
            f"hovercraft-mc {COMMAND}: error: {exc}; finished sub-sweeps are kept: rerun with --reuse", file=sys.stderr
        )
        return 1
    for r in report.results:
        fragile = f" [fragile: {', '.join(r.fragile)}]" if r.fragile else ""
        print(f"claim {r.claim.number} ({r.claim.title}): {r.verdict.label}{fragile} -- {r.outcome.key}")
        if r.sequential is not None:
            q = r.sequential
            print(f"  {q['runs']:,} of {q['runs_full']:,} vehicle-runs; {q['why']}")
    if report.meta.get("quick"):
        m = report.meta
        print(f"quick: {m['runs_used']:,} of {m['runs_full']:,} vehicle-runs ({m['runs_used'] / m['runs_full']:.1%})")
    print(f"wrote {out / 'theorem6.md'} and {out / 'theorem6.json'} in {time.perf_counter() - t0:.1f} s")
    return 0
