"""The bound's supremum and its tail, for the Theorem 6 report (claim 1 and the definition of
the bound b).

The report's bound b (the 90th percentile of the window-max ‖e‖) and claim 1's escape count
measure *random* noise and disturbance.  Theorem 6 bounds the error for *every* admissible
realisation.  This section sets three numbers side by side, per cell of a worst-case run
folder (``hovercraft-mc worst-case``, search over noise and disturbance):

- the random-draw maximum (the cell's Monte Carlo vehicles);
- the worst found, an adversarial *lower bound on the supremum*: the true loop's value
  of a stored admissible realisation, the best of all the methods the worst-case run compared
  (random, cross-entropy, gradient + cross-entropy over parametrised realisations, and the
  receding-horizon adversary that plays every sample), and per method its best at its full
  budget, at equal simulations and at equal wall time;
- where a tail run folder (``hovercraft-mc tail``) covers the same swept values, the
  probability that a random vehicle's window-max error exceeds a level (subset simulation).

Nothing here simulates: both folders are read as their commands wrote them.  The numbers are
evidence beside the claims; no verdict depends on them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...study.store import load_stored_study
from ..tail.run import read_tail_rows
from ..worstcase.run import read_worstcase_rows

__all__ = ["TailPoint", "SupremumCell", "Supremum", "load_supremum", "supremum_markdown"]

#: methods of a worst-case comparison, as worstcase.csv names them, and their labels
METHOD_LABELS = {
    "random": "random",
    "cem": "cross-entropy",
    "grad_cem": "gradient + cross-entropy",
    "rollout": "receding-horizon rollout",
}


@dataclass(frozen=True)
class TailPoint:
    """P(window-max ‖e‖ > threshold) of a tail run [threshold in m]: estimate, 95 % interval,
    simulations used."""

    threshold: float
    p_hat: float
    ci_low: float
    ci_high: float
    simulations: int


@dataclass(frozen=True)
class SupremumCell:
    """One worst-case cell: swept values; the Monte Carlo's vehicles, p99 and max [m]; the best
    constant-bias adversary [m] (NaN without the noise search); the worst found [m] and the
    method per method's best [m]; the escape level init.offset + radius [m] of claim 1; the tail
    points of the same swept values (empty without a tail folder); per method its budget
    [simulations] and median run wall time [s], and its best [m] at the equal simulations
    ``equal_sims`` and the equal wall time ``equal_wall_s`` [s] of the comparison (empty / NaN:
    a folder without them)."""

    values: dict[str, Any]
    mc_vehicles: int
    mc_p99: float
    mc_max: float
    bias_best: float
    worst_found: float
    methods: dict[str, float]
    escape: float
    tail: tuple[TailPoint, ...]
    budget: dict[str, float] = field(default_factory=dict)
    wall_s: dict[str, float] = field(default_factory=dict)
    at_sims: dict[str, float] = field(default_factory=dict)
    at_wall: dict[str, float] = field(default_factory=dict)
    equal_sims: float = math.nan
    equal_wall_s: float = math.nan

    def tail_above(self, level: float) -> TailPoint | None:
        """The tail point of the smallest threshold >= ``level`` (None beyond the tail grid)."""
        above = [p for p in self.tail if p.threshold >= level]
        return min(above, key=lambda p: p.threshold) if above else None

    def deepest(self) -> TailPoint | None:
        """The tail point of the largest threshold with a positive estimate."""
        pos = [p for p in self.tail if p.p_hat > 0]
        return max(pos, key=lambda p: p.threshold) if pos else None


@dataclass(frozen=True)
class Supremum:
    """The section's data: the folders read and one :class:`SupremumCell` per worst-case cell."""

    worstcase_dir: str
    tail_dir: str | None
    cells: tuple[SupremumCell, ...]

    def to_dict(self) -> dict[str, Any]:
        """The section's entry of ``theorem6.json``."""
        return {
            "worstcase_dir": self.worstcase_dir,
            "tail_dir": self.tail_dir,
            "cells": [
                {
                    "values": c.values,
                    "mc_vehicles": c.mc_vehicles,
                    "mc_p99": c.mc_p99,
                    "mc_max": c.mc_max,
                    "bias_best": c.bias_best,
                    "worst_found": c.worst_found,
                    "methods": c.methods,
                    "escape": c.escape,
                    "tail": [vars(p) for p in c.tail],
                    "budget": c.budget,
                    "wall_s": c.wall_s,
                    "equal_sims": c.equal_sims,
                    "equal_wall_s": c.equal_wall_s,
                    "at_equal_sims": c.at_sims,
                    "at_equal_wall": c.at_wall,
                }
                for c in self.cells
            ],
        }


def _float(row: dict[str, str], key: str) -> float:
    v = row.get(key, "")
    return float(v) if v not in ("", None) else math.nan


def load_supremum(worstcase_dir: str | Path, tail_dir: str | Path | None = None) -> Supremum:
    """Read a worst-case run folder (and a tail run folder) into a :class:`Supremum`; the tail
    points of a cell are those whose swept values equal the cell's (compared as numbers)."""
    study = load_stored_study(worstcase_dir)
    cfgs = study.cells()
    rows = read_worstcase_rows(worstcase_dir)
    tail_rows = read_tail_rows(tail_dir) if tail_dir is not None else []
    cells = []
    for row in rows:
        i = int(row["cell"])
        names = list(study.cell_values()[i])
        values = {n: float(row[n]) for n in names}
        tail = tuple(
            TailPoint(
                threshold=float(t["threshold"]),
                p_hat=float(t["p_hat"]),
                ci_low=float(t["ci_low"]),
                ci_high=float(t["ci_high"]),
                simulations=int(t["simulations"]),
            )
            for t in tail_rows
            if all(n in t and math.isclose(float(t[n]), v, rel_tol=1e-12) for n, v in values.items())
        )
        cfg = cfgs[i]
        size = float(cfg.reference.radius) if cfg.reference.kind == "circle" else math.nan
        present = [m for m in METHOD_LABELS if f"{m}_worst" in row]
        cells.append(
            SupremumCell(
                values=values,
                mc_vehicles=int(row["mc_vehicles"]),
                mc_p99=_float(row, "mc_p99"),
                mc_max=_float(row, "mc_max"),
                bias_best=_float(row, "bias_best"),
                worst_found=_float(row, "worst_found"),
                methods={m: _float(row, f"{m}_worst") for m in present},
                escape=float(cfg.init.offset) + size,
                tail=tail,
                **_equal_budgets(row, present),
            )
        )
    return Supremum(
        worstcase_dir=str(worstcase_dir), tail_dir=None if tail_dir is None else str(tail_dir), cells=tuple(cells)
    )


def _equal_budgets(row: dict[str, str], methods: list[str]) -> dict[str, Any]:
    """The per-method budget, wall time and bests at equal budgets of a worstcase.csv row (the
    fields of :class:`SupremumCell`; none where the row has no such columns)."""
    if "equal_sims" not in row:
        return {}
    return {
        "budget": {m: _float(row, f"{m}_budget") for m in methods},
        "wall_s": {m: _float(row, f"{m}_wall_s") for m in methods},
        "at_sims": {m: _float(row, f"{m}_at_equal_sims") for m in methods},
        "at_wall": {m: _float(row, f"{m}_at_equal_wall") for m in methods},
        "equal_sims": _float(row, "equal_sims"),
        "equal_wall_s": _float(row, "equal_wall_s"),
    }


def _g(v: float) -> str:
    return f"{v:.3g}" if math.isfinite(v) else "—"


def _budget_lines(sup: Supremum) -> list[str]:
    """The lines of the per-method table at equal budgets (none where the folder has no comparison)."""
    cells = [c for c in sup.cells if c.at_sims]
    if not cells:
        return []
    L = [
        "",
        "Per method (each run one search seed; best over the seeds): the best at its full budget, at equal "
        "simulations (the smallest of the methods' median run budgets, in true-loop simulations of the run's "
        "length) and at equal wall time (the smallest of the methods' median run wall times, each run timed as "
        "it ran on the worst-case run's machine: a method's first run in a cell also compiles); — : the method "
        "had no value in the window by then.",
        "",
        "| cell | method | budget [simulations] | wall per run [s] | best [m] | at equal simulations [m] | "
        "at equal wall time [m] |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in cells:
        label = ", ".join(f"{k} = {v:g}" for k, v in c.values.items())
        for m, v in c.methods.items():
            L.append(
                f"| {label} | {METHOD_LABELS[m]} | {c.budget[m]:.0f} | {c.wall_s[m]:.3g} | {_g(v)} | "
                f"{_g(c.at_sims[m])} (at {c.equal_sims:.0f}) | {_g(c.at_wall[m])} (at {c.equal_wall_s:.3g} s) |"
            )
    return L


def _p(point: TailPoint | None) -> str:
    if point is None:
        return "beyond the tail grid"
    if point.p_hat > 0:
        return f"{point.p_hat:.2g} [{point.ci_low:.2g}, {point.ci_high:.2g}] (B = {point.threshold:g} m)"
    return f"0 (< {point.ci_high:.2g}, B = {point.threshold:g} m)"


def supremum_markdown(sup: Supremum) -> list[str]:
    """The section's lines of ``theorem6.md``."""
    L = [
        "## The bound's supremum and its tail (claim 1 and the definition of b)",
        "",
        "The bound b of this report and claim 1's count of lost vehicles measure random noise and "
        "disturbance; Theorem 6 bounds the error for every admissible realisation. Per cell of the worst-case "
        f"run `{sup.worstcase_dir}` (`hovercraft-mc worst-case`): the random-draw maximum of the cell's Monte "
        "Carlo; the worst found, a lower bound on the supremum (the best of the methods the run compared: the "
        "true loop's window-max ‖e‖ for a stored admissible realisation of noise and disturbance, which "
        "`analyses.worstcase.rerun_stored` reproduces); "
        + (
            f"and, from the tail run `{sup.tail_dir}` (`hovercraft-mc tail`, subset simulation, 95 % interval), "
            "the probability that a random vehicle's window-max ‖e‖ exceeds a level B."
            if sup.tail_dir
            else "no tail run was given (`check-theorem6 --tail DIR`)."
        ),
        "",
        "| cell | random max (p99) [m] | best constant bias [m] | worst found [m] (by method) | "
        "worst / random max | worst / escape level | P(> random max) | deepest tail estimate |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in sup.cells:
        label = ", ".join(f"{k} = {v:g}" for k, v in c.values.items())
        methods = "; ".join(f"{METHOD_LABELS[m]} {v:.3g}" for m, v in c.methods.items())
        bias = f"{c.bias_best:.3g}" if math.isfinite(c.bias_best) else "—"
        ratio = c.worst_found / c.mc_max if c.mc_max > 0 else math.nan
        L.append(
            f"| {label} | {c.mc_max:.3g} ({c.mc_p99:.3g}) of {c.mc_vehicles} | {bias} | "
            f"**{c.worst_found:.3g}**" + (f" ({methods})" if methods else "") + f" | {ratio:.2f} | "
            f"{c.worst_found / c.escape:.2f} | "
            + (_p(c.tail_above(c.mc_max)) if c.tail else "—")
            + " | "
            + (_p(c.deepest()) if c.tail else "—")
            + " |"
        )
    L += _budget_lines(sup)
    worst = max((c.worst_found / c.escape for c in sup.cells), default=math.nan)
    L += [
        "",
        f"Against the adversary the error stays bounded (claim 1): the worst found is at most {worst:.2f} of the "
        "escape level init.offset + R.",
    ]
    at_max = [p.p_hat for c in sup.cells if (p := c.tail_above(c.mc_max)) is not None]
    deep = [(c, c.deepest()) for c in sup.cells if c.tail]
    if at_max and deep and all(d is not None for _, d in deep):
        below = all(d.threshold < c.worst_found for c, d in deep)
        L[-1] += (
            f" Random draws rarely reach even the random maximum: P(> random max) is {min(at_max):.2g} to "
            f"{max(at_max):.2g}. The deepest level with a positive estimate is "
            + ", ".join(f"{d.threshold:g} m (P = {d.p_hat:.2g})" for _, d in deep)
            + (
                ", below the worst found in every cell: b and the tail describe random vehicles, not the supremum of "
                "Theorem 6."
                if below
                else "."
            )
        )
    return L + [""]
