"""Theorem 6 checker: every threshold and constant, and the per-vehicle definitions.

Per-vehicle definitions used throughout (units: m, s, rad):

* ``lost``: diverged (non-finite state or ‖e‖ > cap, see ``mc.engine.run_chunk``) or
  *escaped*: the window maximum ‖e‖ (``ult``) reached ``init.offset + L``, with L the
  reference size (circle radius; max(ax, ay) of a Lissajous): farther than its start
  disk plus the size of the whole path (:func:`escape_level`, :func:`lost_mask`).
* ``converged``: not diverged and ``ult < min(CONVERGED_ULT, CONVERGED_REL × L')`` with
  0.5 m, 0.5 and L' the smallest reference size (radius; min(ax, ay)), so a vehicle
  idling inside a small circle does not count (:func:`converge_level`,
  :func:`converged_mask`).  Measured on the gains sweep at level 0.05 (R = 2 m):
  vehicles that catch the reference have ult ≈ 0.07–0.45 m (≈ 0.29–0.31 m at the
  weakest gains k = λ = 0.5, so 0.3 m would misclassify them), the ones stuck away from
  it have ult ≈ 1–3 m; 0.5 m sits in the gap except for a thin tail at k = 4, λ = 2.
* ``b``: ultimate bound of a cell = :data:`Q_BOUND` (90th) percentile of ``ult`` over its
  non-lost vehicles, with a percentile-bootstrap :data:`CONF` (95 %) CI (:data:`N_BOOT`
  resamples, Generator seeded from the study seed).
* settling time: last time ‖e‖ exceeded :data:`SETTLE_FACTOR` × the vehicle's own ``ult``
  (:func:`hovercraft_jax.mc.settling_times`); orientation settling: the same on
  ``theta_max`` / ``last_exceed_theta``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...study.schema import CONVERGE_BOUND, CellConfig

__all__ = [
    "VERDICTS",
    "CONVERGED_ULT",
    "CONVERGED_REL",
    "SETTLE_FACTOR",
    "Q_BOUND",
    "CONF",
    "N_BOOT",
    "CP_CONF",
    "BOUNDED_TOL",
    "MIN_N",
    "BREAK_LOST",
    "BREAK_JUMP",
    "MATERIAL",
    "EDGE_MARGIN",
    "ROA_PROB",
    "NOMINAL_LEVEL",
    "STUDY_NAMES",
    "escape_level",
    "converge_level",
    "lost_mask",
    "converged_mask",
    "grid_ratio",
]

#: the three verdicts a rule may give
VERDICTS = ("supported", "violated", "inconclusive")
#: ult below this [m] (and not diverged) counts as converged (the default of ``study.converge_bound``)
CONVERGED_ULT = CONVERGE_BOUND
#: ... and below this fraction of the reference size (a vehicle idling at the centre of a
#: small circle must not count as converged)
CONVERGED_REL = 0.5
#: settling factor on the vehicle's own ultimate bound
SETTLE_FACTOR = 1.1
#: bound quantile, confidence of CIs, bootstrap resamples
Q_BOUND = 0.9
CONF = 0.95
N_BOOT = 2000
#: claim 1: one-sided confidence of the Clopper-Pearson bound and the tolerated fraction
CP_CONF = 0.99
BOUNDED_TOL = 1e-3
#: claim 2 / 3 / 5: smallest sample for a bootstrap of the p90 to count
MIN_N = 100
#: claim 4: lost fraction / jump ratio (per doubling of the level) that mark breakdown
BREAK_LOST = 0.01
BREAK_JUMP = 10.0
#: a decrease counts only if the CIs are disjoint *and* it exceeds this relative size
MATERIAL = 0.05
#: claim 6: a D-feasible set "reaches the edge" when its smallest margin is below this
EDGE_MARGIN = 0.1
#: claim 5 / 6: convergence probability that counts as "converges"
ROA_PROB = 0.99
#: claim 3: the paper's noise/disturbance level against which the floor must vanish
NOMINAL_LEVEL = 0.05

#: the sub-studies of ``studies/theorem6/`` (one TOML file each)
STUDY_NAMES = (
    "radius_speed",
    "lissajous",
    "level_both",
    "level_noise",
    "level_dist",
    "floor",
    "smallness",
    "gains",
    "transient",
)


def escape_level(cfg: CellConfig) -> float:
    """``init.offset + L`` [m], L the largest reference size (radius; max(ax, ay))."""
    size = cfg.reference.radius if cfg.reference.kind == "circle" else max(cfg.reference.ax, cfg.reference.ay)
    return float(cfg.init.offset + size)


def converge_level(cfg: CellConfig) -> float:
    """``min(CONVERGED_ULT, CONVERGED_REL × L')`` [m], L' the smallest reference size (radius; min(ax, ay))."""
    size = cfg.reference.radius if cfg.reference.kind == "circle" else min(cfg.reference.ax, cfg.reference.ay)
    return float(min(CONVERGED_ULT, CONVERGED_REL * size))


def lost_mask(diverged: np.ndarray, ult: np.ndarray, escape: float) -> np.ndarray:
    """Per vehicle: diverged, or window-max ‖e‖ ``ult`` [m] not below ``escape`` [m] (NaN counts as lost)."""
    return diverged | ~(ult < escape)


def converged_mask(diverged: np.ndarray, ult: np.ndarray, level: float) -> np.ndarray:
    """Per vehicle: not diverged and window-max ‖e‖ ``ult`` [m] below ``level`` [m]."""
    return ~diverged & (ult < level)


def grid_ratio(thresholds: Any) -> float:
    """Largest ratio of consecutive levels of a threshold grid (1 for a single level)."""
    t = np.asarray(thresholds, float)
    return float(np.max(t[1:] / t[:-1])) if t.size > 1 else 1.0
