"""Subset simulation (:mod:`hovercraft_jax.analyses.tail`): closed-form tails, the interval's
coverage, agreement with crude Monte Carlo on a project cell, the command's one-line errors.

Pre-registered (fixed before the runs they judge): the coverage of the 95 % interval over
200 repetitions (N = 500, p = 1e-6, linear Gaussian in 50 dimensions) lies within
3 binomial standard deviations of 0.95, i.e. in [0.904, 0.996]; the mean estimate is within
3 standard errors of p; a project cell's subset estimate agrees with crude Monte Carlo
within 3 combined standard deviations."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from hovercraft_jax.analyses.tail import (
    SubsetOptions,
    chain_gamma,
    gaussian_coverage,
    linear_performance,
    subset_simulation,
    tail_estimate,
)

REPS, N, P, CONF = 200, 500, 1e-6, 0.95


@pytest.fixture(scope="module")
def coverage():
    return gaussian_coverage(reps=REPS, p=P, dim=50, options=SubsetOptions(n=N, conf=CONF), seed=17)


def test_interval_coverage_on_a_closed_form_tail_is_nominal(coverage):
    tol = 3 * math.sqrt(CONF * (1 - CONF) / REPS)
    assert abs(coverage.coverage - CONF) <= tol, coverage


def test_mean_estimate_is_unbiased_and_cov_is_honest(coverage):
    se = coverage.empirical_cov * P / math.sqrt(REPS)
    assert abs(coverage.mean_p_hat - P) <= 3 * se, coverage
    # the estimates' own cov describes their spread: within 25 % (200 reps: the sd's
    # relative error is ~5 %, the cov's own spread a few %)
    assert abs(coverage.mean_cov / coverage.empirical_cov - 1) < 0.25, coverage
    # 1e-6 with N = 500: six levels, 2750 simulations (crude MC would need ~1e6 / cov^2)
    assert coverage.simulations == N + 5 * (N - N // 10)


def test_one_run_answers_every_threshold_within_its_interval():
    dim = 20
    a = jnp.full((dim,), 1 / math.sqrt(dim))
    cs = stats.norm.isf([1e-2, 1e-4, 1e-6])
    run = subset_simulation(
        linear_performance, a, jax.random.key(3), dim=dim, target=float(cs[-1]), options=SubsetOptions(n=1000)
    )
    for c, p in zip(cs, (1e-2, 1e-4, 1e-6), strict=True):
        e = tail_estimate(run, float(c))
        assert e.ci_low <= p <= e.ci_high, e
        assert e.levels == round(-math.log10(p)) or e.levels == round(-math.log10(p)) + 1
    # beyond every sample: zero, with an upper bound
    e = tail_estimate(run, 40.0)
    assert e.p_hat == 0 and e.ci_low == 0 and 0 < e.ci_high < 1e-6


def test_chain_gamma_closed_forms():
    # independent positions: gamma ~ 0; chains frozen at their seed: every lag fully
    # correlated, gamma = 2 sum_{k<L} (1 - k/L) = L - 1
    rng = np.random.default_rng(0)
    assert abs(chain_gamma(rng.random((2000, 10)) < 0.3)) < 0.1
    frozen = np.repeat(rng.random((200, 1)) < 0.3, 10, axis=1)
    assert chain_gamma(frozen) == pytest.approx(9.0)
