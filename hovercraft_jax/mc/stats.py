"""Statistics for the Theorem 6 checker (MODEL.md §6): exact binomial bounds,
bootstrap confidence intervals of quantiles, isotonic fits.

Everything here is host-side NumPy/SciPy in float64, with explicit
``numpy.random.Generator`` objects (no global random state), so every number in a
report is reproducible from the study seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy import stats as _sps
from scipy.optimize import isotonic_regression

__all__ = [
    "clopper_pearson_upper",
    "clopper_pearson_lower",
    "bootstrap_quantile_ci",
    "quantile_order_ci",
    "bootstrap_quantile_diff_ci",
    "bootstrap_median_ci",
    "isotonic_fit",
    "spearman",
    "rng_from_seed",
]


def rng_from_seed(seed: int, *stream: int) -> np.random.Generator:
    """A NumPy Generator for ``seed`` (the study seed) and an optional integer stream
    path (e.g. claim number, cell index), independent across streams."""
    return np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, *[int(s) for s in stream]]))


def _check_counts(x: int, n: int) -> None:
    if n < 1 or x < 0 or x > n:
        raise ValueError(f"binomial counts: need 0 <= x <= n and n >= 1, got x={x}, n={n}")


def clopper_pearson_upper(x: int, n: int, conf: float = 0.99) -> float:
    """One-sided Clopper–Pearson upper confidence bound on a binomial proportion.

    With ``x`` failures in ``n`` trials, the bound ``p_u`` satisfies
    ``P(Binom(n, p_u) <= x) = 1 - conf``, i.e. ``p_u = Beta.ppf(conf, x+1, n-x)``;
    for ``x = 0`` this is ``1 - (1-conf)^(1/n)``; ``p_u = 1`` when ``x = n``.
    """
    _check_counts(int(x), int(n))
    if not 0.0 < conf < 1.0:
        raise ValueError(f"conf: got {conf!r}; allowed (0, 1)")
    if x >= n:
        return 1.0
    return float(_sps.beta.ppf(conf, x + 1, n - x))


def clopper_pearson_lower(x: int, n: int, conf: float = 0.99) -> float:
    """One-sided Clopper–Pearson lower bound ``Beta.ppf(1-conf, x, n-x+1)`` (0 when x = 0)."""
    _check_counts(int(x), int(n))
    if not 0.0 < conf < 1.0:
        raise ValueError(f"conf: got {conf!r}; allowed (0, 1)")
    if x <= 0:
        return 0.0
    return float(_sps.beta.ppf(1.0 - conf, x, n - x + 1))


def _resampled_quantiles(data: np.ndarray, q: float, rng: np.random.Generator, n_boot: int) -> np.ndarray:
    n = data.size
    out = np.empty(n_boot)
    block = max(1, int(4_000_000 // max(n, 1)))  # bound memory: ~32 MB of indices at a time
    for start in range(0, n_boot, block):
        b = min(block, n_boot - start)
        idx = rng.integers(0, n, size=(b, n))
        out[start : start + b] = np.quantile(data[idx], q, axis=1)
    return out


def bootstrap_quantile_ci(
    data: Any, q: float, *, rng: np.random.Generator, n_boot: int = 2000, conf: float = 0.95
) -> tuple[float, float, float]:
    """Percentile-bootstrap confidence interval of the ``q`` quantile of ``data``.

    Returns ``(estimate, low, high)`` in the units of ``data`` (e.g. m for the
    ultimate bound).  NaN triple for empty data.  ``rng`` must be an explicit
    Generator (see :func:`rng_from_seed`) so the interval is reproducible.
    """
    x = np.asarray(data, dtype=float).ravel()
    if not 0.0 <= q <= 1.0:
        raise ValueError(f"q: got {q!r}; allowed [0, 1]")
    if x.size == 0:
        return (float("nan"),) * 3
    est = float(np.quantile(x, q))
    boots = _resampled_quantiles(x, q, rng, n_boot)
    a = (1.0 - conf) / 2
    lo, hi = np.quantile(boots, [a, 1 - a])
    return est, float(lo), float(hi)


def quantile_order_ci(data: Any, q: float, *, conf: float = 0.95) -> tuple[float, float]:
    """Distribution-free confidence interval ``(low, high)`` of the ``q`` quantile from order
    statistics: with ``B ~ Binomial(n, q)`` the number of values below the quantile,
    ``[x_(l), x_(u)]`` (1-based order statistics) covers it with probability
    ``P(l <= B < u) >= conf``, ``l`` and ``u`` taken symmetric in probability
    (``l = F^{-1}((1-conf)/2)``, ``u = F^{-1}((1+conf)/2) + 1``).  An end beyond the sample
    is NaN (too few values for that confidence); ``(nan, nan)`` for empty data."""
    x = np.sort(np.asarray(data, dtype=float).ravel())
    n = x.size
    if not 0.0 < q < 1.0:
        raise ValueError(f"q: got {q!r}; allowed (0, 1)")
    if n == 0:
        return float("nan"), float("nan")
    a = (1.0 - conf) / 2
    lo = int(_sps.binom.ppf(a, n, q))
    hi = int(_sps.binom.ppf(1.0 - a, n, q)) + 1
    low = float(x[lo - 1]) if lo >= 1 else float("nan")
    high = float(x[hi - 1]) if hi <= n else float("nan")
    return low, high


def bootstrap_median_ci(
    data: Any, *, rng: np.random.Generator, n_boot: int = 2000, conf: float = 0.95
) -> tuple[float, float, float]:
    """Percentile-bootstrap CI of the median (shortcut for ``q = 0.5``)."""
    return bootstrap_quantile_ci(data, 0.5, rng=rng, n_boot=n_boot, conf=conf)


def bootstrap_quantile_diff_ci(
    a: Any, b: Any, q: float, *, rng: np.random.Generator, n_boot: int = 2000, conf: float = 0.95
) -> tuple[float, float, float]:
    """Percentile-bootstrap CI of ``quantile(b, q) - quantile(a, q)`` for two independent samples."""
    xa = np.asarray(a, dtype=float).ravel()
    xb = np.asarray(b, dtype=float).ravel()
    if xa.size == 0 or xb.size == 0:
        return (float("nan"),) * 3
    est = float(np.quantile(xb, q) - np.quantile(xa, q))
    d = _resampled_quantiles(xb, q, rng, n_boot) - _resampled_quantiles(xa, q, rng, n_boot)
    al = (1.0 - conf) / 2
    lo, hi = np.quantile(d, [al, 1 - al])
    return est, float(lo), float(hi)


def isotonic_fit(y: Sequence[float], weights: Sequence[float] | None = None, *, increasing: bool = True) -> np.ndarray:
    """Least-squares monotone fit (pool-adjacent-violators, ``scipy.optimize.isotonic_regression``).

    ``[1, 3, 2, 4] -> [1, 2.5, 2.5, 4]``.  NaNs are not allowed.
    """
    yy = np.asarray(y, dtype=float)
    if yy.ndim != 1:
        raise ValueError("isotonic_fit: y must be 1-D")
    if not np.all(np.isfinite(yy)):
        raise ValueError("isotonic_fit: y must be finite")
    w = None if weights is None else np.asarray(weights, dtype=float)
    return np.asarray(isotonic_regression(yy, weights=w, increasing=increasing).x, dtype=float)


def spearman(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman rank correlation (NaN with fewer than 3 finite pairs or constant input)."""
    xx, yy = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(xx) & np.isfinite(yy)
    if ok.sum() < 3 or np.ptp(xx[ok]) == 0 or np.ptp(yy[ok]) == 0:
        return float("nan")
    return float(_sps.spearmanr(xx[ok], yy[ok]).statistic)
