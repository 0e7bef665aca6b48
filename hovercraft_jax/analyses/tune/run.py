"""The ``tune`` command's work: the search, its validation on fresh draws, the Pareto front
over start offsets (Remark 7), and the rows and text of their files (``candidates.csv``,
``validation.csv``, ``pareto.csv``, ``tuned.toml``; written by :mod:`.output`)."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...study.parse import Study, to_toml
from .options import TuneOptions
from .problem import TuneProblem, evaluate_gains, make_tune_problem, with_offset
from .search import Scores, SearchResult, TuneGeneration, cmaes, round_gains
from .validate import Validation, validate, validation_seed

__all__ = [
    "TuneResult",
    "ParetoPoint",
    "tune",
    "tune_work",
    "pareto_front",
    "candidate_rows",
    "validation_rows",
    "pareto_rows",
    "tuned_toml",
]


@dataclass(frozen=True)
class TuneResult:
    """One tuning: the problem, the search (every candidate's cube point and scores), every
    candidate's gains (N, D) with per-cell ``objective`` and ``converged`` (N, C), the tuned
    gains (D,) (the search's best, rounded to 4 significant digits), the validation of the
    default against the tuned gains on fresh draws and the wall time [s]."""

    problem: TuneProblem
    search: SearchResult
    gains: np.ndarray
    objective: np.ndarray
    converged: np.ndarray
    tuned: np.ndarray
    validation: Validation
    wall_s: float

    @property
    def evaluations(self) -> int:
        """Candidates scored by the search (each on every cell)."""
        return int(self.gains.shape[0])

    @property
    def default(self) -> np.ndarray:
        """The study's nominal gains (D,)."""
        return np.asarray(self.problem.space.nominal, float)


def tune_work(study: Study, opts: TuneOptions, *, pareto: bool = False) -> tuple[int, int]:
    """(vehicle-samples, compilations) of a tuning run (of the whole front with ``pareto``): every
    generation scores a full population (the last one padded) in every cell with the search's
    vehicles, and the validation runs one padded batch on ``validation_vehicles`` per cell."""
    dim = len(opts.gains)
    population = opts.population or 4 + int(3 * np.log(dim))
    candidates = -(-int(opts.budget) // population) * population
    n_search = int(opts.vehicles or study.settings.vehicles)
    samples = sum(int(round(float(study.settings.duration) / float(c.run.Ts))) for c in study.cells())
    work = candidates * n_search * samples + population * int(opts.validation_vehicles) * samples
    runs = len(opts.pareto_r0) if pareto else 1
    return work * runs, 2


def tune(
    study: Study,
    opts: TuneOptions,
    *,
    progress: Callable[[TuneGeneration], None] | None = None,
    inject: Sequence[np.ndarray] = (),
) -> TuneResult:
    """Tune the gains of ``study`` (draws from its seed, common to every candidate), then
    validate default vs tuned on ``opts.validation_vehicles`` fresh vehicles per cell (seed
    :func:`~.validate.validation_seed` of the study's).  ``inject``: extra gain sets (D,)
    scored in the first generation besides the nominal gains."""
    t0 = time.perf_counter()
    pb = make_tune_problem(study, opts)
    space = pb.space
    per_cell: list[tuple[np.ndarray, np.ndarray]] = []
    # pycma's default population, known before the first batch so that a short one is padded to it
    population = opts.population or 4 + int(3 * np.log(space.dim))

    def score(x: np.ndarray) -> Scores:
        ev = evaluate_gains(pb, space.decode(x), pad_to=population)
        per_cell.append((ev.objective, ev.converged))
        return ev.scores

    x0 = space.x0()
    res = cmaes(
        score,
        space.dim,
        x0=x0,
        budget=int(opts.budget),
        population=population,
        sigma0=float(opts.sigma0),
        seed=int(opts.search_seed),
        inject=[x0, *[space.encode(np.asarray(g, float)[None])[0] for g in inject]],
        progress=progress,
    )
    gains = space.decode(res.x)
    tuned = round_gains(gains[res.best])
    default = np.asarray(space.nominal, float)
    n_val = int(opts.validation_vehicles)
    val = validate(pb, default, tuned, seed=validation_seed(pb.seed), vehicles=n_val, pad_to=population)
    return TuneResult(
        problem=pb,
        search=res,
        gains=gains,
        objective=np.concatenate([o for o, _ in per_cell]),
        converged=np.concatenate([c for _, c in per_cell]),
        tuned=tuned,
        validation=val,
        wall_s=time.perf_counter() - t0,
    )


@dataclass(frozen=True)
class ParetoPoint:
    """One point of the front: start-disk radius ``r0`` [m] and the tuning there."""

    r0: float
    result: TuneResult


def pareto_front(
    study: Study,
    opts: TuneOptions,
    *,
    progress: Callable[[float, TuneGeneration], None] | None = None,
) -> list[ParetoPoint]:
    """For each ``r0`` of ``opts.pareto_r0`` (increasing): the smallest objective the search
    reaches with every start drawn uniform in the disk of radius ``r0`` and at least
    ``min_converged`` converged, validated on fresh draws (each a :func:`tune` with budget
    ``opts.budget``; the best gains of the previous ``r0`` are scored in its first generation)."""
    points: list[ParetoPoint] = []
    for r0 in opts.pareto_r0:
        prev = [points[-1].result.tuned] if points else []
        cb = (lambda g, r0=r0: progress(r0, g)) if progress is not None else None
        points.append(ParetoPoint(r0=float(r0), result=tune(with_offset(study, r0), opts, progress=cb, inject=prev)))
    return points


def _gain_cols(names: Sequence[str], g: np.ndarray, prefix: str = "gains.") -> dict[str, float]:
    return {f"{prefix}{n}": float(v) for n, v in zip(names, g, strict=True)}


def candidate_rows(result: TuneResult, extra: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """The rows of ``candidates.csv``: per candidate its generation, gains, the objective and
    converged fraction per cell, the worst cell's objective, the smallest converged fraction,
    feasibility and the penalised score the search minimised."""
    s, names = result.search, result.problem.space.names
    rows = []
    for i in range(result.evaluations):
        row: dict[str, Any] = dict(extra or {})
        row.update({"candidate": i, "generation": int(s.generation[i])})
        row.update(_gain_cols(names, result.gains[i], result.problem.prefix))
        row.update({f"objective_cell{c}": float(v) for c, v in enumerate(result.objective[i])})
        row.update({f"converged_cell{c}": float(v) for c, v in enumerate(result.converged[i])})
        row.update(
            {
                "objective_worst": float(s.scores.objective[i]),
                "converged_min": float(result.converged[i].min()),
                "feasible": bool(s.scores.feasible[i]),
                "penalised": float(s.scores.penalised[i]),
                "best": i == s.best,
            }
        )
        rows.append(row)
    return rows


def validation_rows(result: TuneResult) -> list[dict[str, Any]]:
    """The rows of ``validation.csv``: per gain set (default, tuned) and cell the swept values,
    the gains, the objective on fresh draws with its 95 % CI, the converged fraction with its
    95 % lower bound, the diverged fraction, feasibility and the draws' seed."""
    v = result.validation
    rows = []
    for r in v.rows:
        rows.append(
            {
                "gains": r.which,
                "cell": r.cell,
                **r.values,
                **{f"{result.problem.prefix}{g}": x for g, x in v.gains[r.which].items()},
                "vehicles": r.vehicles,
                "objective": v.objective,
                "value": r.objective,
                "ci_low": r.ci_low,
                "ci_high": r.ci_high,
                "converged": r.converged,
                "converged_low": r.converged_low,
                "diverged": r.diverged,
                "feasible": r.feasible,
                "seed": v.seed,
            }
        )
    return rows


def pareto_rows(points: Sequence[ParetoPoint]) -> list[dict[str, Any]]:
    """The rows of ``pareto.csv``: per start radius r0 the search's best (on its draws), then
    on fresh draws the tuned and the default gains' worst-cell objective with CI and smallest
    converged fraction (feasible: the constraint holds in every cell), and the tuned gains."""
    rows = []
    for p in points:
        r, v = p.result, p.result.validation
        s = r.search
        row: dict[str, Any] = {
            "r0": p.r0,
            "search_best": float(s.scores.objective[s.best]),
            "search_feasible": bool(s.scores.feasible[s.best]),
            "evaluations": r.evaluations,
        }
        for which in ("tuned", "default"):
            w = v.worst(which)
            row.update(
                {
                    f"{which}_value": w.objective,
                    f"{which}_ci_low": w.ci_low,
                    f"{which}_ci_high": w.ci_high,
                    f"{which}_converged_min": min(c.converged for c in v.of(which)),
                    f"{which}_feasible": v.feasible(which),
                }
            )
        row.update(_gain_cols(r.problem.space.names, r.tuned))
        rows.append(row)
    return rows


def tuned_toml(study: Study, result: TuneResult) -> str:
    """The study (resolved) with the tuned gains in ``[scenario]`` and no ``[tune]`` table:
    ``hovercraft-mc sweep tuned.toml`` runs it as it is."""
    scenario = dict(study.scenario)
    names, prefix = result.problem.space.names, result.problem.prefix
    scenario.update({f"{prefix}{g}": float(v) for g, v in zip(names, result.tuned, strict=True)})
    text = to_toml(dataclasses.replace(study, scenario=scenario, analysis_tables=()))
    head = (
        f"# {study.path} with gains tuned by hovercraft-mc tune (objective {result.problem.objective}, "
        f"validated: see validation.csv)"
    )
    return head + "\n" + text.split("\n", 1)[1]
