"""``hovercraft-mc tune``: tune the gains of a study (CMA-ES over log-gains, common random
numbers), validate them on fresh draws, and optionally trace the Remark 7 front."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..analyses.tune import (
    TUNE_KEYS,
    Generation,
    ParetoPoint,
    TuneResult,
    candidate_rows,
    csv_text,
    pareto_front,
    pareto_rows,
    read_tune_study,
    tune,
    tune_option_error,
    tune_work,
    tuned_toml,
    validation_rows,
    validation_seed,
)
from ..analyses.tune.cost import probe_tune, tune_costs
from ..study.build import check_references
from ..study.estimate import with_costs, work_estimate
from ..study.parse import Study, to_toml
from ..util.io import atomic_write_text
from ..util.provenance import environment
from .common import (
    UsageError,
    add_dry_run,
    add_output_options,
    check_output_dir,
    command_seconds,
    enable_x64,
    estimate_lines,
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
    def show(g: Generation) -> None:
        state = "feasible" if g.best_feasible else "infeasible"
        print(
            f"{prefix}generation {g.generation}: best {g.best:.4g} ({state}), {100 * g.feasible_frac:.0f} % of the "
            f"generation feasible, {g.evals}/{g.budget} candidates, sigma {g.sigma:.3f}, ETA {g.eta:.0f} s",
            file=sys.stderr,
            flush=True,
        )

    return show


def _best_so_far(r: TuneResult) -> np.ndarray:
    s = r.search
    out, best = [], np.inf
    for g in range(int(s.generation.max()) + 1):
        sel = (s.generation == g) & s.scores.feasible
        if sel.any():
            best = min(best, float(np.min(s.scores.objective[sel])))
        out.append(best if np.isfinite(best) else np.nan)
    return np.asarray(out)


def _x_axis(study: Study) -> tuple[np.ndarray, str]:
    values = study.cell_values()
    numeric = [a for a in study.axes if all(isinstance(v, (int, float)) for v in study.axes[a])]
    if len(study.axes) == 1 and numeric:
        return np.asarray([v[numeric[0]] for v in values], float), numeric[0]
    return np.arange(len(values), dtype=float), "cell"


def _figure_module() -> Any:
    from ..figures import tune as figures  # the one lazy import: matplotlib only when drawing

    return figures


def _figures(study: Study, r: TuneResult, out: Path) -> list[Path]:
    fig = _figure_module()
    s, v = r.search, r.validation
    x, xlabel = _x_axis(study)
    ylabel = f"{r.problem.objective}, worst cell"
    search = fig.SearchData(
        generation=s.generation,
        objective=s.scores.objective,
        feasible=s.scores.feasible,
        best=_best_so_far(r),
        default=float(s.scores.objective[0]),
        default_feasible=bool(s.scores.feasible[0]),
        ylabel=ylabel,
    )
    rows = {w: v.of(w) for w in ("default", "tuned")}
    val = fig.ValidationData(
        x=x,
        xlabel=xlabel,
        value={w: np.asarray([c.objective for c in rs]) for w, rs in rows.items()},
        low={w: np.asarray([c.ci_low for c in rs]) for w, rs in rows.items()},
        high={w: np.asarray([c.ci_high for c in rs]) for w, rs in rows.items()},
        converged={w: np.asarray([c.converged for c in rs]) for w, rs in rows.items()},
        ylabel=r.problem.objective,
    )
    return fig.tune_figures(search, val, out, name=study.settings.name)


def _pareto_figure(study: Study, points: list[ParetoPoint], out: Path) -> Path:
    fig = _figure_module()
    rows = pareto_rows(points)
    names = points[0].result.problem.space.names
    col = {k: np.asarray([row[k] for row in rows]) for k in rows[0]}
    data = fig.ParetoData(
        r0=col["r0"],
        value={w: col[f"{w}_value"] for w in ("tuned", "default")},
        low={w: col[f"{w}_ci_low"] for w in ("tuned", "default")},
        high={w: col[f"{w}_ci_high"] for w in ("tuned", "default")},
        feasible={w: col[f"{w}_feasible"].astype(bool) for w in ("tuned", "default")},
        gains={g: col[f"gains.{g}"] for g in names},
        nominal=dict(zip(names, points[0].result.problem.space.nominal, strict=True)),
        ylabel=f"{points[0].result.problem.objective}, worst cell",
    )
    return fig.pareto_figure(data, out, name=study.settings.name)


def _summary(r: TuneResult) -> dict[str, Any]:
    v = r.validation
    out: dict[str, Any] = {"evaluations": r.evaluations, "wall_s": r.wall_s, "validation_seed": v.seed}
    for which in ("default", "tuned"):
        w = v.worst(which)
        out[which] = {
            "gains": v.gains[which],
            "worst_cell": w.cell,
            "worst_value": w.objective,
            "worst_ci": [w.ci_low, w.ci_high],
            "converged_min": min(c.converged for c in v.of(which)),
            "feasible": v.feasible(which),
        }
    out["ratio_tuned_default"] = v.ratio()
    return out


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
    study, opts = read_tune_study(args.study, quick=args.quick, overrides={"seed": args.seed})
    if args.budget is not None:
        opts = dataclasses.replace(opts, budget=args.budget)
    out: Path = args.out
    check_output_dir(out, force=args.force)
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
        print(f"dry run: nothing written to {out}")
        return 0
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "study.toml", to_toml(study) + opts.toml())
    t0 = time.perf_counter()
    meta: dict[str, Any] = {
        **environment(),
        "seed": study.settings.seed,
        "validation_seed": validation_seed(study.settings.seed),
        "options": opts.as_dict(),
    }
    written: list[Path] = []
    if args.pareto:
        points = pareto_front(study, opts, progress=lambda r0, g: _progress(f"r0 = {r0:g} m: ")(g))
        atomic_write_text(out / "pareto.csv", csv_text(pareto_rows(points)))
        atomic_write_text(
            out / "candidates.csv", csv_text([row for p in points for row in candidate_rows(p.result, {"r0": p.r0})])
        )
        atomic_write_text(
            out / "validation.csv",
            csv_text([{"r0": p.r0, **row} for p in points for row in validation_rows(p.result)]),
        )
        written += [out / "pareto.csv", out / "candidates.csv", out / "validation.csv"]
        if not args.no_figures:
            written.append(_pareto_figure(study, points, out))
        meta["pareto"] = {str(p.r0): _summary(p.result) for p in points}
        for p in points:
            _report(p.result, prefix=f"r0 = {p.r0:g} m: ")
    else:
        r = tune(study, opts, progress=_progress(""))
        atomic_write_text(out / "tuned.toml", tuned_toml(study, r))
        atomic_write_text(out / "candidates.csv", csv_text(candidate_rows(r)))
        atomic_write_text(out / "validation.csv", csv_text(validation_rows(r)))
        written += [out / "tuned.toml", out / "candidates.csv", out / "validation.csv"]
        if not args.no_figures:
            written += _figures(study, r, out)
        meta["tune"] = _summary(r)
        meta["bounds"] = {
            g: [lo, hi]
            for g, lo, hi in zip(r.problem.space.names, r.problem.space.low, r.problem.space.high, strict=True)
        }
        _report(r)
        if not r.search.scores.feasible[r.search.best]:
            print(
                "warning: no candidate met the constraint on the search draws; tuned.toml holds the least bad",
                file=sys.stderr,
            )
    meta["wall_s"] = time.perf_counter() - t0
    atomic_write_text(out / "meta.json", json.dumps(meta, indent=2) + "\n")
    written.append(out / "meta.json")
    for w in written:
        print(f"wrote {w}")
    return 0
