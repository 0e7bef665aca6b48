"""The subset-simulation interval's coverage, measured on a closed-form tail.

The case: ``g(z) = a . z`` with ``|a| = 1`` in ``dim`` dimensions (``a`` uniform over the
coordinates), ``z ~ N(0, I)``, so ``P(g > c) = 1 - Phi(c)`` exactly; ``c`` is chosen so
that this is ``p``.  :func:`gaussian_coverage` repeats the whole procedure ``reps`` times
with independent keys and counts how often the interval holds the true ``p``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from scipy import stats as sps

from .subset import SubsetOptions, lognormal_interval, replicate_estimate, subset_simulation, tail_estimate

__all__ = ["Coverage", "linear_performance", "gaussian_coverage"]


@dataclass(frozen=True)
class Coverage:
    """reps repetitions at true probability p: ``covered`` of them had p in their interval
    (``coverage = covered / reps``, nominal ``conf``), ``covered_independent`` in the
    interval built on the uncorrelated-levels cov instead; mean_p_hat and empirical_cov:
    the mean and relative standard deviation of the estimates; mean_cov, mean_cov_bound:
    the means of their own cov and cov_bound; simulations: per repetition (the most
    used); n, dim; replicates: K, and ``covered_replicates`` of the ``groups = reps // K``
    groups of K consecutive repetitions had p in their combined interval
    (:func:`~hovercraft_jax.analyses.tail.subset.replicate_estimate`)."""

    p: float
    conf: float
    reps: int
    covered: int
    coverage: float
    covered_independent: int
    coverage_independent: float
    mean_p_hat: float
    empirical_cov: float
    mean_cov: float
    mean_cov_bound: float
    simulations: int
    n: int
    dim: int
    replicates: int = 0
    groups: int = 0
    covered_replicates: int = 0
    coverage_replicates: float = math.nan


def linear_performance(a: Any, z: jax.Array, level: Any = None) -> tuple[jax.Array, None]:
    """``g(z) = z . a`` for a batch ``z`` (chains, dim) (no auxiliary output; ``level`` unused)."""
    return z @ a, None


def gaussian_coverage(
    *,
    reps: int,
    p: float = 1e-6,
    dim: int = 50,
    options: SubsetOptions | None = None,
    seed: int = 0,
    replicates: int = 4,
    progress: Callable[[int, int], None] | None = None,
) -> Coverage:
    """Coverage of :func:`~hovercraft_jax.analyses.tail.subset.tail_estimate`'s interval on
    the linear Gaussian case (module docstring); repetition ``r`` uses
    ``fold_in(key(seed), r)``.  ``progress(done, reps)`` every 10 repetitions."""
    options = options or SubsetOptions()
    dtype = jnp.result_type(float)
    a = jnp.full((dim,), 1.0 / math.sqrt(dim), dtype)
    c = float(sps.norm.isf(p))
    est = []
    for r in range(reps):
        run = subset_simulation(
            linear_performance, a, jax.random.fold_in(jax.random.key(seed), r), dim=dim, target=c, options=options
        )
        est.append(tail_estimate(run, c))
        if progress is not None and (r + 1) % 10 == 0:
            progress(r + 1, reps)
    p_hat = np.asarray([e.p_hat for e in est])
    covered = sum(1 for e in est if e.ci_low <= p <= e.ci_high)
    indep = [lognormal_interval(e.p_hat, e.cov, options.conf) for e in est]
    covered_ind = sum(1 for lo, hi in indep if lo <= p <= hi)
    groups = reps // replicates if replicates >= 2 else 0
    combined = [replicate_estimate(est[g * replicates : (g + 1) * replicates], options.conf) for g in range(groups)]
    covered_rep = sum(1 for e in combined if e.ci_low <= p <= e.ci_high)
    return Coverage(
        p=p,
        conf=options.conf,
        reps=reps,
        covered=covered,
        coverage=covered / reps,
        covered_independent=covered_ind,
        coverage_independent=covered_ind / reps,
        mean_p_hat=float(p_hat.mean()),
        empirical_cov=float(p_hat.std(ddof=1) / p) if reps > 1 else math.nan,
        mean_cov=float(np.mean([e.cov for e in est])),
        mean_cov_bound=float(np.mean([e.cov_bound for e in est])),
        simulations=max(e.simulations for e in est),
        n=options.n,
        dim=dim,
        replicates=replicates,
        groups=groups,
        covered_replicates=covered_rep,
        coverage_replicates=covered_rep / groups if groups else math.nan,
    )
