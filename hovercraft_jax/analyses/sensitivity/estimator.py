"""First-order and total Sobol' indices of input groups, with bootstrap intervals.

The estimation is :func:`scipy.stats.sobol_indices` given the outputs of a pick-and-freeze
design (``func`` as the dict ``f_A``, ``f_B``, ``f_AB``: the groups are simply the columns
swapped between A and B): Saltelli et al. 2010's first-order estimator
``S_i = mean(f_B (f_AB_i - f_A)) / V`` and Jansen's total ``S_Ti = mean((f_A - f_AB_i)^2) / (2 V)``,
``V`` the variance of the A and B outputs together, after centring every output on the mean of
A and B (scipy's ``saltelli_2010``).  Why scipy: a maintained, documented implementation that
takes the design's outputs directly, so the project's engine evaluates the design and nothing
about the estimator is written here; SALib's estimators agree with it to rounding on the same
centred outputs (its ``analyze`` centres on the mean of *all* rows, AB included, which moves
the first-order estimate by ``O(1/sqrt(N))``; tests/analyses/test_sensitivity.py).

The intervals are percentile bootstrap intervals: each resample draws N rows of the design
with replacement (a row: its A, B and AB outputs together, drawn by a generator seeded from the
study's seed) and the interval is the ``(1 -+ confidence) / 2`` quantiles of the indices over
the resamples.  The resamples go through the same :func:`scipy.stats.sobol_indices`, as extra
*outputs* (scipy centres and normalises each output on its own, so a resampled output is
exactly a resampled design), a block of resamples per call.  Not scipy's own
``SobolResult.bootstrap``: it takes no generator (it draws from NumPy's global state, so its
intervals could not be reproduced from the study's seed) and its BCa jackknife re-runs the
estimator N times, one call each (15 s per cell at N = 2^12 with a dozen groups).  An output of
zero variance over A and B has no indices: NaN (scipy would report 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

__all__ = ["SobolEstimate", "sobol_groups", "bootstrap_rng"]


@dataclass(frozen=True)
class SobolEstimate:
    """Indices of ``d`` groups for ``s`` outputs: ``first``, ``total`` (s, d) point estimates
    with their bootstrap intervals ``first_low``/``first_high``, ``total_low``/``total_high``
    (s, d) at ``confidence``; ``constant`` (s,) bool: the output has zero variance over A and B
    (its indices NaN); ``n`` rows of the design."""

    first: np.ndarray
    total: np.ndarray
    first_low: np.ndarray
    first_high: np.ndarray
    total_low: np.ndarray
    total_high: np.ndarray
    constant: np.ndarray
    n: int
    confidence: float


def bootstrap_rng(seed: int, *tags: int) -> np.random.Generator:
    """The bootstrap's generator of a study seeded ``seed`` (``tags``: e.g. the cell index),
    independent of every vehicle key (a NumPy ``SeedSequence`` of its own)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), *map(int, tags)]))


#: most design values of one call of the estimator over resamples (the memory: 8 bytes each,
#: a few copies)
_BLOCK_VALUES = 1 << 18


def _indices(f_a: np.ndarray, f_b: np.ndarray, f_ab: np.ndarray) -> np.ndarray:
    """(2, s, d): scipy's first-order and total indices of the design outputs ``f_a``, ``f_b``
    (s, n) and ``f_ab`` (d, s, n)."""
    s, d = f_a.shape[0], f_ab.shape[0]
    if s * d == 1:  # scipy squeezes one index to a NumPy scalar and then fails on it: ask for it twice
        return _indices(np.r_[f_a, f_a], np.r_[f_b, f_b], np.concatenate([f_ab, f_ab], axis=1))[:, :1]
    res = stats.sobol_indices(func={"f_A": f_a, "f_B": f_b, "f_AB": f_ab}, n=f_a.shape[1])
    return np.stack([np.reshape(res.first_order, (s, d)), np.reshape(res.total_order, (s, d))])


def _resampled(f_a: np.ndarray, f_b: np.ndarray, f_ab: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """(2, s, d, R): the indices of the resamples ``idx`` (R, n) of the rows, each resample of
    each output one output of one :func:`_indices` call per block of resamples."""
    s, d, r = f_a.shape[0], f_ab.shape[0], idx.shape[0]
    out = np.empty((2, s, d, r))
    block = max(1, _BLOCK_VALUES // ((d + 2) * s * idx.shape[1]))
    for lo in range(0, r, block):
        blk = idx[lo : lo + block]
        k = blk.shape[0]
        got = _indices(
            f_a[:, blk].reshape(s * k, -1), f_b[:, blk].reshape(s * k, -1), f_ab[:, :, blk].reshape(d, s * k, -1)
        )  # (2, s k, d), output-major: output j of resample b is row j k + b
        out[..., lo : lo + k] = got.reshape(2, s, k, d).transpose(0, 1, 3, 2)
    return out


def sobol_groups(
    f_a: Any, f_b: Any, f_ab: Any, *, confidence: float, resamples: int, rng: np.random.Generator
) -> SobolEstimate:
    """Sobol' indices of ``d`` groups from the design's outputs: ``f_a``, ``f_b`` (s, n) at the
    rows of A and B, ``f_ab`` (d, s, n) at the rows of AB_g (A with group g from B); ``n`` a
    power of 2 (scipy's requirement).  Percentile bootstrap intervals at ``confidence`` from
    ``resamples`` resamples of the rows drawn by ``rng`` (module docstring)."""
    f_a, f_b, f_ab = (np.asarray(x, float) for x in (f_a, f_b, f_ab))
    n = f_a.shape[1]
    constant = np.var(np.concatenate([f_a, f_b], axis=1), axis=1) == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        point = _indices(f_a, f_b, f_ab)
        boot = _resampled(f_a, f_b, f_ab, rng.integers(0, n, size=(int(resamples), n)))
    alpha = 1.0 - float(confidence)
    low, high = np.quantile(boot, [alpha / 2, 1 - alpha / 2], axis=-1)
    nan = constant[None, :, None]
    point, low, high = (np.where(nan, np.nan, x) for x in (point, low, high))
    return SobolEstimate(
        first=point[0],
        total=point[1],
        first_low=low[0],
        first_high=high[0],
        total_low=low[1],
        total_high=high[1],
        constant=constant,
        n=int(n),
        confidence=float(confidence),
    )
