"""summary.csv statistics of one cell (hovercraft_jax.mc.summarise_cell) on hand-built per-vehicle
results whose order statistics are known: the 95 % order-statistic intervals of p50/p90 and the
converged fraction with its Clopper–Pearson interval, derived here from the binomial
distribution itself (math.comb), not from the code under test."""

import math

import numpy as np
import pytest
from scipy import stats as sps

from hovercraft_jax.mc import DEFAULT_THRESHOLDS, SUMMARY_COLUMNS, SUMMARY_CONF, summarise_cell
from hovercraft_jax.study.store import fmt_value


def _binom_cdf(k, n, q):
    return sum(math.comb(n, i) * q**i * (1 - q) ** (n - i) for i in range(k + 1)) if k >= 0 else 0.0


def _order_ranks(n, q, conf=0.95):
    """1-based ranks (l, u) of the equal-tailed order-statistic interval: the smallest l with
    P(B <= l) >= (1-conf)/2 and u = 1 + the smallest k with P(B <= k) >= (1+conf)/2, B ~ Bin(n, q)."""
    a = (1 - conf) / 2
    lo = next(k for k in range(n + 1) if _binom_cdf(k, n, q) >= a)
    hi = next(k for k in range(n + 1) if _binom_cdf(k, n, q) >= 1 - a) + 1
    return lo, hi


def _res(ult, diverged):
    n = len(ult)
    return {
        "ult": np.asarray(ult, float),
        "diverged": np.asarray(diverged, bool),
        "last_exceed": np.zeros((n, len(DEFAULT_THRESHOLDS))),
        "switches": np.zeros((n, 2)),
    }


def _summary(res, bound):
    return summarise_cell(
        res, thresholds=DEFAULT_THRESHOLDS, duration=2.0, transient=1.0, d_margin=0.1, converge_bound=bound
    )


def test_new_columns_follow_the_columns_they_refer_to():
    c = list(SUMMARY_COLUMNS)
    assert c[c.index("ultimate_p50") + 1 : c.index("ultimate_p50") + 3] == [
        "ultimate_p50_ci_low",
        "ultimate_p50_ci_high",
    ]
    assert c[c.index("ultimate_p90") + 1 : c.index("ultimate_p90") + 3] == [
        "ultimate_p90_ci_low",
        "ultimate_p90_ci_high",
    ]
    assert c[c.index("diverged_frac") + 1 : c.index("diverged_frac") + 4] == [
        "converged_frac",
        "converged_ci_low",
        "converged_ci_high",
    ]
    assert SUMMARY_CONF == 0.95


def test_intervals_and_converged_fraction_of_a_hand_built_cell():
    # 36 non-diverged vehicles with ult = k/100, k = 1..36 (shuffled), and 4 diverged ones (one with a
    # small ult, which must count neither in the quantiles nor as converged)
    ok = np.random.default_rng(5).permutation(np.arange(1, 37)) / 100
    ult = np.concatenate([ok[:10], [0.01, 1e9], ok[10:], [np.nan, 7.0]])
    div = np.concatenate([np.zeros(10, bool), [True, True], np.zeros(26, bool), [True, True]])
    row = _summary(_res(ult, div), bound=0.2)
    assert row.vehicles == 40 and row.diverged_frac == 4 / 40
    for q, low, high in (
        (0.5, row.ultimate_p50_ci_low, row.ultimate_p50_ci_high),
        (0.9, row.ultimate_p90_ci_low, row.ultimate_p90_ci_high),
    ):
        lo, hi = _order_ranks(36, q)
        assert _binom_cdf(hi - 1, 36, q) - _binom_cdf(lo - 1, 36, q) >= 0.95  # the ranks' own guarantee
        assert (low, high) == (lo / 100, hi / 100)  # order statistic x_(k) = k / 100
    assert (row.ultimate_p50_ci_low, row.ultimate_p50_ci_high) == (0.12, 0.25)  # ranks 12 and 25 of 36
    assert row.ultimate_p50_ci_low <= row.ultimate_p50 <= row.ultimate_p50_ci_high
    assert row.ultimate_p90_ci_low <= row.ultimate_p90 <= row.ultimate_p90_ci_high
    # converged: of all 40 vehicles, not diverged and ult < 0.2 m: k = 1..19
    assert row.converged_frac == 19 / 40
    ci = sps.binomtest(19, 40).proportion_ci(0.95, method="exact")
    assert (row.converged_ci_low, row.converged_ci_high) == pytest.approx((ci.low, ci.high), rel=1e-12)
    # the bound is the study's: a larger one converges more
    assert _summary(_res(ult, div), bound=0.3).converged_frac == 29 / 40


def test_too_few_vehicles_give_nan_ends_and_all_diverged_gives_nan_quantiles():
    row = _summary(_res([0.1, 0.2], [False, False]), bound=0.5)  # n = 2: no 95 % interval of either quantile
    assert all(math.isnan(v) for v in (row.ultimate_p50_ci_low, row.ultimate_p50_ci_high, row.ultimate_p90_ci_high))
    assert row.converged_frac == 1.0 and row.converged_ci_high == 1.0
    assert row.converged_ci_low == pytest.approx(0.025 ** (1 / 2), rel=1e-12)  # x = n closed form
    row = _summary(_res([1e9, np.nan, 3.0], [True, True, True]), bound=0.5)
    assert math.isnan(row.ultimate_p90) and math.isnan(row.ultimate_p90_ci_low) and math.isnan(row.ultimate_p50_ci_high)
    assert row.converged_frac == 0.0 and row.converged_ci_low == 0.0
    assert row.converged_ci_high == pytest.approx(1 - 0.025 ** (1 / 3), rel=1e-12)  # x = 0 closed form


def test_float32_interval_ends_are_float32_samples_and_print_short():
    ult = np.asarray([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9], np.float32)
    row = _summary(_res(ult, np.zeros(9, bool)) | {"ult": ult}, bound=0.45)
    text = dict(zip(SUMMARY_COLUMNS, (fmt_value(v) for v in row.values()), strict=True))
    assert _order_ranks(9, 0.5) == (2, 8)  # x_(2) and x_(8)
    assert (text["ultimate_p50_ci_low"], text["ultimate_p50_ci_high"]) == ("0.2", "0.8")
    assert text["ultimate_p90_ci_high"] == "nan" and row.converged_frac == 4 / 9
