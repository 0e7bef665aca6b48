"""``hovercraft-mc sensitivity``: first-order and total Sobol' indices, with bootstrap
intervals, of a study's random inputs for each cell's ultimate bound, its exceedance of the
cell's p90 and convergence."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

from ..analyses.study_file import read_study_file
from ..study.build import check_references
from ..study.parse import input_files
from ..study.run_folder import META_FILE, RunFolder
from .common import (
    StopOnSignal,
    UsageError,
    add_dry_run,
    add_output_options,
    command_seconds,
    enable_x64,
    eprint,
    estimate_lines,
    figure_module,
)

ORDER = 77
#: the command name and its line in ``hovercraft-mc --help`` (read without importing this module)
COMMAND = "sensitivity"
HELP = "which random input drives the bound: Sobol' indices (first order and total) with bootstrap intervals"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        COMMAND,
        help=HELP,
        description="For each cell of a study, apportion the variance of each vehicle's ultimate bound "
        "(window-max ||e|| [m]; a diverged vehicle counts at study.cap), of the indicator that it exceeds the "
        "cell's p90 bound b, and of convergence among the study's random inputs, grouped (every vehicle "
        "parameter and gain with a spread, the fan time constant and thrust errors, the disturbance realisation, "
        "the start, and the whole measurement-noise sequence as one group; a 'dummy' group reads nothing). "
        "Pick-and-freeze design: N rows of A (vehicles 0 .. N-1 of the study's keys), N of B (vehicles N .. "
        "2N-1) and, per group, A with that group's inputs from B: N (groups + 2) closed loops per cell. "
        "First-order (Saltelli 2010) and total (Jansen) indices by scipy.stats.sobol_indices, percentile "
        "bootstrap intervals seeded from the study's seed. Options come from the study's [sensitivity] table "
        "(inputs, outputs, samples, resamples, confidence, exceed_quantile; studies/README.md). Writes "
        "DIR/sensitivity.csv, DIR/sensitivity.json, DIR/study.toml, DIR/meta.json, a bar chart per cell and "
        "a heat map of S_T across the cells.",
    )
    p.add_argument("study", type=Path, metavar="STUDY.toml", help="study file (its [sensitivity] table optional)")
    p.add_argument("--samples", type=int, default=None, metavar="N", help="rows N of A and B, a power of 2")
    p.add_argument("--seed", type=int, default=None, metavar="S", help="study seed of the design's draws")
    add_output_options(p, quick="apply the study's [quick] and [sensitivity.quick] tables")
    add_dry_run(p)
    p.set_defaults(run=run)


def _progress(n_cells: int) -> Any:
    def show(cell: int, done: int, total: int, size: int) -> None:
        if done:
            eprint(f"cell {cell + 1}/{n_cells}: chunk {done}/{total} ({size} runs each)", flush=True)

    return show


def _draw(run: RunFolder, study: Any, results: list[Any]) -> list[Path]:
    """The bar chart of every cell and the heat map (matplotlib is imported only here)."""
    from ..analyses.sensitivity import bar_name, bar_series, heat_series

    fig = figure_module("sensitivity")
    out = [fig.bar_figure(bar_series(study, r), run.figure_path(bar_name(r.index))) for r in results]
    out.append(fig.heat_figure(heat_series(study, results), run.figure_path("sensitivity_heatmap.png")))
    return out


def _report(results: list[Any]) -> None:
    """Per cell and output: the inputs ranked by S_T (the top three), and zero-variance outputs."""
    for r in results:
        e = r.estimate
        for o, out in enumerate(r.outputs):
            if e.constant[o]:
                print(f"cell {r.index}: {out} has zero variance over A and B: no indices (NaN)")
                continue
            order = sorted(range(len(r.groups)), key=lambda g: -e.total[o, g])[:3]
            ranked = ", ".join(
                f"{r.groups[g]} {e.total[o, g]:.2f} [{e.total_low[o, g]:.2f}, {e.total_high[o, g]:.2f}]" for g in order
            )
            print(f"cell {r.index} {out}: S_T {ranked}")


def run(args: argparse.Namespace) -> int:
    from ..analyses.sensitivity import (
        output_names,
        run_sensitivity,
        save_sensitivity,
        sensitivity_option_error,
        study_groups,
    )
    from ..analyses.sensitivity.cost import sensitivity_estimate

    if args.samples is not None and sensitivity_option_error("samples", args.samples) is not None:
        raise UsageError(f"--samples = {args.samples}: allowed is {sensitivity_option_error('samples', args.samples)}")
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed = {args.seed}: allowed is an integer >= 0")
    enable_x64(args.x64)
    folder = RunFolder(args.out, "sensitivity")
    folder.check(force=args.force)
    sf = read_study_file(args.study, quick=args.quick, overrides={"seed": args.seed}, analysis="sensitivity")
    study, opts = sf.study, sf.sensitivity
    if args.samples is not None:
        opts = dataclasses.replace(opts, samples=args.samples)
    check_references(study)
    groups = study_groups(study, opts)
    est, _ = sensitivity_estimate(study, opts, len(groups), samples=opts.samples, setup_s=command_seconds())
    head = (
        f"{args.study}: {len(study.cells())} cells x {len(groups)} input groups, N = {opts.samples}: "
        f"{est.vehicles:,} runs per cell ({est.vehicle_samples:,} vehicle-samples)"
    )
    print("\n".join(estimate_lines(est, head=head)), file=sys.stderr, flush=True)
    if args.dry_run:
        print(f"dry run: nothing written to {args.out}")
        return 0
    opened = folder.open(
        command=args.command_line,
        inputs=input_files(study),
        clear=output_names(study),
        seed=study.settings.seed,
        options=opts.as_dict(),
        groups=list(groups),
    )
    with opened as run_folder, StopOnSignal("stopping ...", interrupt=True):
        run_folder.write_study(study, opts.toml())
        results = run_sensitivity(study, opts, progress=_progress(len(study.cells())))
        written = save_sensitivity(run_folder, study, opts, results)
        figures = [] if args.no_figures else _draw(run_folder, study, results)
        run_folder.finish(
            figures=figures,
            runs_per_cell=results[0].runs,
            cell_wall_s={str(r.index): r.wall_s for r in results},
        )
    _report(results)
    for w in [*written, *figures, run_folder.file(META_FILE)]:
        print(f"wrote {w}")
    return 0
