"""``hovercraft-mc worst-case``: search the admissible disturbance and noise that maximise a
cell's ultimate error and compare it with the cell's random Monte Carlo."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from ..analyses.study_file import read_study_file
from ..analyses.worstcase import (
    WORSTCASE_KEYS,
    CellResult,
    WorstCaseOptions,
    option_error,
)
from ..analyses.worstcase.cost import probe_search, search_costs
from ..analyses.worstcase.run import cell_search
from ..analyses.worstcase.run_figure_data import worstcase_figure_data
from ..analyses.worstcase.save import WorstCaseOutput, write_worst_case
from ..study.build import check_references
from ..study.laws import require_paper_law, require_smoothed
from ..study.parse import Study
from ..study.run_cost import Estimate, extrapolate, probe, with_costs
from ..study.run_folder import Run, RunFolder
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

ORDER = 70
#: the command name and its line in ``hovercraft-mc --help`` (read without importing this module)
COMMAND = "worst-case"
HELP = "search the worst admissible disturbance (and noise) of a study's cells"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        COMMAND,
        help=HELP,
        description="For each cell of a study, search the admissible disturbance (parametric: K pieces, a "
        "constant and M sinusoids per component, |delta_i(t)| <= level_i) that maximises the ultimate error, "
        "with one vehicle's plant and initial state fixed, by the cross-entropy method; compare with "
        "the cell's random Monte Carlo. The measurement noise is searched too (the same design on the six "
        "components, |nu_i| <= amplitude_i) by default, since Theorem 6 bounds the error for every admissible "
        "noise and disturbance; in a cell with noise.level = 0, or with search = disturbance, the disturbance "
        "alone. The receding-horizon adversary (method rollout) instead plays every sample: among the sign "
        "pairs admissible noise can make the law choose, and a set of admissible pushes, the one whose look-ahead "
        "rollout of the true loop ends in the largest error (a per-sample realisation, replayed exactly). With "
        "seeds > 0 the methods random, CEM and gradient (smoothed surrogate) + CEM (at equal simulation "
        "budgets) and rollout are compared against the requirement ||e|| <= 1.5 x the random maximum "
        "(falsification rate, simulations to the first violation, best at equal simulations and at equal wall "
        "time; DIR/runs.csv, DIR/curves.csv). Search options come from the study's [worstcase] table (keys: "
        + ", ".join(WORSTCASE_KEYS)
        + "); the options below override it. Writes DIR/worstcase.csv, "
        "DIR/history.csv, DIR/worst_cellNNN.npz, DIR/study.toml, DIR/meta.json and figures.",
    )
    p.add_argument("study", type=Path, metavar="STUDY.toml", help="study file (studies/README.md)")
    p.add_argument("--population", type=int, default=None, help="population per generation")
    p.add_argument("--generations", type=int, default=None, help="generations")
    p.add_argument("--pieces", type=int, default=None, help="piecewise-constant intervals K")
    p.add_argument("--sinusoids", type=int, default=None, help="sinusoids M per component")
    p.add_argument("--bound", choices=("box", "disk"), default=None, help="admissible set of the planar part")
    p.add_argument(
        "--search",
        choices=("disturbance", "disturbance,noise"),
        default=None,
        metavar="WHAT",
        help="what is searched: 'disturbance' (the disturbance alone, the vehicle's key noise) or "
        "'disturbance,noise' (default: the noise too, or the disturbance alone where the cell has noise.level = 0)",
    )
    p.add_argument(
        "--seeds",
        type=int,
        default=None,
        help="search seeds of the method comparison (random, CEM, gradient + CEM, rollout); 0: one search (--method)",
    )
    p.add_argument(
        "--method",
        choices=("cem", "rollout"),
        default=None,
        help="the one search's method with seeds = 0: cem (default) or rollout (the receding-horizon adversary)",
    )
    p.add_argument(
        "--methods",
        type=str,
        default=None,
        metavar="M,M,...",
        help="the methods the comparison runs (seeds > 0; default: random,cem,grad_cem,rollout)",
    )
    p.add_argument("--cells", type=str, default=None, metavar="I,J,...", help="cell indices (default: all)")
    p.add_argument("--vehicles", type=int, default=None, metavar="N", help="vehicles of the random Monte Carlo")
    p.add_argument("--seed", type=int, default=None, help="study seed (overrides the study)")
    add_output_options(p, quick="apply the study's [quick] and [worstcase.quick] tables")
    add_dry_run(p)
    p.set_defaults(run=run)


class _GenerationBar:
    """One progress line per generation of each cell's search (redrawn in place on a terminal)."""

    def __init__(self, n_cells: int, unit: str = "generation") -> None:
        self.tty = sys.stderr.isatty()
        self.n_cells = n_cells
        self.seen: list[int] = []
        self.unit = unit

    def __call__(self, cell: int, g: int, generations: int, best: float) -> None:
        if cell not in self.seen:
            self.seen.append(cell)
        width = 20
        filled = int(width * g / max(generations, 1))
        line = (
            f"cell {cell} ({len(self.seen)}/{self.n_cells}) [{'#' * filled}{'.' * (width - filled)}] {self.unit} "
            f"{g}/{generations} | worst so far {best:.4f} m"
        )
        if self.tty:
            eprint("\r\033[K" + line, end="\n" if g >= generations else "", flush=True)
        else:
            eprint(line, flush=True)


def _draw(run: Run) -> list[Path]:
    """The figures of the worst-case run folder ``run`` (matplotlib is imported only here)."""
    return figure_module("worstcase").worstcase_figures(worstcase_figure_data(run), run.path)


def stalled_text(r: CellResult, opts: WorstCaseOptions) -> str:
    """The line of a search that ended where it started (:attr:`CellResult.stalled`)."""
    start = (
        f"generation 0, the {opts.random_fixed} random constant draws"
        if opts.seeded and opts.random_fixed and not opts.seeds
        else "its first generation"
    )
    return (
        f"the search ended where it started: no generation improved on the starting point's bound "
        f"{r.start_best:.4f} m ({start}; worstcase.csv: stalled = True)"
    )


def _estimate(study: Study, opts: WorstCaseOptions, chosen: list[int]) -> Estimate:
    """The run's estimate: its Monte Carlo from a probe of the study's own chunk and horizon, its
    searches from their own probes (:mod:`~hovercraft_jax.analyses.worstcase.cost`); a run
    repeats the probes, and reuses what they compiled."""
    mc = probe(study, budget=None)
    sp = probe_search(study, opts, chosen[0])
    est = dataclasses.replace(extrapolate(study, mc, cells=chosen, compiled={mc.key}), disk_bytes=0.0)
    n = max(int(round(float(study.settings.duration) / float(c.run.Ts))) for c in study.cells())
    per_cell = 4.0 * (n * (23 + (18 if opts.seeds else 0)) + study.settings.vehicles)  # the npz arrays, float32
    return with_costs(
        est, search_costs(study, opts, chosen, sp), setup_s=command_seconds(), disk_bytes=len(chosen) * per_cell
    )


#: the search options a flag of the same name overrides
_FLAGS = ("population", "generations", "pieces", "sinusoids", "bound", "search", "seeds", "method", "methods")


def _given_options(args: argparse.Namespace) -> dict[str, object]:
    """The search options the command line gives (``--search`` and ``--methods`` split at their
    commas, in ``args`` too), each checked: :class:`UsageError` names the flag and what it allows."""
    given: dict[str, object] = {}
    if args.search is not None:
        args.search = tuple(args.search.split(","))
    if args.methods is not None:
        args.methods = tuple(args.methods.split(","))
    for name in _FLAGS:
        v = getattr(args, name)
        if v is not None:
            msg = option_error(name, v)
            if msg is not None:
                raise UsageError(f"--{name} = {v!r}: allowed is {msg}")
            given[name] = v
    if args.cells is not None:
        try:
            given["cells"] = tuple(int(c) for c in args.cells.split(","))
        except ValueError:
            raise UsageError(f"--cells = {args.cells!r}: allowed is comma-separated cell indices") from None
    return given


def _chosen_cells(study: Study, opts: WorstCaseOptions) -> list[int]:
    """The cells searched, every refusal raised before any work (:class:`UsageError`, or the
    plugin checks' one line): a cell or the fixed vehicle out of range, a reference the study
    cannot build, a method the controller law does not support, a method comparison in a cell
    whose noise is not searched (its gradient needs it)."""
    cells = study.cells()
    chosen = list(range(len(cells))) if opts.cells is None else list(opts.cells)
    bad = [i for i in chosen if not 0 <= i < len(cells)]
    if bad:
        raise UsageError(f"cells = {bad}: allowed is cell indices < {len(cells)}")
    if opts.vehicle >= max(1, study.settings.vehicles):
        raise UsageError(f"worstcase.vehicle = {opts.vehicle}: allowed is < study.vehicles = {study.settings.vehicles}")
    check_references(study)
    if int(opts.seeds) and "grad_cem" in opts.methods:
        require_smoothed(study, "the method comparison's grad_cem")
    if ("rollout" in opts.methods) if int(opts.seeds) else (opts.method == "rollout"):
        require_paper_law(study, "the rollout adversary", "plays the paper law's sign pairs")
    searches = {i: cell_search(study, opts, i) for i in chosen}
    no_noise = [i for i, sr in searches.items() if "noise" not in sr]
    if int(opts.seeds) and no_noise:
        why = "search = ['disturbance']" if opts.search is not None else "noise.level = 0"
        raise UsageError(
            f"seeds = {opts.seeds}: allowed is 0 in cell {no_noise[0]} ({why}): the method comparison's gradient "
            "searches the noise"
        )
    return chosen


def _note_defaults(path: Path, study: Study, opts: WorstCaseOptions) -> None:
    """The note on stderr of a study file without a ``[worstcase]`` table: the options it runs with."""
    if "worstcase" not in study.analysis_tables:
        defaults = ", ".join(f"{k}={v}" for k, v in opts.as_dict().items() if v is not None)
        if opts.search is None:
            defaults += ", search=noise and disturbance (the disturbance alone where noise.level = 0)"
        eprint(f"note: {path}: no [worstcase] table: using the defaults {defaults} (with the options given here)")


def _print_results(written: WorstCaseOutput, opts: WorstCaseOptions) -> None:
    """Each cell's worst found against its random Monte Carlo (and a stalled search's line),
    then the files written."""
    for r in written.results:
        row = r.row()
        print(
            f"cell {r.cell}: worst found {row['worst_found']:.4f} m, random MC max {row['mc_max']:.4f} m "
            f"(ratio {row['ratio_mc_max']:.3f}), fixed-noise random max {row['fixed_random_max']:.4f} m "
            f"(searched: {' and '.join(r.search)})"
        )
        if r.stalled:
            print(f"cell {r.cell}: {stalled_text(r, opts)}")
    for w in [*written.paths, *written.figures]:
        print(f"wrote {w}")


def run(args: argparse.Namespace) -> int:
    enable_x64(args.x64)
    out: Path = args.out
    folder = RunFolder(out, "worst-case")
    folder.check(force=args.force)
    overrides = {"vehicles": args.vehicles, "seed": args.seed}
    sf = read_study_file(args.study, quick=args.quick, overrides=overrides, analysis="worstcase")
    study = sf.study
    opts = dataclasses.replace(sf.worstcase, **_given_options(args))
    chosen = _chosen_cells(study, opts)
    _note_defaults(args.study, study, opts)
    est = _estimate(study, opts, chosen)
    print("\n".join(estimate_lines(est, what=f"{args.study}: ")), flush=True)
    if args.dry_run:
        print(f"dry run: nothing written to {out}")
        return 0

    unit = "search run" if opts.seeds else ("simulated second" if opts.method == "rollout" else "generation")
    bar = _GenerationBar(len(chosen), unit)
    with StopOnSignal("stopping (the cells' npz files written so far are kept) ...", interrupt=True):
        written = write_worst_case(
            folder,
            study,
            opts,
            chosen,
            command=args.command_line,
            log=lambda s: print(s, flush=True),
            progress=bar,
            draw=None if args.no_figures else _draw,
        )
    _print_results(written, opts)
    return 0
