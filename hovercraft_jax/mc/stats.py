"""Statistics of the summaries and the Theorem 6 checker (MODEL.md §6): exact binomial
bounds and intervals, zero-failure certificates, order-statistic and bootstrap confidence
intervals of quantiles, isotonic fits.

Everything here is host-side NumPy/SciPy in float64, with explicit
``numpy.random.Generator`` objects (no global random state), so every number in a
report is reproducible from the study seed.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats as _sps
from scipy.optimize import isotonic_regression

__all__ = [
    "clopper_pearson_upper",
    "clopper_pearson_lower",
    "clopper_pearson_interval",
    "ZeroFailureCertificate",
    "zero_failure_certificate",
    "runs_to_certify",
    "bootstrap_index_blocks",
    "bootstrap_quantile_ci",
    "quantile_order_ci",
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


def clopper_pearson_interval(x: int, n: int, conf: float = 0.95) -> tuple[float, float]:
    """Two-sided (equal-tailed) Clopper–Pearson interval ``(low, high)`` of a binomial proportion
    from ``x`` successes in ``n`` trials: the one-sided bounds at confidence ``(1 + conf) / 2``
    each, so it covers with probability ``>= conf``.  At ``x = 0``: ``(0, 1 - ((1-conf)/2)^(1/n))``;
    at ``x = n``: ``(((1-conf)/2)^(1/n), 1)``."""
    if not 0.0 < conf < 1.0:
        raise ValueError(f"conf: got {conf!r}; allowed (0, 1)")
    side = (1.0 + conf) / 2
    return clopper_pearson_lower(x, n, side), clopper_pearson_upper(x, n, side)


def runs_to_certify(p: float, conf: float = 0.95) -> int:
    """The fewest runs ``n`` that, all clean (0 failures), certify ``P(failure) <= p`` at
    confidence ``conf`` (one-sided Clopper–Pearson, ``1 - (1-conf)^(1/n) <= p``):
    ``ceil(ln(1-conf) / ln(1-p))``; 2,995 for ``p = 1e-3`` at 95 %."""
    if not 0.0 < p < 1.0:
        raise ValueError(f"p: got {p!r}; allowed (0, 1)")
    if not 0.0 < conf < 1.0:
        raise ValueError(f"conf: got {conf!r}; allowed (0, 1)")
    n = max(1, math.ceil(math.log1p(-conf) / math.log1p(-p)))
    # the closed form in floating point: step to the exact smallest n (at most one step either way)
    while clopper_pearson_upper(0, n, conf) > p:
        n += 1
    while n > 1 and clopper_pearson_upper(0, n - 1, conf) <= p:
        n -= 1
    return n


@dataclass(frozen=True)
class ZeroFailureCertificate:
    """What ``runs`` runs without a failure certify at confidence ``conf``: ``P(failure) <=
    p_upper`` (exact one-sided Clopper–Pearson for 0 failures, ``1 - (1-conf)^(1/runs)``);
    ``next_p``: the next power of ten below ``p_upper``; ``runs_for_next``: the total clean runs
    (these included) that would certify ``next_p`` (:func:`runs_to_certify`)."""

    runs: int
    conf: float
    p_upper: float
    next_p: float
    runs_for_next: int

    def text(self, event: str = "failure") -> str:
        """One line, e.g. ``1,000 clean runs: P(lost) <= 0.00299 at 95 %; P(lost) <= 1e-3 at 95 %:
        2,995 clean runs (1,995 more)`` for ``event = "lost"`` (clean: without that event)."""
        conf = f"{100 * self.conf:g} %"
        more = self.runs_for_next - self.runs
        return (
            f"{self.runs:,} clean runs: P({event}) <= {self.p_upper:.3g} at {conf}; "
            f"P({event}) <= 1e{round(math.log10(self.next_p))} at {conf}: {self.runs_for_next:,} clean runs "
            f"({more:,} more)"
        )


def zero_failure_certificate(runs: int, conf: float = 0.95) -> ZeroFailureCertificate:
    """The :class:`ZeroFailureCertificate` of ``runs`` (>= 1) runs with no failure at confidence
    ``conf``: ``p_upper = 1 - (1-conf)^(1/runs)``; ``next_p = 10^floor(log10 p_upper)`` (one decade
    lower when ``p_upper`` is itself a power of ten) and the clean runs that certify it."""
    runs = int(runs)
    p_upper = clopper_pearson_upper(0, runs, conf)  # validates runs >= 1 and conf
    k = math.floor(math.log10(p_upper))
    if 10.0 ** (k + 1) <= p_upper:  # log10 rounded down across a power of ten
        k += 1
    if 10.0**k >= p_upper:  # p_upper is a power of ten (or log10 rounded up): the decade below
        k -= 1
    next_p = 10.0**k
    return ZeroFailureCertificate(
        runs=runs, conf=float(conf), p_upper=p_upper, next_p=next_p, runs_for_next=runs_to_certify(next_p, conf)
    )


def bootstrap_index_blocks(n: int, n_boot: int, rng: np.random.Generator) -> Iterator[tuple[int, np.ndarray]]:
    """The indices of ``n_boot`` bootstrap resamples of ``n`` values (with replacement), in blocks
    that bound memory (~32 MB of indices at a time): ``(first resample, indices (block, n))``.
    Paired data index both samples with the same block (one vehicle index picks both values)."""
    block = max(1, int(4_000_000 // max(n, 1)))
    for start in range(0, n_boot, block):
        yield start, rng.integers(0, n, size=(min(block, n_boot - start), n))


def _resampled_quantiles(data: np.ndarray, q: float, rng: np.random.Generator, n_boot: int) -> np.ndarray:
    out = np.empty(n_boot)
    for start, idx in bootstrap_index_blocks(data.size, n_boot, rng):
        out[start : start + idx.shape[0]] = np.quantile(data[idx], q, axis=1)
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


def quantile_order_ci(data: Any, q: float, *, conf: float = 0.95, axis: int | None = None) -> tuple[Any, Any]:
    """Distribution-free confidence interval ``(low, high)`` of the ``q`` quantile from order
    statistics: with ``B ~ Binomial(n, q)`` the number of values below the quantile,
    ``[x_(l), x_(u)]`` (1-based order statistics) covers it with probability
    ``P(l <= B < u) >= conf``, ``l`` and ``u`` taken symmetric in probability
    (``l = F^{-1}((1-conf)/2)``, ``u = F^{-1}((1+conf)/2) + 1``).  An end beyond the sample
    is NaN (too few values for that confidence); ``(nan, nan)`` for empty data.  The ends are
    values of the data (units of ``data``).  ``axis`` None: over all values, two floats; an
    axis: one interval per slice along it, two arrays (the data's shape without that axis).

    The 90th percentile of 100 values is bracketed by their 84th and 96th smallest at 95 %:

    ```pycon
    >>> import numpy as np
    >>> from hovercraft_jax.mc.stats import quantile_order_ci
    >>> quantile_order_ci(np.arange(1, 101) / 100, 0.9)
    (0.84, 0.96)

    ```
    """
    if not 0.0 < q < 1.0:
        raise ValueError(f"q: got {q!r}; allowed (0, 1)")
    if not 0.0 < conf < 1.0:
        raise ValueError(f"conf: got {conf!r}; allowed (0, 1)")
    arr = np.asarray(data, dtype=float)
    if axis is None:
        arr, axis_ = arr.ravel(), 0
    else:
        axis_ = axis
    x = np.moveaxis(np.sort(arr, axis=axis_), axis_, -1)
    n = x.shape[-1]
    nan = np.full(x.shape[:-1], np.nan)
    low, high = nan, nan.copy()
    if n:
        a = (1.0 - conf) / 2
        lo = int(_sps.binom.ppf(a, n, q))
        hi = int(_sps.binom.ppf(1.0 - a, n, q)) + 1
        if lo >= 1:
            low = x[..., lo - 1]
        if hi <= n:
            high = x[..., hi - 1]
    if axis is None:
        return float(low), float(high)
    return np.asarray(low, float), np.asarray(high, float)


def bootstrap_median_ci(
    data: Any, *, rng: np.random.Generator, n_boot: int = 2000, conf: float = 0.95
) -> tuple[float, float, float]:
    """Percentile-bootstrap CI of the median (shortcut for ``q = 0.5``)."""
    return bootstrap_quantile_ci(data, 0.5, rng=rng, n_boot=n_boot, conf=conf)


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
