"""Validation on fresh draws: the default and the tuned gains re-run on vehicles the search
never saw (a seed derived from the search's), per cell, with the objective's 95 % CI.

The search's best is optimistic (it is the minimum of many noisy scores on one set of
draws); the validated numbers are the ones to report.  The CI of a quantile column is the
distribution-free order-statistic interval (:func:`~hovercraft_jax.mc.stats.quantile_order_ci`);
of a mean (``ultimate_mean``, ``switch_rate``) a percentile bootstrap; a maximum has none
(NaN).  The converged fraction comes with its one-sided 95 % Clopper-Pearson lower bound.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...mc.stats import clopper_pearson_lower, quantile_order_ci, rng_from_seed
from .problem import TuneProblem, evaluate_gains, objective_quantile

__all__ = ["CONF", "validation_seed", "CellValidation", "Validation", "objective_ci", "validate"]

#: confidence of the validation's intervals
CONF = 0.95
_N_BOOT = 2000


def validation_seed(seed: int) -> int:
    """The seed of the fresh draws: derived from the search's ``seed``, never equal to it."""
    return (int(seed) + 1_000_003) % (2**31 - 1)


@dataclass(frozen=True)
class CellValidation:
    """One gain set (``which``: ``"default"`` or ``"tuned"``) on one cell on fresh draws:
    the objective with its CI ``[ci_low, ci_high]``, the converged fraction with its
    lower confidence bound, the diverged fraction and whether the constraint holds."""

    which: str
    cell: int
    values: dict[str, Any]
    vehicles: int
    objective: float
    ci_low: float
    ci_high: float
    converged: float
    converged_low: float
    diverged: float
    feasible: bool


@dataclass(frozen=True)
class Validation:
    """Both gain sets on every cell: ``seed`` of the fresh draws, ``gains`` (which -> name ->
    value), one :class:`CellValidation` per gain set and cell (``rows``), and per gain set
    its worst cell (:meth:`worst`)."""

    seed: int
    objective: str
    gains: dict[str, dict[str, float]]
    rows: tuple[CellValidation, ...]

    def of(self, which: str) -> list[CellValidation]:
        """The rows of gain set ``which``, in cell order."""
        return [r for r in self.rows if r.which == which]

    def worst(self, which: str) -> CellValidation:
        """The cell of gain set ``which`` with the largest objective (a NaN one first)."""
        rows = self.of(which)
        return max(rows, key=lambda r: np.inf if not np.isfinite(r.objective) else r.objective)

    def feasible(self, which: str) -> bool:
        """Whether the constraint holds in every cell for gain set ``which``."""
        return all(r.feasible for r in self.of(which))

    def ratio(self) -> float:
        """Validated worst-cell objective, tuned / default."""
        d, t = self.worst("default").objective, self.worst("tuned").objective
        return float(t / d) if d > 0 else float("nan")


def objective_ci(values: np.ndarray, objective: str, *, rng: np.random.Generator) -> tuple[float, float]:
    """The 95 % CI of column ``objective`` from its per-vehicle ``values`` (see module docstring)."""
    v = np.asarray(values, float)
    if v.size == 0 or objective.endswith("_max"):
        return float("nan"), float("nan")
    q = objective_quantile(objective)
    if q is not None:
        return quantile_order_ci(v, q, conf=CONF)
    means = v[rng.integers(0, v.size, size=(_N_BOOT, v.size))].mean(axis=1)
    lo, hi = np.quantile(means, [(1 - CONF) / 2, (1 + CONF) / 2])
    return float(lo), float(hi)


def validate(
    pb: TuneProblem, default: np.ndarray, tuned: np.ndarray, *, seed: int, vehicles: int, pad_to: int = 0
) -> Validation:
    """Re-run the ``default`` and ``tuned`` gains (D,) on ``vehicles`` fresh vehicles per cell
    drawn from ``seed`` (use :func:`validation_seed`), the same vehicles for both (a paired
    comparison), and summarise each cell (``pad_to``: as in :func:`~.problem.evaluate`)."""
    ev = evaluate_gains(pb, np.stack([default, tuned]), seed=seed, vehicles=vehicles, pad_to=pad_to, keep_values=True)
    assert ev.values is not None
    rows = []
    for p, which in enumerate(("default", "tuned")):
        for c in range(len(pb.cells)):
            rng = rng_from_seed(seed, p, c)
            lo, hi = objective_ci(ev.values[p][c], pb.objective, rng=rng)
            n_conv = int(round(ev.converged[p, c] * vehicles))
            rows.append(
                CellValidation(
                    which=which,
                    cell=c,
                    values=dict(pb.values[c]),
                    vehicles=int(vehicles),
                    objective=float(ev.objective[p, c]),
                    ci_low=lo,
                    ci_high=hi,
                    converged=float(ev.converged[p, c]),
                    converged_low=clopper_pearson_lower(n_conv, int(vehicles), CONF),
                    diverged=float(ev.diverged[p, c]),
                    feasible=bool(ev.converged[p, c] >= pb.min_converged and np.isfinite(ev.objective[p, c])),
                )
            )
    names = pb.space.names
    return Validation(
        seed=int(seed),
        objective=pb.objective,
        gains={
            "default": {g: float(v) for g, v in zip(names, default, strict=True)},
            "tuned": {g: float(v) for g, v in zip(names, tuned, strict=True)},
        },
        rows=tuple(rows),
    )
