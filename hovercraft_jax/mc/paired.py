"""Paired comparisons of two cells run on the same vehicles (common random numbers).

When two cells draw vehicle ``i`` from the same key, ``(a[i], b[i])`` is a pair: the difference
of a statistic of ``b`` and ``a`` has a far smaller spread than with independent draws, and its
bootstrap must resample the pairs jointly (one vehicle index picks both values).  Host-side
NumPy in float64 with an explicit Generator (see :func:`~hovercraft_jax.mc.stats.rng_from_seed`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .stats import bootstrap_index_blocks

__all__ = ["PairedDifference", "paired_quantile_diff"]


@dataclass(frozen=True)
class PairedDifference:
    """``quantile(b, q) - quantile(a, q)`` over the pairs kept, for each ``q`` of ``qs``:
    ``estimate``, ``low`` and ``high`` (percentile-bootstrap interval) in the units of the data,
    each an array like ``qs``; ``pairs``: how many pairs were kept (NaN everywhere with none)."""

    qs: np.ndarray
    estimate: np.ndarray
    low: np.ndarray
    high: np.ndarray
    pairs: int


def paired_quantile_diff(
    a: Any,
    b: Any,
    qs: Sequence[float] = (0.5, 0.9),
    *,
    rng: np.random.Generator,
    keep: Any = None,
    n_boot: int = 2000,
    conf: float = 0.95,
) -> PairedDifference:
    """Paired difference of the ``qs`` quantiles of ``b`` and ``a`` (same length: value ``i`` of each
    comes from vehicle ``i``), over the pairs where ``keep`` (bool, default all) holds, with a
    percentile-bootstrap ``conf`` interval from ``n_boot`` resamples of the pair indices with
    replacement (both values of a pair drawn together).  Quantiles as :func:`numpy.quantile`
    (linear), the estimator of ``summary.csv``."""
    xa = np.asarray(a, dtype=float).ravel()
    xb = np.asarray(b, dtype=float).ravel()
    if xa.shape != xb.shape:
        raise ValueError(f"a, b: got {xa.size} and {xb.size} values; allowed is one pair per vehicle")
    q = np.asarray(qs, dtype=float)
    if q.ndim != 1 or not np.all((q >= 0) & (q <= 1)):
        raise ValueError(f"qs: got {qs!r}; allowed is a list of quantiles in [0, 1]")
    if not 0.0 < conf < 1.0:
        raise ValueError(f"conf: got {conf!r}; allowed (0, 1)")
    if keep is not None:
        k = np.asarray(keep, dtype=bool).ravel()
        xa, xb = xa[k], xb[k]
    m = xa.size
    nan = np.full(q.shape, np.nan)
    if m == 0:
        return PairedDifference(q, nan, nan.copy(), nan.copy(), 0)
    est = np.quantile(xb, q) - np.quantile(xa, q)
    boots = np.empty((int(n_boot), q.size))
    for start, idx in bootstrap_index_blocks(m, int(n_boot), rng):
        boots[start : start + idx.shape[0]] = (np.quantile(xb[idx], q, axis=1) - np.quantile(xa[idx], q, axis=1)).T
    al = (1.0 - conf) / 2
    lo, hi = np.quantile(boots, [al, 1 - al], axis=0)
    return PairedDifference(q, est, lo, hi, int(m))
