"""What a ``tail`` run costs, each kind of work priced by a probe of its own.

The kinds: a *subset-simulation level* (one call of the chains, ``N`` performance evaluations of
the cell's closed loop over its whole horizon; timed on the first cell: replicate 0's levels 0
and 1, the first call compiles), the crude Monte Carlo of the cell's own vehicles (sweep chunks,
:func:`~hovercraft_jax.study.run_cost.probe`) and a repetition of the coverage check (two
repetitions, twice: the first compiles).

Levels per run (the run stops once ``p0 N`` samples exceed the largest threshold, or at
``max_levels``): a run needs ``max(1, ceil(log P / log p0))`` levels for ``P = P(g > target)``.
``P`` comes from the probe's run: where level 1 has samples above the target, ``p0`` x their
fraction; else the exponential tail ``S(g) = exp(alpha + beta g)`` least-squares fitted to the
upper half of level 1's samples (their empirical exceedance fractions, on a log scale) and
extrapolated to the target, times ``p0``.  The first cell's count is taken for every cell.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import jax
import numpy as np

from ...core.keys import analysis_key
from ...mc import input_dim
from ...study.build import build_cell
from ...study.parse import Study
from ...study.run_cost import time_calls
from .coverage import gaussian_coverage
from .run import cell_performance
from .subset import SubsetOptions, SubsetRun, subset_simulation

__all__ = ["TailProbe", "probe_tail", "predicted_levels"]


@dataclass(frozen=True)
class TailProbe:
    """The measured costs of a tail run: ``level_s`` [s] one level (steady), ``compile_s`` [s]
    the chains' compilation, ``levels`` the predicted levels per run (:func:`predicted_levels`,
    of cell ``cell``), ``p_target`` the probability it comes from, ``coverage_s`` [s] one
    coverage repetition (steady; NaN: not probed) and ``coverage_compile_s`` [s]."""

    cell: int
    level_s: float
    compile_s: float
    levels: int
    p_target: float
    coverage_s: float = math.nan
    coverage_compile_s: float = 0.0


def predicted_levels(run: SubsetRun, target: float) -> tuple[int, float]:
    """(levels per run, the estimated ``P(g > target)``) from a run of levels 0 and 1 (module
    docstring); a run that stopped at level 0 needs one level."""
    o = run.options
    g0 = np.asarray(run.g[0]).reshape(-1)
    if run.levels == 1:
        return 1, float(np.mean(g0 > target))
    g1 = np.sort(np.asarray(run.g[1]).reshape(-1))[::-1]
    frac = float(np.mean(g1 > target))
    if frac > 0:
        p = o.p0 * frac
    else:
        k = max(len(g1) // 2, 2)
        x = g1[:k]
        y = np.log(np.arange(1, k + 1) / len(g1))  # the fraction of level 1 at or above each
        beta, alpha = np.polyfit(x, y, 1) if np.ptp(x) > 0 else (0.0, 0.0)
        p = o.p0 * math.exp(min(alpha + beta * target, 0.0)) if beta < 0 else 0.0
    if p <= 0:
        return o.max_levels, p
    return int(min(max(1, math.ceil(math.log(p) / math.log(o.p0) - 1e-9)), o.max_levels)), p


def probe_tail(
    study: Study,
    i: int,
    thresholds: Sequence[float],
    *,
    options: SubsetOptions,
    coverage: bool,
    replicates: int,
) -> TailProbe:
    """Time cell ``i``'s subset-simulation levels (replicate 0, levels 0 and 1) and, with
    ``coverage``, the coverage check's repetitions (module docstring)."""
    s = study.settings
    cell = build_cell(study.cells()[i], s)
    n_samples = cell.run.n_samples()
    perf, refresh = cell_performance(n_samples)
    stamps: list[float] = []
    t0 = time.perf_counter()
    run = subset_simulation(
        perf,
        cell,
        jax.random.fold_in(analysis_key(s.seed, "tail", i), 0),
        dim=input_dim(n_samples),
        target=max(thresholds),
        options=SubsetOptions(n=options.n, p0=options.p0, max_levels=2, beta0=options.beta0, conf=options.conf),
        refresh=refresh,
        cuts=n_samples,
        progress=lambda *_: stamps.append(time.perf_counter()),
    )
    first = stamps[0] - t0
    if len(stamps) > 1:
        level_s = stamps[1] - stamps[0]
    else:  # stopped at level 0: time level 0 again, compiled
        _, level_s = time_calls(
            lambda: subset_simulation(
                perf,
                cell,
                jax.random.fold_in(analysis_key(s.seed, "tail", i), 1),
                dim=input_dim(n_samples),
                target=max(thresholds),
                options=SubsetOptions(n=options.n, p0=options.p0, max_levels=1, beta0=options.beta0),
                refresh=refresh,
                cuts=n_samples,
            ).g[0],
            most=1,
        )
    levels, p = predicted_levels(run, max(thresholds))
    probe = TailProbe(i, level_s, max(first - level_s, 0.0), levels, p)
    if not coverage:
        return probe
    reps = 2

    def check() -> float:
        return gaussian_coverage(reps=reps, options=options, seed=s.seed, replicates=min(replicates, reps)).coverage

    first_c, steady_c = time_calls(check)
    return TailProbe(i, level_s, probe.compile_s, levels, p, steady_c / reps, max(first_c - steady_c, 0.0))
