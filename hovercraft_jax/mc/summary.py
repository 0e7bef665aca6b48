"""Cell summaries: the summary.csv metrics of one cell from its per-vehicle results."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .metrics import BAD_COMMANDS
from .stats import clopper_pearson_interval, quantile_order_ci

__all__ = [
    "SUMMARY_COLUMNS",
    "SUMMARY_CONF",
    "CellSummary",
    "CellHealth",
    "converged_mask",
    "settling_times",
    "summarise_cell",
    "cell_health",
]

#: confidence of the intervals in ``summary.csv`` (the ``*_ci_low``/``*_ci_high`` columns)
SUMMARY_CONF = 0.95

SUMMARY_COLUMNS = (
    "vehicles",
    "diverged_frac",
    "converged_frac",
    "converged_ci_low",
    "converged_ci_high",
    "ultimate_mean",
    "ultimate_p50",
    "ultimate_p50_ci_low",
    "ultimate_p50_ci_high",
    "ultimate_p90",
    "ultimate_p90_ci_low",
    "ultimate_p90_ci_high",
    "ultimate_p99",
    "ultimate_max",
    "exceed_eps99",
    "settling_p50",
    "settling_p90",
    "switch_rate",
    "d_margin",
)


@dataclass(frozen=True)
class CellSummary:
    """One ``summary.csv`` row of a cell (the columns of :data:`SUMMARY_COLUMNS`):
    vehicles, diverged fraction, converged fraction (of all vehicles: not diverged and window-max
    ``||e||`` below the study's ``converge_bound``) with its two-sided Clopper–Pearson interval,
    ultimate-bound statistics [m] (p50 and p90 with distribution-free order-statistic
    intervals, at confidence :data:`SUMMARY_CONF`), exceedance bound, settling times [s],
    switching rate [1/s] and the D-feasibility margin of the nominal reference."""

    vehicles: int
    diverged_frac: float
    converged_frac: float
    converged_ci_low: float
    converged_ci_high: float
    ultimate_mean: float
    ultimate_p50: float
    ultimate_p50_ci_low: float
    ultimate_p50_ci_high: float
    ultimate_p90: float
    ultimate_p90_ci_low: float
    ultimate_p90_ci_high: float
    ultimate_p99: float
    ultimate_max: float
    exceed_eps99: float
    settling_p50: float
    settling_p90: float
    switch_rate: float
    d_margin: float

    @classmethod
    def from_mapping(cls, row: Mapping[str, Any]) -> CellSummary:
        """From a column -> value mapping (values kept as they are)."""
        return cls(**{c: row[c] for c in SUMMARY_COLUMNS})

    def values(self) -> tuple[Any, ...]:
        """The values in :data:`SUMMARY_COLUMNS` order."""
        return tuple(getattr(self, c) for c in SUMMARY_COLUMNS)


@dataclass(frozen=True)
class CellHealth:
    """Counts of one cell's vehicles: all, diverged (non-finite state or ``||e|| > cap``), with a
    non-finite stored metric (should be 0), and whose plugin law gave a command outside its declared
    set at some sample (``bad_commands``; 0 for the built-in laws)."""

    vehicles: int
    diverged: int
    nonfinite_metrics: int
    bad_commands: int = 0

    def as_dict(self) -> dict[str, int]:
        """JSON-ready, in field order (as ``meta.json`` stores it; ``bad_commands`` only when > 0,
        so a run of a law that keeps to its set records what a built-in law's run records)."""
        out = dataclasses.asdict(self)
        if not self.bad_commands:
            del out["bad_commands"]
        return out


def converged_mask(diverged: Any, ult: Any, bound: float) -> np.ndarray:
    """Per vehicle: converged — not diverged and window-max ``||e||`` ``ult`` [m] below ``bound`` [m]
    (the study's ``converge_bound``; NaN never converges).  The one definition of sweeps, the
    Theorem 6 checker and gain tuning.

    ```pycon
    >>> import numpy as np
    >>> from hovercraft_jax.mc import converged_mask
    >>> converged_mask([False, False, True, False], [0.1, 0.5, 0.1, np.nan], 0.3).tolist()
    [True, False, False, False]

    ```
    """
    return ~np.asarray(diverged, bool) & (np.asarray(ult, float) < float(bound))


def settling_times(res: dict[str, np.ndarray], thresholds: Any, factor: float = 1.5) -> np.ndarray:
    """Per-vehicle settling time [s]: the last time ||e|| exceeded ``factor`` x the vehicle's
    own ultimate bound, read off the threshold grid at the largest threshold <= that
    level (so the value is an upper bound, to the grid's resolution).  0 if never."""
    thr = np.asarray(thresholds, dtype=float)
    target = factor * np.asarray(res["ult"], dtype=float)
    j = np.clip(np.searchsorted(thr, target, side="right") - 1, 0, thr.size - 1)
    last = np.take_along_axis(np.asarray(res["last_exceed"], dtype=float), j[:, None], axis=1)[:, 0]
    return np.maximum(last, 0.0)


#: the columns that are statistics of the non-diverged vehicles (NaN when every vehicle diverged)
_OK_COLUMNS = tuple(
    c for c in SUMMARY_COLUMNS if c.startswith(("ultimate_", "settling_")) or c in ("exceed_eps99", "switch_rate")
)


def summarise_cell(
    res: dict[str, np.ndarray],
    *,
    thresholds: Any,
    duration: float,
    transient: float,
    d_margin: float,
    converge_bound: float,
) -> CellSummary:
    """The summary.csv metrics of one cell from its per-vehicle results (float64).

    ``ultimate_*`` are over the non-diverged vehicles' window-max error ``ult`` [m], the
    p50/p90 with :func:`~.stats.quantile_order_ci` intervals (NaN ends: too few vehicles);
    ``converged_frac`` is over all vehicles: not diverged and ``ult < converge_bound`` [m]
    (the study's ``converge_bound``), with :func:`~.stats.clopper_pearson_interval`.  Times
    ``duration``, ``transient`` [s]; ``d_margin`` is stored as given."""
    div = np.asarray(res["diverged"], dtype=bool)
    n = div.size
    ok = ~div
    n_ok = int(ok.sum())
    ult_all = np.asarray(res["ult"], dtype=float)
    ult = ult_all[ok]
    window = duration - transient
    nan = float("nan")
    if n_ok:
        q = np.quantile(ult, [0.5, 0.9, 0.99])
        p50_lo, p50_hi = quantile_order_ci(ult, 0.5, conf=SUMMARY_CONF)
        p90_lo, p90_hi = quantile_order_ci(ult, 0.9, conf=SUMMARY_CONF)
        settle = settling_times(
            {k: np.asarray(v)[ok] for k, v in res.items() if k in ("ult", "last_exceed")}, thresholds
        )
        s50, s90 = np.quantile(settle, [0.5, 0.9])
        sw = np.asarray(res["switches"], dtype=float)[ok].sum(axis=1) / window
        row = {
            "ultimate_mean": float(ult.mean()),
            "ultimate_p50": float(q[0]),
            "ultimate_p50_ci_low": p50_lo,
            "ultimate_p50_ci_high": p50_hi,
            "ultimate_p90": float(q[1]),
            "ultimate_p90_ci_low": p90_lo,
            "ultimate_p90_ci_high": p90_hi,
            "ultimate_p99": float(q[2]),
            "ultimate_max": float(ult.max()),
            "exceed_eps99": float(1 - 0.01 ** (1 / n_ok)),
            "settling_p50": float(s50),
            "settling_p90": float(s90),
            "switch_rate": float(sw.mean()),
        }
    else:
        row = dict.fromkeys(_OK_COLUMNS, nan)
    if n:
        n_conv = int(np.count_nonzero(converged_mask(div, ult_all, converge_bound)))
        conv_lo, conv_hi = clopper_pearson_interval(n_conv, n, SUMMARY_CONF)
        row.update(converged_frac=n_conv / n, converged_ci_low=conv_lo, converged_ci_high=conv_hi)
    else:
        row.update(converged_frac=nan, converged_ci_low=nan, converged_ci_high=nan)
    row.update({"vehicles": n, "diverged_frac": float(div.mean()) if n else nan, "d_margin": float(d_margin)})
    dtype = np.asarray(res["ult"]).dtype
    return CellSummary.from_mapping({k: _in_dtype(v, dtype) for k, v in row.items()})


def _in_dtype(v: Any, dtype: Any) -> Any:
    """``v`` as a scalar of the run's ``dtype`` when that dtype holds it exactly (a float32 run's
    max, grid times, margin), else ``v`` unchanged: ``fmt_value`` then writes the shortest text
    that reads back to it in that dtype (``1.4``, not ``1.399999976158142``); no number changes."""
    if not isinstance(v, float) or np.dtype(dtype) == np.float64:
        return v
    s = np.dtype(dtype).type(v)
    return s if float(s) == v else v


def cell_health(res: dict[str, np.ndarray]) -> CellHealth:
    """Counts of one cell's vehicles: all, diverged (non-finite state or ||e|| > cap,
    frozen from then on), with a non-finite stored metric (should be 0), and with a command
    outside the law's declared set (:data:`~.metrics.BAD_COMMANDS` > 0)."""
    div = np.asarray(res["diverged"], dtype=bool)
    bad = np.zeros(div.shape, bool)
    for k, v in res.items():
        if k == "trace" or not np.issubdtype(np.asarray(v).dtype, np.floating):
            continue  # the trace holds NaN after a divergence by design
        a = np.asarray(v)
        bad |= ~np.isfinite(a.reshape(a.shape[0], -1)).all(axis=1)
    off_set = np.asarray(res.get(BAD_COMMANDS, np.zeros(div.shape)))
    return CellHealth(
        vehicles=int(div.size),
        diverged=int(div.sum()),
        nonfinite_metrics=int(bad.sum()),
        bad_commands=int((off_set > 0).sum()),
    )
