"""Replay's comparison: a logged run against the simulated runs from its start (NumPy).

Per sample, the 5/25/50/75/95 % quantiles of the simulated measured error ``||e(t)||``
(:data:`QUANTILES`) and whether the logged error lies in the 5-95 % band; per window of
:data:`SWITCH_WINDOW` seconds, the fan-command changes per second.  Two scalars judge the run
over the window ``t >= transient``: its mean error and its switching rate, each placed as a
percentile among the simulated runs' values.

The rule, fixed before any data was looked at (:func:`verdict`): the log is *typical* of the
model when both percentiles lie in :data:`TYPICAL_RANGE` (5 to 95) and at least
:data:`MIN_INSIDE` of its judged samples lie inside the 5-95 % band.

A replay judges the log under several assumption variants (velocity estimate, fan lag,
disturbance: :mod:`.variants`), K comparisons of one log.  Their correction, fixed before any
variant was run (:data:`CORRECTION`): the rule's statistics are percentiles, not p-values, so
Bonferroni on the percentile band: each tail of :data:`TYPICAL_RANGE` is divided by K
(:func:`corrected_range`; K = 8 gives [0.625, 99.375]).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "QUANTILES",
    "TYPICAL_RANGE",
    "MIN_INSIDE",
    "SWITCH_WINDOW",
    "CORRECTION",
    "corrected_range",
    "percentile_of",
    "error_quantiles",
    "window_rates",
    "LogVerdict",
    "verdict",
    "LogComparison",
    "compare",
]

#: the quantiles [%] of the simulated error drawn per sample (the band is the outer two)
QUANTILES = (5.0, 25.0, 50.0, 75.0, 95.0)
#: a scalar of a typical log lies at a percentile of the simulated runs within this range [%]
TYPICAL_RANGE = (5.0, 95.0)
#: a typical log has at least this fraction of its judged samples inside the 5-95 % band: each
#: sample's band holds 90 % of the simulated runs, but the error is correlated over seconds, so
#: one run's fraction varies widely about 0.9; the rule asks for most of its samples
MIN_INSIDE = 0.5
#: length of the windows [s] of the switching-rate figure and bands
SWITCH_WINDOW = 2.0
#: the correction of the verdicts of the K variants of one replay for their number, fixed before
#: any variant was run: a percentile outside the band is the rule's rejection (10 % per statistic
#: for a log of the model), so Bonferroni on the band: each tail of TYPICAL_RANGE divided by K keeps
#: the chance that any of the K variants is rejected on a statistic, when each could be the truth
#: (near-identical variants, e.g. velocity estimates under small noise, are true together), at
#: most 10 %, whatever the dependence between the variants (they share their vehicles' draws);
#: Holm would need p-values; MIN_INSIDE is a fraction with no stated error rate and stays
CORRECTION = "bonferroni"


def percentile_of(x: float, sample: np.ndarray) -> float:
    """Mid-rank percentile [%] of ``x`` among ``sample``: 100 (#below + #equal / 2) / n."""
    s = np.asarray(sample, float)
    return float(100.0 * (np.sum(s < x) + 0.5 * np.sum(s == x)) / s.size)


def error_quantiles(errors: np.ndarray) -> np.ndarray:
    """The :data:`QUANTILES` (5, n) over runs of ``errors`` (runs, n) [m], per sample."""
    return np.percentile(np.asarray(errors, float), QUANTILES, axis=0)


def window_rates(changes: np.ndarray, Ts: float, window: float = SWITCH_WINDOW) -> tuple[np.ndarray, np.ndarray]:
    """Fan-command changes per second [1/s] in consecutive windows of ``window`` [s] (rounded
    to whole samples; a shorter last window is dropped unless it is the only one): the window
    start times (W,) [s] and the rates (..., W) of ``changes`` (..., n)."""
    c = np.asarray(changes, float)
    n = c.shape[-1]
    rows = max(1, int(round(window / Ts)))
    w = max(1, n // rows)
    rows = min(rows, n)
    rates = c[..., : w * rows].reshape(*c.shape[:-1], w, rows).sum(axis=-1) / (rows * Ts)
    return np.arange(w) * rows * Ts, rates


def corrected_range(comparisons: int, typical_range: tuple[float, float] = TYPICAL_RANGE) -> tuple[float, float]:
    """The percentile band [%] of one of ``comparisons`` (K >= 1) judged together, by
    :data:`CORRECTION` (Bonferroni): each tail of ``typical_range`` divided by K,
    ``[lo / K, 100 - (100 - hi) / K]``; K = 1 is ``typical_range`` itself."""
    k = int(comparisons)
    if k < 1:
        raise ValueError(f"comparisons = {comparisons}: allowed is an integer >= 1")
    lo, hi = typical_range
    return lo / k, 100.0 - (100.0 - hi) / k


@dataclass(frozen=True)
class LogVerdict:
    """The judgement of a log: ``error_percentile`` and ``switching_percentile`` [%] of its
    judged mean error and switching rate among the simulated runs, ``inside_fraction`` of its
    judged samples inside the 5-95 % band, and ``typical`` by the rule of :func:`verdict` with
    its band ``typical_range`` [%] for one of ``comparisons`` judged together."""

    error_percentile: float
    switching_percentile: float
    inside_fraction: float
    typical: bool
    rule: str
    comparisons: int = 1
    typical_range: tuple[float, float] = TYPICAL_RANGE


def verdict(
    error_percentile: float, switching_percentile: float, inside_fraction: float, *, comparisons: int = 1
) -> LogVerdict:
    """The pre-registered rule: typical iff both percentiles lie in :data:`TYPICAL_RANGE` (for
    one of ``comparisons`` judged together, its :func:`corrected_range`) and
    ``inside_fraction >= MIN_INSIDE``."""
    lo, hi = corrected_range(comparisons)
    ok = lo <= error_percentile <= hi and lo <= switching_percentile <= hi and inside_fraction >= MIN_INSIDE
    band = f"[{lo:g}, {hi:g}]"
    if comparisons > 1:
        band += f" ([{TYPICAL_RANGE[0]:g}, {TYPICAL_RANGE[1]:g}] Bonferroni-corrected for {comparisons} variants)"
    rule = (
        f"typical iff the mean-error and switching-rate percentiles lie in {band} and at least "
        f"{MIN_INSIDE:.0%} of the judged samples lie inside the {QUANTILES[0]:g}-{QUANTILES[-1]:g} % band"
    )
    return LogVerdict(
        error_percentile=float(error_percentile),
        switching_percentile=float(switching_percentile),
        inside_fraction=float(inside_fraction),
        typical=bool(ok),
        rule=rule,
        comparisons=int(comparisons),
        typical_range=(float(lo), float(hi)),
    )


@dataclass(frozen=True)
class LogComparison:
    """A log against its simulated runs.

    t (n,) [s] from the replayed row; log_error (n,) [m]; bands (5, n) [m] (:data:`QUANTILES`);
    judged (n,) bool: ``t >= transient``; inside (n,) bool: in the 5-95 % band; log_changes
    (n,): the log's fan-command changes per row; window_t (W,) [s]; log_rates (W,), rate_bands
    (5, W) [1/s]: switching per window;
    mean_error [m] and switching_rate [1/s] of the log over the judged samples, sim_mean_error
    (N,) and sim_switching_rate (N,) the runs'; sim_inside (N,): each run's own fraction inside
    the band (for calibration); verdict.
    """

    t: np.ndarray
    log_error: np.ndarray
    bands: np.ndarray
    judged: np.ndarray
    inside: np.ndarray
    log_changes: np.ndarray
    window_t: np.ndarray
    log_rates: np.ndarray
    rate_bands: np.ndarray
    mean_error: float
    switching_rate: float
    sim_mean_error: np.ndarray
    sim_switching_rate: np.ndarray
    sim_inside: np.ndarray
    verdict: LogVerdict


def compare(
    t: np.ndarray,
    log_error: np.ndarray,
    log_changes: np.ndarray,
    sim_error: np.ndarray,
    sim_changes: np.ndarray,
    *,
    Ts: float,
    transient: float,
) -> LogComparison:
    """Compare a log (error (n,) [m], command changes (n,)) with the runs (N, n) of each; the
    scalars are taken over ``t >= transient`` [s] (``t`` from the replayed row)."""
    t = np.asarray(t, float)
    log_error = np.asarray(log_error, float)
    bands = error_quantiles(sim_error)
    judged = t >= transient - 1e-9 * Ts
    if not judged.any():
        raise ValueError(f"transient = {transient:g} s: allowed is less than the replayed {t[-1]:g} s")
    seconds = judged.sum() * Ts
    inside = (log_error >= bands[0]) & (log_error <= bands[-1])
    sim_inside = ((sim_error >= bands[0]) & (sim_error <= bands[-1]))[:, judged].mean(axis=1)
    mean_error = float(log_error[judged].mean())
    sim_mean = np.asarray(sim_error, float)[:, judged].mean(axis=1)
    rate = float(np.asarray(log_changes)[judged].sum() / seconds)
    sim_rate = np.asarray(sim_changes)[:, judged].sum(axis=1) / seconds
    window_t, log_rates = window_rates(log_changes, Ts)
    _, sim_rates = window_rates(sim_changes, Ts)
    v = verdict(percentile_of(mean_error, sim_mean), percentile_of(rate, sim_rate), float(inside[judged].mean()))
    return LogComparison(
        t=t,
        log_error=log_error,
        bands=bands,
        judged=judged,
        inside=inside,
        log_changes=np.asarray(log_changes),
        window_t=window_t,
        log_rates=log_rates,
        rate_bands=np.percentile(sim_rates, QUANTILES, axis=0),
        mean_error=mean_error,
        switching_rate=rate,
        sim_mean_error=sim_mean,
        sim_switching_rate=sim_rate,
        sim_inside=sim_inside,
        verdict=v,
    )
