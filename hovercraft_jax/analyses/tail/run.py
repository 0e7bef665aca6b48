"""The ``tail`` command's work: per study cell, ``P(window-max ||e|| > B)`` by subset
simulation over the standard-normal representation of all of a vehicle's random inputs
(:mod:`hovercraft_jax.mc.inputs`), crude Monte Carlo of the cell's own vehicles where it
reaches, the command's run (:func:`run_tail`), typed results and their files (``tail.csv``,
``crude.csv``, ``tail.json``, written through a :class:`~hovercraft_jax.study.run_folder.RunFolder`).

Performance of a vehicle: its Monte Carlo ``ult`` (max ||e|| over ``[transient,
duration)``, :func:`hovercraft_jax.mc.update_metrics`), or the cell's ``cap`` if it
diverged (so a diverged vehicle exceeds every threshold ``B < cap``).  One subset run per
cell answers all thresholds (it stops once ``p0 N`` samples exceed the largest); each cell
gets ``K`` independent runs (keys ``fold_in(analysis_key(seed, "tail", cell), r)``) whose
spread gives the reported cov and interval: the closed loop is chaotic in its inputs (a
small move of the noise re-draws the error's peak), the chains of one run then share
ancestors across levels, and the Au–Beck cov of one run under-states its spread.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from functools import cache, partial
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ...core.keys import analysis_key
from ...mc import Cell, input_dim, inputs_from_normal, run_cell, run_inputs
from ...mc.stats import clopper_pearson_lower, clopper_pearson_upper
from ...study.build import build_cell
from ...study.parse import Study
from ...study.run_folder import RunFolder, RunFolderError, load_run
from .coverage import Coverage, gaussian_coverage
from .subset import SubsetOptions, TailEstimate, replicate_estimate, subset_simulation, tail_estimate

__all__ = [
    "TAIL_MODELS",
    "CrudeEstimate",
    "TailResult",
    "cell_performance",
    "crude_tail",
    "tail_cell",
    "crude_needed",
    "TailPlan",
    "TailProgress",
    "TailRun",
    "run_tail",
    "TAIL_OUTPUTS",
    "TAIL_COLUMNS",
    "CRUDE_COLUMNS",
    "tail_tables",
    "tail_document",
    "save_tail",
    "read_tail_rows",
]

#: disturbance models whose every random input is in :class:`~hovercraft_jax.mc.VehicleInputs`
#: (``piecewise`` draws its pieces from a key during the run)
TAIL_MODELS = ("none", "constant", "sinusoid")
TAIL_COLUMNS = ("threshold", "p_hat", "ci_low", "ci_high", "cov", "simulations", "levels")
CRUDE_COLUMNS = ("threshold", "vehicles", "exceed", "p_crude", "ci_low", "ci_high")


def _performance(cell: Cell, z: jax.Array, level: Any, *, n_samples: int) -> tuple[jax.Array, jax.Array]:
    out = run_inputs(cell, inputs_from_normal(z, n_samples), n_samples=n_samples, level=level)
    g = jnp.where(out["diverged"], jnp.asarray(cell.cap, out["ult"].dtype), out["ult"])
    return g, out["first_exceed"]


def _refresh(cell: Cell, z: jax.Array, cut: jax.Array, xi: jax.Array, *, n_samples: int) -> jax.Array:
    sample = jnp.arange(z.shape[1]) // 6  # the noise sample of each coordinate (>= n_samples: not noise)
    cut = cut.astype(sample.dtype)[:, None]
    fresh = (sample[None, :] > cut) & (sample[None, :] < n_samples)
    return jnp.where(fresh, xi, z)


@cache
def cell_performance(n_samples: int) -> tuple[Callable[..., Any], Callable[..., Any]]:
    """The performance ``g(cell, z, level) -> (g, first)`` of standard-normal vectors ``z``
    (n, ``input_dim(n_samples)``): g [m] (module docstring) and the first sample index of the
    window with ||e|| above ``level`` (-1: none); and the causal refresh move
    ``refresh(cell, z, cut, xi)``: the noise of every sample after ``cut`` redrawn from
    ``xi``, the rest kept (``cut = -1``: all the noise).  The closed loop is causal (the
    error at sample ``k`` depends on the inputs before ``k`` only), so with the vehicle's
    own first crossing as the cut it still exceeds ``level`` there and its first crossing
    is unchanged: the move keeps the conditional law ``N(0, I) | g > level`` (a Gibbs step
    on the noise after the first crossing), whatever the chaos of the loop makes of small
    pCN moves; with a random cut it is a block proposal from the prior, accepted iff the
    vehicle still exceeds (it moves the noise before the crossing).  One object per ``n_samples``,
    so each compiles once."""
    return partial(_performance, n_samples=n_samples), partial(_refresh, n_samples=n_samples)


@dataclass(frozen=True)
class CrudeEstimate:
    """Crude Monte Carlo of ``P(g > threshold)``: ``exceed`` of ``vehicles`` vehicles,
    ``p_crude = exceed / vehicles`` and its two-sided Clopper–Pearson interval at ``conf``."""

    threshold: float
    vehicles: int
    exceed: int
    p_crude: float
    ci_low: float
    ci_high: float


def crude_tail(
    cell: Cell, *, seed: int, cell_index: int, vehicles: int, chunk: int, thresholds: Sequence[float], conf: float
) -> tuple[CrudeEstimate, ...]:
    """Crude Monte Carlo with the cell's own vehicles ``0 .. vehicles - 1`` (the study's keys)."""
    res = run_cell(cell, seed=seed, cell_index=cell_index, vehicles=vehicles, chunk=chunk)
    g = np.where(np.asarray(res["diverged"], bool), float(cell.cap), np.asarray(res["ult"], float))
    side = 0.5 + conf / 2
    out = []
    for b in thresholds:
        x = int(np.count_nonzero(g > b))
        out.append(
            CrudeEstimate(
                threshold=float(b),
                vehicles=int(vehicles),
                exceed=x,
                p_crude=x / vehicles,
                ci_low=clopper_pearson_lower(x, vehicles, conf=side),
                ci_high=clopper_pearson_upper(x, vehicles, conf=side),
            )
        )
    return tuple(out)


@dataclass(frozen=True)
class TailResult:
    """One cell: ``values`` (swept name -> value), ``label``; ``estimates`` per threshold
    (the replicates combined, :func:`~hovercraft_jax.analyses.tail.subset.replicate_estimate`);
    ``runs``: per replicate, its estimates per threshold; ``crude`` per threshold (empty:
    none run); per replicate its intermediate ``thresholds`` b_j [m], ``betas``,
    ``acceptance``; ``simulations`` (all replicates, all levels), ``dim`` (of z), ``wall_s``
    [s] of the subset runs and ``crude_wall_s`` of the crude one."""

    cell: int
    values: dict[str, Any]
    label: str
    estimates: tuple[TailEstimate, ...]
    runs: tuple[tuple[TailEstimate, ...], ...]
    crude: tuple[CrudeEstimate, ...]
    thresholds: tuple[tuple[float, ...], ...]
    betas: tuple[tuple[float, ...], ...]
    acceptance: tuple[tuple[float, ...], ...]
    simulations: int
    dim: int
    wall_s: float
    crude_wall_s: float


def tail_cell(
    study: Study,
    i: int,
    thresholds: Sequence[float],
    *,
    options: SubsetOptions,
    replicates: int = 4,
    crude_vehicles: int = 0,
    progress: Callable[[int, int, float, float, float], None] | None = None,
) -> TailResult:
    """Cell ``i`` of ``study``: ``replicates`` independent subset runs (run ``r`` keyed
    ``fold_in(analysis_key(seed, "tail", i), r)``) at ``thresholds`` [m], combined; and
    (``crude_vehicles`` > 0) crude Monte Carlo of that many of the cell's vehicles.
    ``progress(replicate, level, b_j, beta, acceptance)`` after each level."""
    s = study.settings
    cfg = study.cells()[i]
    cell = build_cell(cfg, s)
    n_samples = cell.run.n_samples()
    dim = input_dim(n_samples)
    t0 = time.perf_counter()
    perf, refresh = cell_performance(n_samples)
    runs = []
    for r in range(replicates):
        runs.append(
            subset_simulation(
                perf,
                cell,
                jax.random.fold_in(analysis_key(s.seed, "tail", i), r),
                dim=dim,
                target=max(thresholds),
                options=options,
                refresh=refresh,
                cuts=n_samples,
                progress=None if progress is None else partial(progress, r),
            )
        )
    wall = time.perf_counter() - t0
    crude: tuple[CrudeEstimate, ...] = ()
    t1 = time.perf_counter()
    if crude_vehicles:
        crude = crude_tail(
            cell,
            seed=s.seed,
            cell_index=i,
            vehicles=crude_vehicles,
            chunk=s.chunk,
            thresholds=thresholds,
            conf=options.conf,
        )
    per_run = tuple(tuple(tail_estimate(run, b) for b in thresholds) for run in runs)
    return TailResult(
        cell=i,
        values=study.cell_values()[i],
        label=study.cell_label(i),
        estimates=tuple(replicate_estimate([pr[t] for pr in per_run], options.conf) for t in range(len(thresholds))),
        runs=per_run,
        crude=crude,
        thresholds=tuple(run.thresholds for run in runs),
        betas=tuple(run.betas for run in runs),
        acceptance=tuple(run.acceptance for run in runs),
        simulations=sum(run.simulations for run in runs),
        dim=dim,
        wall_s=wall,
        crude_wall_s=time.perf_counter() - t1,
    )


def crude_needed(p: float, cov: float) -> float:
    """Vehicles crude Monte Carlo needs for coefficient of variation ``cov`` at ``p``:
    ``(1 - p) / (p cov^2)`` (inf where p = 0 or cov is not finite)."""
    if p <= 0 or not math.isfinite(cov) or cov <= 0:
        return math.inf
    return (1 - p) / (p * cov * cov)


# ----------------------------------------------------------------------------- the command's run and its files


@dataclass(frozen=True)
class TailPlan:
    """What a ``tail`` run computes: the ``study``'s ``cells`` at ``thresholds`` [m] (increasing),
    ``replicates`` subset runs per cell with ``options``, ``crude_vehicles`` vehicles of crude Monte
    Carlo per cell (0: none) and ``coverage_reps`` repetitions of the closed-form coverage check (0:
    none)."""

    study: Study
    cells: tuple[int, ...]
    thresholds: tuple[float, ...]
    options: SubsetOptions
    replicates: int
    crude_vehicles: int
    coverage_reps: int

    def fields(self) -> dict[str, Any]:
        """The run's own fields of ``meta.json``: the study file, seed, options and counts."""
        return {
            "study": self.study.path,
            "seed": self.study.settings.seed,
            "options": self.options,
            "replicates": self.replicates,
            "crude_vehicles": self.crude_vehicles,
            "coverage_reps": self.coverage_reps,
            "thresholds": list(self.thresholds),
            "cells": list(self.cells),
        }


@dataclass(frozen=True)
class TailProgress:
    """Callbacks of a run (each optional): ``level(k, replicate, j, b_j, beta, acceptance)`` after
    each level of the ``k``-th cell of the plan; ``cell(k, result)`` after that cell;
    ``coverage(done, reps)`` during the coverage check."""

    level: Callable[[int, int, int, float, float, float], None] | None = None
    cell: Callable[[int, TailResult], None] | None = None
    coverage: Callable[[int, int], None] | None = None


@dataclass(frozen=True)
class TailRun:
    """A finished ``tail`` run: its ``plan``, one :class:`TailResult` per cell, the coverage check
    (None: not run) and its wall time ``coverage_wall_s`` [s], and ``wall_s`` [s] of the whole run."""

    plan: TailPlan
    results: tuple[TailResult, ...]
    coverage: Coverage | None
    coverage_wall_s: float
    wall_s: float


def run_tail(plan: TailPlan, progress: TailProgress | None = None) -> TailRun:
    """Run ``plan``: :func:`tail_cell` for each of its cells, then the coverage check
    (:func:`~.coverage.gaussian_coverage` at the plan's options, seed and replicates)."""
    progress = progress or TailProgress()
    t0 = time.perf_counter()
    results = []
    for k, i in enumerate(plan.cells):
        level = None if progress.level is None else partial(progress.level, k)
        r = tail_cell(
            plan.study,
            i,
            plan.thresholds,
            options=plan.options,
            replicates=plan.replicates,
            crude_vehicles=plan.crude_vehicles,
            progress=level,
        )
        results.append(r)
        if progress.cell is not None:
            progress.cell(k, r)
    coverage, t1 = None, time.perf_counter()
    if plan.coverage_reps:
        coverage = gaussian_coverage(
            reps=plan.coverage_reps,
            options=plan.options,
            seed=plan.study.settings.seed,
            replicates=plan.replicates,
            progress=progress.coverage,
        )
    t2 = time.perf_counter()
    return TailRun(plan=plan, results=tuple(results), coverage=coverage, coverage_wall_s=t2 - t1, wall_s=t2 - t0)


#: the files a ``tail`` run writes besides ``study.toml`` and ``meta.json`` (``crude.csv`` only
#: with crude Monte Carlo, ``tail.png`` only with figures)
TAIL_OUTPUTS = ("tail.csv", "crude.csv", "tail.json", "tail.png")


def tail_tables(results: Sequence[TailResult]) -> dict[str, list[dict[str, Any]]]:
    """The rows of ``tail.csv`` (the swept values, then :data:`TAIL_COLUMNS`, per cell and
    threshold) and, where crude Monte Carlo ran, of ``crude.csv`` (the swept values, then
    :data:`CRUDE_COLUMNS`)."""
    tail = [{**r.values, **{k: getattr(e, k) for k in TAIL_COLUMNS}} for r in results for e in r.estimates]
    out = {"tail.csv": tail}
    crude = [{**r.values, **{k: getattr(c, k) for k in CRUDE_COLUMNS}} for r in results for c in r.crude]
    if crude:
        out["crude.csv"] = crude
    return out


def tail_document(run: TailRun) -> dict[str, Any]:
    """The content of ``tail.json``: the study file, seed, options, replicates, crude vehicles,
    thresholds [m], the run's ``wall_s`` [s], the coverage check (with its ``wall_s``; None: not
    run) and every cell's :class:`TailResult`.  The provenance is in ``meta.json``."""
    plan = run.plan
    coverage = None if run.coverage is None else {**asdict(run.coverage), "wall_s": run.coverage_wall_s}
    return {
        "study": plan.study.path,
        "seed": plan.study.settings.seed,
        "options": plan.options,
        "replicates": plan.replicates,
        "crude_vehicles": plan.crude_vehicles,
        "thresholds": list(plan.thresholds),
        "wall_s": run.wall_s,
        "coverage": coverage,
        "cells": list(run.results),
    }


def save_tail(folder: RunFolder, run: TailRun) -> list[Path]:
    """Write ``tail.csv``, ``crude.csv`` (where crude Monte Carlo ran) and ``tail.json`` of ``run``
    into the open ``folder``; returns their paths."""
    paths = [folder.write_table(name, rows) for name, rows in tail_tables(run.results).items()]
    paths.append(folder.write_json("tail.json", tail_document(run)))
    return paths


def read_tail_rows(out: str | Path) -> list[dict[str, str]]:
    """The rows of ``out/tail.csv`` as this module writes them (column -> text); a folder that is
    no tail run folder, or a missing or unreadable file, raises ``ValueError`` in one line."""
    run = load_run(out)
    if run.kind != "tail":
        raise RunFolderError(f"{out}: a {run.kind} run folder; allowed is the --out folder of hovercraft-mc tail")
    return run.table("tail.csv")
