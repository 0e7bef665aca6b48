"""Statistics of the Theorem 6 checker against known values (hovercraft_jax.mc.stats)."""

import math

import numpy as np
import pytest
from scipy import stats as sps

from hovercraft_jax.mc.stats import (
    bootstrap_quantile_ci,
    bootstrap_quantile_diff_ci,
    clopper_pearson_lower,
    clopper_pearson_upper,
    isotonic_fit,
    rng_from_seed,
    spearman,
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


def test_bootstrap_diff_ci_detects_shift_and_empty():
    rng = rng_from_seed(1)
    a, b = rng.normal(0, 1, 1500), rng.normal(1, 1, 1500)
    est, lo, hi = bootstrap_quantile_diff_ci(a, b, 0.9, rng=rng_from_seed(2), n_boot=500)
    assert 0.6 < lo < est < hi < 1.4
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
