"""Theorem 6 checker: the pre-registered rules — every threshold and constant of every claim,
the per-vehicle definitions, the committed domains of the conditional verdicts, what a
sensitivity :class:`Variant` is and the sequential plan of ``--quick``.  Each claim's variants
are in its claim's module, next to its rule (collected in :data:`.claims.VARIANTS`).

This file is the one home of the thresholds the verdicts are computed with; the report states
them (section "Pre-registered rules") before the evidence.  They were fixed in this file
before the run that the committed report judges (they were chosen after the earlier run's
data and its review had been seen; the report says so).

Per-vehicle definitions used throughout (units: m, s, rad):

* ``lost``: diverged (non-finite state or ‖e‖ > cap, see ``mc.engine.run_cell``) or
  *escaped*: the window maximum ‖e‖ (``ult``) reached ``init.offset + ESCAPE_SIZE × L``,
  with L the reference size (circle radius; max(ax, ay) of a Lissajous): farther than its
  start disk plus the size of the whole path (:func:`escape_level`, :func:`lost_mask`).
* ``converged``: not diverged and ``ult < study.converge_bound`` of the sub-study (one key,
  used by sweeps, Theorem 6 and gain tuning alike; :func:`converged_mask`).
* ``b``: ultimate bound of a cell = :attr:`Thresholds.q_bound` (90th) percentile of ``ult``
  with a distribution-free order-statistic :attr:`Thresholds.conf` (95 %) interval
  (:func:`hovercraft_jax.mc.stats.quantile_order_ci`; exact for any continuous law, so it
  keeps its confidence under the Bonferroni spending of the sequential ``--quick``).
* *breakdown* of a level (claim 4 and the sweep figures alike): fewer than
  :data:`hovercraft_jax.mc.breakdown.BREAK_CONVERGED` (90 %) of the vehicles converge
  (:func:`hovercraft_jax.mc.breakdown.level_state`, decided by a Clopper–Pearson interval).
* settling time: last time ‖e‖ exceeded :attr:`Thresholds.settle_factor` × the vehicle's own
  ``ult`` (:func:`hovercraft_jax.mc.settling_times`); orientation settling: the same on
  ``theta_max`` / ``last_exceed_theta``.
"""

from __future__ import annotations

import dataclasses
import importlib
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...study.schema import CellConfig

__all__ = [
    "VERDICTS",
    "STUDY_NAMES",
    "CLAIM_STUDIES",
    "Thresholds",
    "DEFAULT",
    "Variant",
    "SequentialPlan",
    "QUICK_PLAN",
    "escape_level",
    "lost_mask",
    "grid_ratio",
    "threshold_docs",
]

#: the three verdicts a rule may give
VERDICTS = ("supported", "violated", "inconclusive")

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

#: the sub-studies each claim reads (the sequential ``--quick`` extends a study while a claim
#: that reads it is undecided)
CLAIM_STUDIES: dict[int, tuple[str, ...]] = {
    1: ("radius_speed",),
    2: ("level_both", "level_noise", "level_dist"),
    3: ("level_both", "floor"),
    4: ("smallness",),
    5: ("gains",),
    6: ("radius_speed", "lissajous"),
    7: ("transient",),
}


def _t(default: Any, doc: str) -> Any:
    return field(default=default, metadata={"doc": doc})


@dataclass(frozen=True)
class Thresholds:
    """Every threshold of every claim (the pre-registered values are the defaults, :data:`DEFAULT`).

    A sensitivity :class:`Variant` replaces some fields; the sequential ``--quick`` replaces the
    confidences by their spent values (:meth:`spent`)."""

    # shared
    q_bound: float = _t(0.9, "bound quantile: b = this quantile of the window-max ‖e‖")
    conf: float = _t(0.95, "confidence of every two-sided interval (order-statistic for quantiles, CP for fractions)")
    min_n: int = _t(100, "claims 2, 3, 5, 7: fewest vehicles per cell for a cell to count")
    material: float = _t(0.05, "a significant change counts only if it is also larger than this relative size")
    escape_size: float = _t(1.0, "lost: ult ≥ init.offset + this × reference size")
    # claim 1
    cp_conf: float = _t(0.99, "claim 1: one-sided confidence of the Clopper–Pearson bound on the lost fraction")
    bounded_tol: float = _t(1e-3, "claim 1: supported if that bound is ≤ this")
    # claim 3
    floor_k: float = _t(
        1.0, "claim 3: the noise-free floor must stay below floor_k × (ε + U1·Ts)/λ [m] in every (ε, Ts) cell"
    )
    approach_rho: float = _t(
        0.5,
        "claim 3: b(a_min) − b(0) must be ≤ approach_rho × (b(a_nom) − b(0)): the excess over the floor "
        "shrinks at least this much from the nominal level to the smallest positive level",
    )
    approach_span: float = _t(
        10.0, "claim 3: the approach test needs a_min ≤ a_nom / approach_span (else inconclusive)"
    )
    nominal_level: float = _t(0.05, "claim 3: the paper's level a_nom")
    min_level: float = _t(0.0, "claim 3: positive levels below this are left out (grid variant)")
    # claim 4
    break_converged: float = _t(0.9, "claim 4: a level is broken when fewer than this fraction of vehicles converge")
    c_lo: float = _t(0.2, "claim 4: every level ≤ c_lo·U1 must be intact")
    c_hi: float = _t(1.0, "claim 4: some level ≤ c_hi·U1 must be broken (a* ≤ c_hi·U1)")
    breakdown_by: str = _t(
        "converged", "claim 4: 'converged' (the definition above) or 'lost' (lost fraction ≥ break_lost; variant)"
    )
    break_lost: float = _t(0.01, "claim 4, variant 'lost': a level is broken when this fraction is lost")
    # claim 5
    tradeoff_domain_lam: float = _t(
        1.0, "claim 5: the committed domain: slices (λ, noise, Ts) with noise level 0 or λ ≤ this [1/s]"
    )
    roa_prob: float = _t(0.99, "claim 5: ROA = largest r0 with convergence probability ≥ this at it and below")
    # claim 6
    edge_zone: float = _t(0.2, "claim 6: the committed domain: D-feasible circles with D-margin < this (near the edge)")
    # claim 7
    settle_factor: float = _t(1.1, "claim 7: settling = last exceedance of this × the vehicle's own bound")
    transient_q: float = _t(0.5, "claim 7: quantile of the paired difference t_e − t_θ that must be > 0")

    def replace(self, **changes: Any) -> Thresholds:
        """A copy with ``changes``."""
        return dataclasses.replace(self, **changes)

    def spent(self, fraction: float) -> Thresholds:
        """The thresholds of one look of a sequential plan that spends ``fraction`` of every
        error probability (Bonferroni): conf → 1 − fraction (1 − conf), the same for cp_conf."""
        return self.replace(conf=1 - fraction * (1 - self.conf), cp_conf=1 - fraction * (1 - self.cp_conf))


#: the pre-registered thresholds
DEFAULT = Thresholds()


def threshold_docs(th: Thresholds = DEFAULT) -> list[tuple[str, Any, str]]:
    """``(name, value, meaning)`` of every threshold (the report's table)."""
    return [(f.name, getattr(th, f.name), f.metadata["doc"]) for f in dataclasses.fields(th)]


@dataclass(frozen=True)
class Variant:
    """An alternative threshold set (or grid) for the sensitivity section: its name, what it
    changes (words) and the changed fields of :class:`Thresholds`."""

    name: str
    changes: dict[str, Any]
    why: str = ""


@dataclass(frozen=True)
class SequentialPlan:
    """The looks of the sequential ``check-theorem6 --quick``: at look j every cell holds
    ``ceil(fractions[j] × its full vehicle count)`` vehicles (its first ones of the fixed
    per-vehicle key stream) and the rules run at the thresholds :meth:`Thresholds.spent` with
    ``spend[j]`` (Σ spend = 1: by Bonferroni the stated confidences hold over all looks
    together).  A claim is *decided* at the first look where its verdict is not inconclusive;
    a sub-study stops growing once every claim that reads it is decided."""

    fractions: tuple[float, ...] = (0.10, 0.15, 0.20, 0.25)
    spend: tuple[float, ...] = (0.1, 0.1, 0.1, 0.7)

    def __post_init__(self) -> None:
        f = np.asarray(self.fractions, float)
        if len(self.fractions) != len(self.spend) or not np.all(np.diff(f) > 0) or f[-1] > 1:
            raise ValueError("SequentialPlan: increasing fractions <= 1, one spend per look")
        if abs(sum(self.spend) - 1.0) > 1e-12 or min(self.spend) <= 0:
            raise ValueError("SequentialPlan: positive spends summing to 1")

    def vehicles(self, look: int, full: int) -> int:
        """Vehicles per cell at ``look`` for a cell of ``full`` vehicles in the full run (≥ 2)."""
        return max(2, int(np.ceil(self.fractions[look] * full - 1e-9)))


#: the plan of ``check-theorem6 --quick`` (at most 25 % of the full run's vehicle-runs)
QUICK_PLAN = SequentialPlan()


def escape_level(cfg: CellConfig, th: Thresholds = DEFAULT) -> float:
    """``init.offset + escape_size × L`` [m], L the largest reference size (radius; max(ax, ay))."""
    size = cfg.reference.radius if cfg.reference.kind == "circle" else max(cfg.reference.ax, cfg.reference.ay)
    return float(cfg.init.offset + th.escape_size * size)


def lost_mask(diverged: np.ndarray, ult: np.ndarray, escape: float) -> np.ndarray:
    """Per vehicle: diverged, or window-max ‖e‖ ``ult`` [m] not below ``escape`` [m] (NaN counts as lost)."""
    return diverged | ~(ult < escape)


def grid_ratio(thresholds: Any) -> float:
    """Largest ratio of consecutive levels of a threshold grid (1 for a single level)."""
    t = np.asarray(thresholds, float)
    return float(np.max(t[1:] / t[:-1])) if t.size > 1 else 1.0


def __getattr__(name: str) -> Any:
    """``VARIANTS`` is assembled from the claims' modules in :mod:`.claims` (which imports this
    module, so it is looked up there only when asked for); it still imports from here, with a
    warning naming its home."""
    if name != "VARIANTS":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    new = f"{__package__}.claims"
    warnings.warn(f"{__name__}.{name} is now {new}.{name}", DeprecationWarning, stacklevel=2)
    return getattr(importlib.import_module(new), name)
