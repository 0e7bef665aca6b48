"""The tuning problem: candidate gain sets scored on every cell of a study under common
random numbers, and the objective, constraint and penalty of the search.

A candidate's score in cell ``c`` is the summary.csv column ``objective`` of its vehicles
(:func:`~hovercraft_jax.mc.summarise_cell`, the sweep's own numbers); its *converged*
fraction is that of vehicles not diverged with window-max ``||e|| < study.converge_bound``.
The search minimises the worst cell's value subject to ``converged >= min_converged`` in
every cell.  An infeasible candidate scores ``ceiling x (1 + shortfall)``, where ceiling is
an upper bound of the objective over all non-diverged vehicles (``study.cap`` for
``ultimate_*``, ``study.duration`` for ``settling_*``, ``2 / Ts`` for ``switch_rate``) and
shortfall ``= max(0, min_converged - min over cells of converged)``: every infeasible
candidate ranks behind every feasible one, and among themselves by how far they miss.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import jax.numpy as jnp
import numpy as np

from ...core.control_law import gain_names, law_of, own_gains
from ...mc import DEFAULT_THRESHOLDS, GAIN_FIELDS, Cell, run_candidates, settling_times
from ...study.build import build_cell, cell_margin
from ...study.parse import Study
from ...study.schema import StudyError
from ...study.sweep import cell_summary
from .options import TuneOptions, gain_bounds
from .search import GainSpace, Scores

__all__ = [
    "TuneProblem",
    "Evaluation",
    "make_tune_problem",
    "evaluate_gains",
    "vehicle_values",
    "objective_quantile",
    "with_offset",
]


@dataclass(frozen=True)
class TuneProblem:
    """A study prepared for tuning: its cells (built once), their labels and swept values, each
    cell's nominal gains and D-feasibility margin, the gain space, the objective column, the
    constraint (``min_converged``, ``converge_bound`` [m]), the penalty's ``ceiling``, the
    draws' ``seed`` and the ``vehicles`` per cell and candidate."""

    study: Study
    cells: tuple[Cell, ...]
    labels: tuple[str, ...]
    values: tuple[dict[str, Any], ...]
    nominal: tuple[dict[str, float], ...]
    margins: tuple[float, ...]
    space: GainSpace
    objective: str
    min_converged: float
    converge_bound: float
    ceiling: float
    seed: int
    vehicles: int
    #: the study keys of the tuned gains: ``gains.`` (a law on the paper's gains) or
    #: ``controller_gains.`` (a plugin's own)
    prefix: str = "gains."


@dataclass(frozen=True)
class Evaluation:
    """Candidates (P) on every cell (C): ``objective`` (P, C) (the summary.csv column, NaN if
    every vehicle diverged), ``converged`` (P, C) and ``diverged`` (P, C) fractions, the
    :class:`~.search.Scores` of the search (worst cell, feasibility, penalty) and, if kept,
    ``values[p][c]``: the per-vehicle values the objective is a statistic of."""

    objective: np.ndarray
    converged: np.ndarray
    diverged: np.ndarray
    scores: Scores
    values: tuple[tuple[np.ndarray, ...], ...] | None = None


def _ceiling(objective: str, study: Study) -> float:
    s = study.settings
    if objective.startswith("ultimate_"):
        return float(s.cap)
    if objective.startswith("settling_"):
        return float(s.duration)
    return max(2.0 / float(c.run.Ts) for c in study.cells())


def make_tune_problem(study: Study, opts: TuneOptions, *, seed: int | None = None) -> TuneProblem:
    """The tuning problem of ``study`` with options ``opts``; ``seed`` (default the study's)
    is the seed of every candidate's draws."""
    s = study.settings
    cfgs = study.cells()
    cells = tuple(build_cell(cfg, s) for cfg in cfgs)  # a plugin law imported here
    own = own_gains(cfgs[0].controller)
    names = gain_names(law_of(cfgs[0].controller)) if own else (*GAIN_FIELDS, "theta_max")
    nominal = tuple({g: float(getattr(cell.gains, g)) for g in names} for cell in cells)
    if own and tuple(opts.gains) == GAIN_FIELDS:  # tune.gains left at its default: the plugin's own
        opts = dataclasses.replace(opts, gains=tuple(names))
    unknown = [g for g in opts.gains if g not in names]
    if unknown:
        raise StudyError(
            f"{study.path}: tune.gains = {list(opts.gains)!r}: {unknown[0]!r} is not a gain of controller "
            f"{cfgs[0].controller.partition('@')[0]!r}; allowed is gains from {list(names)}"
        )
    bounds = gain_bounds(opts, nominal[0])
    space = GainSpace(
        names=tuple(opts.gains),
        low=tuple(bounds[g][0] for g in opts.gains),
        high=tuple(bounds[g][1] for g in opts.gains),
        nominal=tuple(nominal[0][g] for g in opts.gains),
    )
    return TuneProblem(
        study=study,
        cells=cells,
        labels=tuple(study.cell_label(i) for i in range(len(cfgs))),
        values=tuple(study.cell_values()),
        nominal=nominal,
        margins=tuple(cell_margin(cfg, s) for cfg in cfgs),
        space=space,
        objective=opts.objective,
        min_converged=float(opts.min_converged),
        converge_bound=float(s.converge_bound),
        ceiling=_ceiling(opts.objective, study),
        seed=int(s.seed if seed is None else seed),
        vehicles=int(opts.vehicles or s.vehicles),
        prefix="controller_gains." if own else "gains.",
    )


def _gains_batch(pb: TuneProblem, c: int, gains: np.ndarray) -> Any:
    """The candidates' gains (a leading candidate axis) of cell ``c``'s law: its gains type."""
    dtype = jnp.result_type(float)
    n = gains.shape[0]
    cols = {g: np.full(n, v) for g, v in pb.nominal[c].items()}
    for j, g in enumerate(pb.space.names):
        cols[g] = gains[:, j]
    return type(pb.cells[c].gains)(**{g: jnp.asarray(v, dtype) for g, v in cols.items()})


def vehicle_values(res: dict[str, np.ndarray], objective: str, window: float) -> np.ndarray:
    """The per-vehicle values (of the non-diverged vehicles) whose statistic is column
    ``objective``: ultimate errors [m], settling times [s] or switching rates [1/s]."""
    ok = ~np.asarray(res["diverged"], bool)
    if objective.startswith("ultimate_"):
        return np.asarray(res["ult"], float)[ok]
    if objective.startswith("settling_"):
        return settling_times({k: np.asarray(res[k])[ok] for k in ("ult", "last_exceed")}, DEFAULT_THRESHOLDS)
    return np.asarray(res["switches"], float)[ok].sum(axis=1) / window


def objective_quantile(objective: str) -> float | None:
    """The quantile a column is (0.9 for ``ultimate_p90``), None for a mean or a maximum."""
    tail = objective.rsplit("_", 1)[-1]
    return int(tail[1:]) / 100 if tail.startswith("p") and tail[1:].isdigit() else None


def evaluate_gains(
    pb: TuneProblem,
    gains: np.ndarray,
    *,
    seed: int | None = None,
    vehicles: int | None = None,
    pad_to: int = 0,
    keep_values: bool = False,
) -> Evaluation:
    """Score candidate gains (P, D) (the order of ``pb.space.names``) on every cell: vehicles
    ``0 .. vehicles-1`` (default ``pb.vehicles``) drawn from ``seed`` (default ``pb.seed``),
    the same for every candidate (:func:`~hovercraft_jax.mc.run_candidates`).  ``pad_to``:
    run at least this many candidates (repeats of the first, dropped), so a short last
    generation reuses the compiled batch."""
    gains = np.asarray(gains, float)
    n_cand = gains.shape[0]
    if pad_to > n_cand:
        gains = np.concatenate([gains, np.repeat(gains[:1], pad_to - n_cand, axis=0)])
    s = pb.study.settings
    seed = pb.seed if seed is None else int(seed)
    vehicles = pb.vehicles if vehicles is None else int(vehicles)
    window = float(s.duration) - float(s.transient)
    n_cells = len(pb.cells)
    obj = np.full((n_cand, n_cells), np.nan)
    conv = np.zeros((n_cand, n_cells))
    div = np.zeros((n_cand, n_cells))
    values: list[list[np.ndarray]] = [[] for _ in range(n_cand)]
    for c, cell in enumerate(pb.cells):
        res = run_candidates(cell, _gains_batch(pb, c, gains), seed=seed, cell_index=c, vehicles=vehicles)
        for p in range(n_cand):
            r = {k: v[p] for k, v in res.items()}
            row = cell_summary(r, s, pb.margins[c])  # converged_frac: study.converge_bound, as pb's
            obj[p, c] = getattr(row, pb.objective)
            conv[p, c] = float(row.converged_frac)
            div[p, c] = float(np.mean(np.asarray(r["diverged"], bool)))
            if keep_values:
                values[p].append(vehicle_values(r, pb.objective, window))
    worst = np.max(obj, axis=1)  # NaN if any cell's is
    feasible = np.all(conv >= pb.min_converged, axis=1) & np.isfinite(worst)
    shortfall = np.maximum(0.0, pb.min_converged - conv.min(axis=1))
    penalised = np.where(feasible, worst, pb.ceiling * (1.0 + shortfall))
    return Evaluation(
        objective=obj,
        converged=conv,
        diverged=div,
        scores=Scores(objective=worst, feasible=feasible, penalised=penalised),
        values=tuple(tuple(v) for v in values) if keep_values else None,
    )


def with_offset(study: Study, r0: float) -> Study:
    """``study`` with every start drawn uniform in the disk of radius ``r0`` [m] about the
    reference (``init.offset = r0``; the Pareto front's region of attraction)."""
    return dataclasses.replace(study, scenario={**study.scenario, "init.offset": float(r0)})
