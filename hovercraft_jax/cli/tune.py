"""``hovercraft-mc tune``: tune the gains of a study (CMA-ES over log-gains, common random
numbers), validate them on fresh draws, and optionally trace the Remark 7 front."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

from ..analyses.study_file import read_study_file
from ..analyses.tune import (
    TUNE_KEYS,
    ParetoPoint,
    TuneGeneration,
    TuneResult,
    figure_names,
    open_fields,
    output_names,
    pareto_fields,
    pareto_front,
    pareto_series,
    save_pareto,
    save_tune,
    search_series,
    tune,
    tune_fields,
    tune_option_error,
    tune_work,
    validation_series,
)
from ..analyses.tune.cost import probe_tune, tune_costs
from ..study.build import check_references
from ..study.parse import Study, input_files
from ..study.run_cost import with_costs, work_estimate
from ..study.run_folder import META_FILE, RunFolder
from .common import (
    UsageError,
    add_dry_run,
    add_output_options,
    command_seconds,
    enable_x64,
    estimate_lines,
    figure_module,
)

ORDER = 75
#: the command name and its line in ``hovercraft-mc --help`` (read without importing this module)
COMMAND = "tune"
HELP = "tune the gains to minimise a Monte Carlo statistic of the error (CMA-ES), validated on fresh draws"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        COMMAND,
        help=HELP,
        description="Search the gains (gains.* named in the study's [tune] table, keys: "
        + ", ".join(TUNE_KEYS)
        + ") that minimise a summary.csv column (default ultimate_p90) in the study's worst cell, subject to "
        "a converged fraction >= min_converged in every cell (converged: not diverged and window-max ||e|| < "
        "study.converge_bound); CMA-ES over log-scaled gains, each generation one vmapped batch with the same "
        "vehicles for every candidate. The default and tuned gains are then re-run on fresh draws (another "
        "seed) with 95 % CIs. Writes DIR/tuned.toml (the study with the tuned gains), DIR/candidates.csv, "
        "DIR/validation.csv, DIR/study.toml, DIR/meta.json and figures; --pareto instead tunes for each start "
        "radius of tune.pareto_r0 and writes DIR/pareto.csv and DIR/pareto.png.",
    )
    p.add_argument("study", type=Path, metavar="STUDY.toml", help="study file with a [tune] table (studies/README.md)")
    p.add_argument("--budget", type=int, default=None, metavar="N", help="candidate gain sets (overrides tune.budget)")
    p.add_argument("--seed", type=int, default=None, metavar="S", help="study seed of the search's draws")
    p.add_argument("--pareto", action="store_true", help="the Remark 7 front over tune.pareto_r0 instead")
    add_output_options(p, quick="apply the study's [quick] and [tune.quick] tables")
    add_dry_run(p)
    p.set_defaults(run=run)


def _progress(prefix: str) -> Any:
    def show(g: TuneGeneration) -> None:
        state = "feasible" if g.best_feasible else "infeasible"
        print(
            f"{prefix}generation {g.generation}: best {g.best:.4g} ({state}), {100 * g.feasible_frac:.0f} % of the "
            f"generation feasible, {g.evals}/{g.budget} candidates, sigma {g.sigma:.3f}, ETA {g.eta:.0f} s",
            file=sys.stderr,
            flush=True,
        )

    return show


def _draw_tuning(run: RunFolder, study: Study, r: TuneResult) -> list[Path]:
    """The search and validation figures of tuning ``r`` (matplotlib is imported only here)."""
    fig, names, name = figure_module("tune"), figure_names(study), study.settings.name
    return [
        fig.search_figure(search_series(r), run.figure_path(names["search"]), name=name),
        fig.validation_figure(validation_series(study, r), run.figure_path(names["validation"]), name=name),
    ]


def _draw_front(run: RunFolder, study: Study, points: list[ParetoPoint]) -> Path:
    """The front's figure (matplotlib is imported only here)."""
    path = run.figure_path(figure_names(study)["pareto"])
    return figure_module("tune").pareto_figure(pareto_series(points), path, name=study.settings.name)


def _report(r: TuneResult, prefix: str = "") -> None:
    v = r.validation
    for which in ("default", "tuned"):
        w = v.worst(which)
        gains = ", ".join(f"{g} = {x:.4g}" for g, x in v.gains[which].items())
        conv = min(c.converged for c in v.of(which))
        print(
            f"{prefix}{which}: {gains}; fresh draws: worst cell {w.cell} {v.objective} = {w.objective:.4g} "
            f"[{w.ci_low:.4g}, {w.ci_high:.4g}] (95 % CI), converged >= {100 * conv:.1f} % in every cell"
            f"{'' if v.feasible(which) else ' (constraint fails)'}"
        )
    print(
        f"{prefix}tuned / default (validated, worst cell): {v.ratio():.3f}; "
        f"{r.evaluations} candidates in {r.wall_s:.0f} s"
    )


def _disk(opts: Any, pareto: bool) -> float:
    """Bytes of a tuning's tables: about 40 characters per gain and cell column of every candidate."""
    return 40.0 * int(opts.budget) * (len(opts.gains) + 8) * (len(opts.pareto_r0) if pareto else 1)


def run(args: argparse.Namespace) -> int:
    if args.budget is not None and tune_option_error("budget", args.budget) is not None:
        raise UsageError(f"--budget = {args.budget}: allowed is {tune_option_error('budget', args.budget)}")
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed = {args.seed}: allowed is an integer >= 0")
    enable_x64(args.x64)
    sf = read_study_file(args.study, quick=args.quick, overrides={"seed": args.seed}, analysis="tune")
    study, opts = sf.study, sf.tune
    if args.budget is not None:
        opts = dataclasses.replace(opts, budget=args.budget)
    folder = RunFolder(args.out, "tune")
    folder.check(force=args.force)
    check_references(study)
    work, _ = tune_work(study, opts, pareto=args.pareto)
    tp = probe_tune(study, opts)  # the run repeats it and reuses its compilation
    base = work_estimate(
        f"probe: a candidate batch of {tp.population} x {tp.vehicles} vehicles on cell 0",
        cells=len(study.cells()),
        vehicles=int(opts.vehicles or study.settings.vehicles),
        vehicle_seconds=work * float(study.cells()[0].run.Ts),
        vehicle_samples=work,
    )
    est = with_costs(
        base, tune_costs(opts, tp, pareto=args.pareto), setup_s=command_seconds(), disk_bytes=_disk(opts, args.pareto)
    )
    runs = f"{len(opts.pareto_r0)} front points x " if args.pareto else ""
    print("\n".join(estimate_lines(est, what=f"{args.study}: {runs}tuning over ")), file=sys.stderr, flush=True)
    if args.dry_run:
        print(f"dry run: nothing written to {args.out}")
        return 0
    opened = folder.open(
        command=args.command_line, inputs=input_files(study), clear=output_names(study), **open_fields(study, opts)
    )
    with opened as run_folder:
        run_folder.write_study(study, opts.toml())
        figures: list[Path] = []
        if args.pareto:
            points = pareto_front(study, opts, progress=lambda r0, g: _progress(f"r0 = {r0:g} m: ")(g))
            written = save_pareto(run_folder, points)
            if not args.no_figures:
                figures.append(_draw_front(run_folder, study, points))
            run_folder.finish(figures=figures, **pareto_fields(points))
            for p in points:
                _report(p.result, prefix=f"r0 = {p.r0:g} m: ")
        else:
            r = tune(study, opts, progress=_progress(""))
            written = save_tune(run_folder, study, r)
            if not args.no_figures:
                figures += _draw_tuning(run_folder, study, r)
            run_folder.finish(figures=figures, **tune_fields(r))
            _report(r)
            if not r.search.scores.feasible[r.search.best]:
                print(
                    "warning: no candidate met the constraint on the search draws; tuned.toml holds the least bad",
                    file=sys.stderr,
                )
    for w in [*written, *figures, run_folder.file(META_FILE)]:
        print(f"wrote {w}")
    return 0
