"""Theorem 6 checker: sequential sampling to a decision (``check-theorem6 --quick``).

The quick check runs the full run's cells, durations and windows, with fewer vehicles: at look
j of :data:`~.definitions.QUICK_PLAN` every cell of a sub-study holds its first
``fractions[j]`` × (full count) vehicles of the fixed per-vehicle key stream (so they are the
full run's first vehicles, bit for bit), and each undecided claim is evaluated at the
thresholds with ``spend[j]`` of every error probability (Bonferroni: over all looks together
the stated confidences hold).  A claim is decided at the first look where its verdict is not
inconclusive; a sub-study grows only while a claim that reads it is undecided; at the last
look an undecided claim stays inconclusive (budget reached).  Nothing is written to disk
here: the per-vehicle results stay in memory.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numpy as np

from ...study.build import cell_margin
from ...study.parse import Study
from ...study.sweep import run_cell_config
from .claim import Claim
from .claims import CLAIMS, ClaimResult, evaluate_claim
from .data import SweepData, sweep_data
from .definitions import CLAIM_STUDIES, DEFAULT, QUICK_PLAN, SequentialPlan, Thresholds

__all__ = ["SequentialRun", "run_sequential"]


@dataclass(frozen=True)
class SequentialRun:
    """The outcome of :func:`run_sequential`: each claim's result (with ``sequential`` set), the
    sub-sweeps as they stood at the end, the vehicle-runs used and those of the full run, and
    the wall time [s] of each sub-study's simulations."""

    results: dict[int, ClaimResult]
    data: dict[str, SweepData]
    runs_used: int
    runs_full: int
    sweep_wall_s: dict[str, float]


def _append(old: dict[str, np.ndarray] | None, new: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return dict(new) if old is None else {k: np.concatenate([old[k], new[k]]) for k in new}


def _round_chunk(plan: SequentialPlan, full: int) -> int:
    """The chunk that every round of a sub-study of ``full`` vehicles fills exactly (the gcd of the
    rounds' sizes), so all its rounds share one compiled program."""
    sizes = [min(full, plan.vehicles(j, full)) for j in range(len(plan.fractions))]
    return math.gcd(*[b - a for a, b in zip([0, *sizes[:-1]], sizes, strict=True) if b > a])


def run_sequential(
    studies: Mapping[str, Study],
    *,
    plan: SequentialPlan = QUICK_PLAN,
    claims: tuple[Claim, ...] = CLAIMS,
    base: Thresholds = DEFAULT,
    log: Callable[[str], None] | None = None,
) -> SequentialRun:
    """Run the sub-studies in the looks of ``plan`` until every claim of ``claims`` is decided or the
    last look is reached (see the module docstring); returns the :class:`SequentialRun`."""
    cells: dict[str, list[dict[str, np.ndarray] | None]] = {n: [None] * len(s.cells()) for n, s in studies.items()}
    have = dict.fromkeys(studies, 0)
    margins = {n: np.array([cell_margin(c, s.settings) for c in s.cells()]) for n, s in studies.items()}
    wall = dict.fromkeys(studies, 0.0)
    undecided = [c for c in claims]
    results: dict[int, ClaimResult] = {}
    data: dict[str, SweepData] = {}
    for j in range(len(plan.fractions)):
        need = [n for n in studies if any(n in CLAIM_STUDIES[c.number] for c in undecided)]
        for name in need:
            st = studies[name]
            full = int(st.settings.vehicles)
            target = min(full, plan.vehicles(j, full))
            if target <= have[name]:
                continue
            t0 = time.perf_counter()
            chunk = _round_chunk(plan, full)  # one chunk shape per sub-study: one compilation
            for i, cfg in enumerate(st.cells()):
                res = run_cell_config(st, i, cfg, chunk=chunk, vehicles=target - have[name], start=have[name])
                if res is None:  # pragma: no cover - no stop() is passed
                    raise RuntimeError(f"sweep {name} did not complete")
                cells[name][i] = _append(cells[name][i], {k: v for k, v in res.items() if k != "trace"})
            wall[name] += time.perf_counter() - t0
            have[name] = target
            if log:
                log(f"look {j + 1}/{len(plan.fractions)}: {name} at {target} of {full} vehicles per cell")
        data = {
            n: sweep_data(n, studies[n], [c for c in cells[n] if c is not None], margins[n], wall_s=wall[n])
            for n in studies
            if have[n]
        }
        last = j == len(plan.fractions) - 1
        for c in list(undecided):
            r = evaluate_claim(c, data, base=base, spend=plan.spend[j])
            if r.outcome.verdict.verdict == "inconclusive" and not last:
                continue
            runs = sum(data[n].runs for n in CLAIM_STUDIES[c.number])
            full_runs = sum(
                len(studies[n].cells()) * int(studies[n].settings.vehicles) for n in CLAIM_STUDIES[c.number]
            )
            spent = base.spent(plan.spend[j])
            decided = r.outcome.verdict.verdict != "inconclusive"
            why = (
                f"decided at look {j + 1} of {len(plan.fractions)} ({plan.fractions[j]:.0%} of the vehicles; "
                f"intervals at {spent.conf:.4g}, Clopper–Pearson bound at {spent.cp_conf:.4g})"
                if decided
                else f"budget reached: still inconclusive at the last look ({plan.fractions[j]:.0%} of the vehicles)"
            )
            results[c.number] = replace(
                r,
                sequential={
                    "look": j + 1,
                    "looks": len(plan.fractions),
                    "fraction": plan.fractions[j],
                    "spend": plan.spend[j],
                    "runs": runs,
                    "runs_full": full_runs,
                    "decided": decided,
                    "why": why,
                },
            )
            undecided.remove(c)
        if not undecided:
            break
    used = sum(have[n] * len(studies[n].cells()) for n in studies)
    full_total = sum(int(s.settings.vehicles) * len(s.cells()) for s in studies.values())
    return SequentialRun(
        results={c.number: results[c.number] for c in claims},
        data=data,
        runs_used=used,
        runs_full=full_total,
        sweep_wall_s=wall,
    )
