"""The Sobol' estimator of the ``sensitivity`` command on the Ishigami function, whose indices
are known in closed form (Ishigami and Homma 1990; a = 7, b = 0.1, inputs uniform on
[-pi, pi]^3): the point estimates at N = 2^12 and the bootstrap intervals' coverage."""

import numpy as np
from scipy.stats import qmc

from hovercraft_jax.analyses.sensitivity.estimator import bootstrap_rng, sobol_groups

A_, B_ = 7.0, 0.1


def ishigami(x: np.ndarray) -> np.ndarray:
    return np.sin(x[..., 0]) + A_ * np.sin(x[..., 1]) ** 2 + B_ * x[..., 2] ** 4 * np.sin(x[..., 0])


def closed_form() -> tuple[np.ndarray, np.ndarray]:
    """(S1, ST) of the three inputs: V = a^2/8 + b pi^4/5 + b^2 pi^8/18 + 1/2,
    V1 = (1 + b pi^4/5)^2 / 2, V2 = a^2/8, V3 = 0, V13 = 8 b^2 pi^8 / 225 (the only interaction)."""
    v = A_**2 / 8 + B_ * np.pi**4 / 5 + B_**2 * np.pi**8 / 18 + 0.5
    v1, v2, v13 = 0.5 * (1 + B_ * np.pi**4 / 5) ** 2, A_**2 / 8, 8 * B_**2 * np.pi**8 / 225
    return np.array([v1, v2, 0.0]) / v, np.array([v1 + v13, v2, v13]) / v


def design(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The outputs (s = 1) of A, B and AB_g (A with column g from B)."""
    ab = np.stack([np.where(np.arange(3) == g, b, a) for g in range(3)])
    return ishigami(a)[None], ishigami(b)[None], ishigami(ab)[:, None]


def test_closed_form_values_are_the_published_ones():
    s1, st = closed_form()
    np.testing.assert_allclose(s1, [0.314, 0.442, 0.0], atol=5e-4)
    np.testing.assert_allclose(st, [0.558, 0.442, 0.244], atol=5e-4)


def test_ishigami_indices_at_n_4096_within_002_of_the_closed_form():
    # A and B from one scrambled Sobol' sequence in 6 dimensions (the design Saltelli 2010 uses)
    x = qmc.Sobol(d=6, seed=20260).random(4096) * 2 * np.pi - np.pi
    est = sobol_groups(*design(x[:, :3], x[:, 3:]), confidence=0.95, resamples=199, rng=bootstrap_rng(1))
    s1, st = closed_form()
    assert np.all(np.abs(est.first[0] - s1) <= 0.02), est.first
    assert np.all(np.abs(est.total[0] - st) <= 0.02), est.total
    assert not est.constant[0] and est.n == 4096


def test_bootstrap_intervals_cover_each_true_index_in_at_least_90_of_100_seeds():
    # independent rows (the Monte Carlo design: one vehicle key per row), N = 2^10, 95 % intervals
    s1, st = closed_form()
    cover = np.zeros((2, 3), int)
    for seed in range(100):
        rng = np.random.default_rng(1000 + seed)
        a, b = rng.uniform(-np.pi, np.pi, (2, 1024, 3))
        est = sobol_groups(*design(a, b), confidence=0.95, resamples=999, rng=bootstrap_rng(seed))
        cover[0] += (est.first_low[0] <= s1) & (s1 <= est.first_high[0])
        cover[1] += (est.total_low[0] <= st) & (st <= est.total_high[0])
    assert np.all(cover >= 90), cover


def test_bootstrap_is_reproducible_from_its_seed_and_constant_outputs_get_nan():
    rng = np.random.default_rng(5)
    a, b = rng.uniform(-np.pi, np.pi, (2, 256, 3))
    f_a, f_b, f_ab = design(a, b)
    f_a, f_b, f_ab = (
        np.r_[f_a, np.ones_like(f_a)],
        np.r_[f_b, np.ones_like(f_b)],
        np.concatenate([f_ab, np.ones_like(f_ab)], 1),
    )
    one, two = (sobol_groups(f_a, f_b, f_ab, confidence=0.9, resamples=99, rng=bootstrap_rng(3, 0)) for _ in range(2))
    np.testing.assert_array_equal(one.total_low, two.total_low)
    other = sobol_groups(f_a, f_b, f_ab, confidence=0.9, resamples=99, rng=bootstrap_rng(3, 1))
    assert not np.array_equal(one.total_low[0], other.total_low[0])
    assert (
        list(one.constant) == [False, True] and np.all(np.isnan(one.first[1])) and np.all(np.isnan(one.total_high[1]))
    )
