"""Statistics of the Theorem 6 checker against known values (hovercraft_jax.mc.stats)."""

import math

import numpy as np
import pytest
from scipy import stats as sps

from hovercraft_jax.mc.stats import (
    ZeroFailureCertificate,
    bootstrap_quantile_ci,
    clopper_pearson_interval,
    clopper_pearson_lower,
    clopper_pearson_upper,
    isotonic_fit,
    quantile_order_ci,
    rng_from_seed,
    runs_to_certify,
    spearman,
    zero_failure_certificate,
)


@pytest.mark.parametrize("n", [1, 10, 100, 4603, 33000])
def test_clopper_pearson_zero_failures_closed_form(n):
    assert clopper_pearson_upper(0, n, 0.99) == pytest.approx(1 - 0.01 ** (1 / n), rel=1e-10)


@pytest.mark.parametrize("x,n", [(1, 10), (3, 50), (7, 1000), (99, 100)])
def test_clopper_pearson_matches_beta_ppf(x, n):
    assert clopper_pearson_upper(x, n, 0.99) == pytest.approx(sps.beta.ppf(0.99, x + 1, n - x), rel=1e-12)
    assert clopper_pearson_lower(x, n, 0.99) == pytest.approx(sps.beta.ppf(0.01, x, n - x + 1), rel=1e-12)


def test_clopper_pearson_textbook_values():
    # one-sided 95 %: 0 of 10 -> 0.2589 (rule of three is 0.3); 1 of 10 -> 0.3942; 5 of 10 (two-sided 95 %)
    assert clopper_pearson_upper(0, 10, 0.95) == pytest.approx(0.25887, abs=1e-5)
    assert clopper_pearson_upper(1, 10, 0.95) == pytest.approx(0.39416, abs=1e-5)
    # two-sided 95 % CI for 5/10 is [0.1871, 0.8129] (Clopper & Pearson 1934 tables)
    assert clopper_pearson_lower(5, 10, 0.975) == pytest.approx(0.18709, abs=1e-5)
    assert clopper_pearson_upper(5, 10, 0.975) == pytest.approx(0.81291, abs=1e-5)
    # exact definition: P(Binom(n, p_u) <= x) = 1 - conf
    pu = clopper_pearson_upper(3, 40, 0.99)
    assert sps.binom.cdf(3, 40, pu) == pytest.approx(0.01, rel=1e-8)


def test_clopper_pearson_edges_and_errors():
    assert clopper_pearson_upper(5, 5) == 1.0
    assert clopper_pearson_lower(0, 5) == 0.0
    with pytest.raises(ValueError):
        clopper_pearson_upper(6, 5)
    with pytest.raises(ValueError):
        clopper_pearson_upper(0, 0)
    with pytest.raises(ValueError):
        clopper_pearson_upper(0, 5, 1.5)


def test_bootstrap_quantile_ci_covers_truth_and_is_deterministic():
    q = 0.9
    truth = -math.log(1 - q)  # exponential(1) p90 = ln 10
    covered = 0
    for rep in range(20):
        x = rng_from_seed(7, rep).exponential(1.0, 2000)
        est, lo, hi = bootstrap_quantile_ci(x, q, rng=rng_from_seed(11, rep), n_boot=1000)
        assert lo <= est <= hi
        covered += lo <= truth <= hi
    assert covered >= 16  # nominal 95 %: P(Binom(20, .95) < 16) < 0.3 %
    x = rng_from_seed(3).normal(0, 1, 1000)
    a = bootstrap_quantile_ci(x, 0.9, rng=rng_from_seed(5), n_boot=500)
    b = bootstrap_quantile_ci(x, 0.9, rng=rng_from_seed(5), n_boot=500)
    assert a == b
    assert a[1] <= sps.norm.ppf(0.9) <= a[2]
    assert all(math.isnan(v) for v in bootstrap_quantile_ci([], 0.9, rng=rng_from_seed(0)))


def test_isotonic_fit_known_sequences():
    np.testing.assert_allclose(isotonic_fit([1, 3, 2, 4]), [1, 2.5, 2.5, 4])
    np.testing.assert_allclose(isotonic_fit([3, 2, 1]), [2, 2, 2])
    np.testing.assert_allclose(isotonic_fit([1, 2, 3]), [1, 2, 3])
    np.testing.assert_allclose(isotonic_fit([1, 3, 2, 4], weights=[1, 3, 1, 1]), [1, 2.75, 2.75, 4])
    with pytest.raises(ValueError):
        isotonic_fit([1, float("nan")])


def test_spearman():
    assert spearman([1, 2, 3, 4], [10, 20, 30, 45]) == pytest.approx(1.0)
    assert spearman([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)
    assert math.isnan(spearman([1, 2], [1, 2]))


#: replications of the coverage simulation, and the allowed shortfall below nominal: 3 binomial
#: standard errors of an empirical coverage from that many replications
COVERAGE_REPS = 3000
COVERAGE_MARGIN = 3 * math.sqrt(0.95 * 0.05 / COVERAGE_REPS)


@pytest.mark.parametrize("n", [50, 200, 1000])
def test_quantile_order_ci_covers_exponential_quantiles_at_nominal_rate(n):
    rng = np.random.default_rng([20261217, n])
    x = rng.exponential(1.0, size=(COVERAGE_REPS, n))
    for q in (0.5, 0.9):
        truth = -math.log(1 - q)  # Exponential(1): p50 = ln 2, p90 = ln 10
        low, high = quantile_order_ci(x, q, conf=0.95, axis=1)
        assert low.shape == high.shape == (COVERAGE_REPS,) and np.all(np.isfinite(low) & np.isfinite(high))
        covered = float(np.mean((low <= truth) & (truth <= high)))
        assert 0.95 - COVERAGE_MARGIN <= covered <= 0.995, (n, q, covered)
        # one interval per row: the same as the scalar call on that row
        for r in (0, COVERAGE_REPS - 1):
            assert quantile_order_ci(x[r], q, conf=0.95) == (low[r], high[r])


def test_quantile_order_ci_ends_are_data_values_or_nan():
    x = np.asarray([3.0, 1.0, 2.0])
    low, high = quantile_order_ci(x, 0.9)
    assert low in x and math.isnan(high)  # 3 values cannot bound a p90 from above at 95 %
    assert all(math.isnan(v) for v in quantile_order_ci([], 0.5))
    with pytest.raises(ValueError):
        quantile_order_ci(x, 1.0)
    with pytest.raises(ValueError):
        quantile_order_ci(x, 0.5, conf=1.0)


@pytest.mark.parametrize("x,n", [(0, 1), (0, 25), (1, 10), (5, 10), (19, 40), (37, 40), (40, 40), (123, 1000)])
def test_clopper_pearson_interval_matches_scipy_exact(x, n):
    ci = sps.binomtest(x, n).proportion_ci(0.95, method="exact")
    assert clopper_pearson_interval(x, n, 0.95) == pytest.approx((ci.low, ci.high), rel=1e-10, abs=1e-15)
    ci = sps.binomtest(x, n).proportion_ci(0.9, method="exact")
    assert clopper_pearson_interval(x, n, 0.9) == pytest.approx((ci.low, ci.high), rel=1e-10, abs=1e-15)


@pytest.mark.parametrize("n", [1, 7, 300])
def test_clopper_pearson_interval_closed_forms_at_the_ends(n):
    assert clopper_pearson_interval(0, n, 0.95) == pytest.approx((0.0, 1 - 0.025 ** (1 / n)), rel=1e-12)
    assert clopper_pearson_interval(n, n, 0.95) == pytest.approx((0.025 ** (1 / n), 1.0), rel=1e-12)
    with pytest.raises(ValueError):
        clopper_pearson_interval(0, n, 0.0)


def test_zero_failure_certificate_of_1000_runs():
    cert = zero_failure_certificate(1000)
    assert isinstance(cert, ZeroFailureCertificate) and (cert.runs, cert.conf) == (1000, 0.95)
    assert cert.p_upper == pytest.approx(1 - 0.05 ** (1 / 1000), rel=1e-12)  # x = 0 closed form
    assert cert.p_upper == clopper_pearson_upper(0, 1000, 0.95)
    assert cert.next_p == 1e-3 and cert.runs_for_next == 2995
    # 2,995 clean runs certify 1e-3 at 95 %, 2,994 do not
    assert clopper_pearson_upper(0, 2995, 0.95) <= 1e-3 < clopper_pearson_upper(0, 2994, 0.95)
    text = cert.text("lost")
    assert "P(lost) <= 1e-3 at 95 %: 2,995 clean runs" in text and text.startswith(
        "1,000 clean runs: P(lost) <= 0.00299 at 95 %"
    )
    assert "1,995 more" in text
    with pytest.raises(ValueError):
        zero_failure_certificate(0)


@pytest.mark.parametrize("runs", [1, 2, 30, 299, 3000, 46_050, 10**6])
def test_zero_failure_certificate_next_decade(runs):
    cert = zero_failure_certificate(runs, 0.99)
    k = math.log10(cert.next_p)
    assert k == round(k) and cert.p_upper / 10 <= cert.next_p < cert.p_upper
    n = cert.runs_for_next
    assert clopper_pearson_upper(0, n, 0.99) <= cert.next_p < clopper_pearson_upper(0, n - 1, 0.99)
    assert n == math.ceil(math.log(0.01) / math.log(1 - cert.next_p))


def test_zero_failure_certificate_at_a_power_of_ten_goes_one_decade_lower():
    cert = zero_failure_certificate(1, conf=0.1)  # 0 of 1 at 10 %: p_upper = 0.1 exactly
    assert cert.p_upper == 0.1 and cert.next_p == 0.01 and cert.runs_for_next == 11  # 1 - 0.99**11 > 0.1


@pytest.mark.parametrize("p,conf,n", [(1e-3, 0.95, 2995), (1e-2, 0.95, 299), (1e-6, 0.95, 2_995_731), (0.5, 0.5, 1)])
def test_runs_to_certify_known_values(p, conf, n):
    assert runs_to_certify(p, conf) == n
    assert 1 - (1 - conf) ** (1 / n) <= p * (1 + 1e-12)
    assert n == 1 or 1 - (1 - conf) ** (1 / (n - 1)) > p
    with pytest.raises(ValueError):
        runs_to_certify(0.0, conf)
