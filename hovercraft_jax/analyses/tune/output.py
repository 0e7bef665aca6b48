"""The ``tune`` command's files and figure data: ``tuned.toml``, ``candidates.csv``,
``validation.csv`` (and for the front ``pareto.csv``) written through a
:class:`~hovercraft_jax.study.run_folder.RunFolder`, the fields of its ``meta.json``, and the
typed data of its figures (drawn by :mod:`hovercraft_jax.figures.tune`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...study.parse import Study
from ...study.run_folder import RunFolder
from .options import TuneOptions
from .run import ParetoPoint, TuneResult, candidate_rows, pareto_rows, tuned_toml, validation_rows
from .validate import validation_seed

__all__ = [
    "SearchSeries",
    "ValidationSeries",
    "ParetoSeries",
    "figure_names",
    "output_names",
    "open_fields",
    "tune_fields",
    "pareto_fields",
    "save_tune",
    "save_pareto",
    "search_series",
    "validation_series",
    "pareto_series",
]

#: the gain sets a validation compares
GAIN_SETS = ("default", "tuned")


def figure_names(study: Study) -> dict[str, str]:
    """The figures' file names: ``search`` and ``validation`` of a tuning (named after the study),
    ``pareto`` of a front."""
    name = study.settings.name
    return {"search": f"{name}_tune_search.png", "validation": f"{name}_tune_validation.png", "pareto": "pareto.png"}


# a shared name by design: every analysis that writes a run folder names the files it may write
# (removed before a run with --force) by ``output_names(study)``
def output_names(study: Study) -> tuple[str, ...]:
    """Every file a ``tune`` run of ``study`` may write besides ``study.toml`` and ``meta.json`` (an
    earlier run's, removed before a run with ``--force``)."""
    return ("tuned.toml", "candidates.csv", "validation.csv", "pareto.csv", *figure_names(study).values())


# ----------------------------------------------------------------------------- meta.json


def open_fields(study: Study, opts: TuneOptions) -> dict[str, Any]:
    """The fields of ``meta.json`` known before the search: the search's seed, the validation's
    seed and the resolved options."""
    seed = study.settings.seed
    return {"seed": seed, "validation_seed": validation_seed(seed), "options": opts.as_dict()}


def _summary(r: TuneResult) -> dict[str, Any]:
    v = r.validation
    out: dict[str, Any] = {"evaluations": r.evaluations, "wall_s": r.wall_s, "validation_seed": v.seed}
    for which in GAIN_SETS:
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


def tune_fields(r: TuneResult) -> dict[str, Any]:
    """The fields of ``meta.json`` of a tuning: ``tune`` (candidates, wall time [s], per gain set
    its gains, worst cell with CI, smallest converged fraction and feasibility, the ratio tuned /
    default), the gains' search ``bounds`` and ``wall_s`` [s]."""
    space = r.problem.space
    bounds = {g: [lo, hi] for g, lo, hi in zip(space.names, space.low, space.high, strict=True)}
    return {"tune": _summary(r), "bounds": bounds, "wall_s": r.wall_s}


def pareto_fields(points: Sequence[ParetoPoint]) -> dict[str, Any]:
    """The fields of ``meta.json`` of a front: ``pareto`` (r0 -> the tuning's summary, as
    :func:`tune_fields`) and ``wall_s`` [s] of all its tunings."""
    return {"pareto": {str(p.r0): _summary(p.result) for p in points}, "wall_s": sum(p.result.wall_s for p in points)}


# ----------------------------------------------------------------------------- files


def save_tune(run: RunFolder, study: Study, r: TuneResult) -> list[Path]:
    """Write a tuning's ``tuned.toml`` (:func:`~.run.tuned_toml`), ``candidates.csv`` and
    ``validation.csv`` into the open folder ``run``; returns their paths."""
    return [
        run.write_text("tuned.toml", tuned_toml(study, r)),
        run.write_table("candidates.csv", candidate_rows(r)),
        run.write_table("validation.csv", validation_rows(r)),
    ]


def save_pareto(run: RunFolder, points: Sequence[ParetoPoint]) -> list[Path]:
    """Write a front's ``pareto.csv``, and every point's candidates and validation (each row
    headed by its ``r0``) to ``candidates.csv`` and ``validation.csv``; returns their paths."""
    return [
        run.write_table("pareto.csv", pareto_rows(points)),
        run.write_table("candidates.csv", [row for p in points for row in candidate_rows(p.result, {"r0": p.r0})]),
        run.write_table("validation.csv", [{"r0": p.r0, **row} for p in points for row in validation_rows(p.result)]),
    ]


# ----------------------------------------------------------------------------- figure data


@dataclass(frozen=True)
class SearchSeries:
    """The search: per candidate its ``generation`` (N,), worst-cell ``objective`` (N,) and
    ``feasible`` (N,); per generation the best feasible value so far ``best`` (G,) (NaN before the
    first feasible one); ``default``: the nominal gains' worst-cell objective on the search draws
    and ``default_feasible`` whether they meet the constraint; ``ylabel``."""

    generation: np.ndarray
    objective: np.ndarray
    feasible: np.ndarray
    best: np.ndarray
    default: float
    default_feasible: bool
    ylabel: str


@dataclass(frozen=True)
class ValidationSeries:
    """Fresh-draw validation per cell: ``x`` (C,) (the swept value of a one-axis numeric sweep,
    else the cell index) and its ``xlabel``; ``value``, ``low``, ``high``: gain set -> (C,)
    objective and CI; ``converged``: gain set -> (C,) converged fraction; ``ylabel``."""

    x: np.ndarray
    xlabel: str
    value: Mapping[str, np.ndarray]
    low: Mapping[str, np.ndarray]
    high: Mapping[str, np.ndarray]
    converged: Mapping[str, np.ndarray]
    ylabel: str


@dataclass(frozen=True)
class ParetoSeries:
    """The front: start-disk radii ``r0`` (K,) [m]; per gain set the validated worst-cell
    ``value``, ``low``, ``high`` (K,) and ``feasible`` (K,); the tuned ``gains`` (name -> (K,))
    and the ``nominal`` gains (name -> value); ``ylabel``."""

    r0: np.ndarray
    value: Mapping[str, np.ndarray]
    low: Mapping[str, np.ndarray]
    high: Mapping[str, np.ndarray]
    feasible: Mapping[str, np.ndarray]
    gains: Mapping[str, np.ndarray]
    nominal: Mapping[str, float]
    ylabel: str


def _best_so_far(r: TuneResult) -> np.ndarray:
    s = r.search
    out, best = [], np.inf
    for g in range(int(s.generation.max()) + 1):
        sel = (s.generation == g) & s.scores.feasible
        if sel.any():
            best = min(best, float(np.min(s.scores.objective[sel])))
        out.append(best if np.isfinite(best) else np.nan)
    return np.asarray(out)


def search_series(r: TuneResult) -> SearchSeries:
    """The search figure's data of tuning ``r``."""
    s = r.search
    return SearchSeries(
        generation=s.generation,
        objective=s.scores.objective,
        feasible=s.scores.feasible,
        best=_best_so_far(r),
        default=float(s.scores.objective[0]),
        default_feasible=bool(s.scores.feasible[0]),
        ylabel=f"{r.problem.objective}, worst cell",
    )


def _x_axis(study: Study) -> tuple[np.ndarray, str]:
    values = study.cell_values()
    numeric = [a for a in study.axes if all(isinstance(v, (int, float)) for v in study.axes[a])]
    if len(study.axes) == 1 and numeric:
        return np.asarray([v[numeric[0]] for v in values], float), numeric[0]
    return np.arange(len(values), dtype=float), "cell"


def validation_series(study: Study, r: TuneResult) -> ValidationSeries:
    """The validation figure's data of tuning ``r`` of ``study``."""
    v = r.validation
    x, xlabel = _x_axis(study)
    rows = {w: v.of(w) for w in GAIN_SETS}
    return ValidationSeries(
        x=x,
        xlabel=xlabel,
        value={w: np.asarray([c.objective for c in rs]) for w, rs in rows.items()},
        low={w: np.asarray([c.ci_low for c in rs]) for w, rs in rows.items()},
        high={w: np.asarray([c.ci_high for c in rs]) for w, rs in rows.items()},
        converged={w: np.asarray([c.converged for c in rs]) for w, rs in rows.items()},
        ylabel=r.problem.objective,
    )


def pareto_series(points: Sequence[ParetoPoint]) -> ParetoSeries:
    """The front figure's data (``points``: at least one)."""
    rows = pareto_rows(points)
    problem = points[0].result.problem
    names = problem.space.names
    col = {k: np.asarray([row[k] for row in rows]) for k in rows[0]}
    sets = ("tuned", "default")
    return ParetoSeries(
        r0=col["r0"],
        value={w: col[f"{w}_value"] for w in sets},
        low={w: col[f"{w}_ci_low"] for w in sets},
        high={w: col[f"{w}_ci_high"] for w in sets},
        feasible={w: col[f"{w}_feasible"].astype(bool) for w in sets},
        gains={g: col[f"gains.{g}"] for g in names},
        nominal=dict(zip(names, problem.space.nominal, strict=True)),
        ylabel=f"{problem.objective}, worst cell",
    )
