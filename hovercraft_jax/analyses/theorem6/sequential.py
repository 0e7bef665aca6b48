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
from typing import Any

import numpy as np

from ...study.build import cell_margin
from ...study.parse import Study, input_files
from ...study.run_folder import input_hashes
from ...study.sweep import run_cell_config
from .claim import Claim
from .claims import CLAIMS, ClaimResult, evaluate_claim
from .definitions import CLAIM_STUDIES, DEFAULT, QUICK_PLAN, SequentialPlan, Thresholds
from .sweeps import SweepData, sweep_data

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


def _look(study: Study, chunk: int, have: int, target: int, executor: Any) -> list[dict[str, np.ndarray]]:
    """Vehicles ``have .. target - 1`` of every cell of ``study``: here, one cell after another, or
    with ``executor`` as its tasks, all cells at once (its workers get the study's input files,
    checked against their SHA-256)."""
    if executor is not None:
        setup = executor.setup(study, input_hashes(input_files(study)))
        parts = [(i, have, target - have) for i in range(len(study.cells()))]
        return executor.run_blocks(setup, parts, chunk=chunk)
    out = []
    for i, cfg in enumerate(study.cells()):
        res = run_cell_config(study, i, cfg, chunk=chunk, vehicles=target - have, start=have)
        if res is None:  # pragma: no cover - no stop() is passed
            raise RuntimeError(f"sweep {study.settings.name} did not complete")
        out.append(res)
    return out


def run_sequential(
    studies: Mapping[str, Study],
    *,
    plan: SequentialPlan = QUICK_PLAN,
    claims: tuple[Claim, ...] = CLAIMS,
    base: Thresholds = DEFAULT,
    log: Callable[[str], None] | None = None,
    executor: Any = None,
) -> SequentialRun:
    """Run the sub-studies in the looks of ``plan`` until every claim of ``claims`` is decided or the
    last look is reached (see the module docstring); returns the :class:`SequentialRun`.
    ``executor``: each look's cells of a sub-study run as its tasks, all at once
    (:meth:`~hovercraft_jax.study.cluster.DaskExecutor.run_blocks`: the same vehicles, bit for bit)."""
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
            wall[name] += _grow(st, cells[name], have[name], target, plan, executor)
            have[name] = target
            if log:
                log(f"look {j + 1}/{len(plan.fractions)}: {name} at {target} of {full} vehicles per cell")
        data = {
            n: sweep_data(n, studies[n], [c for c in cells[n] if c is not None], margins[n], wall_s=wall[n])
            for n in studies
            if have[n]
        }
        for c in list(undecided):
            r = _decide(c, data, studies, plan, j, base)
            if r is not None:
                results[c.number] = r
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


def _grow(
    study: Study,
    cells: list[dict[str, np.ndarray] | None],
    have: int,
    target: int,
    plan: SequentialPlan,
    executor: Any,
) -> float:
    """One look's growth of a sub-study: vehicles ``have .. target - 1`` of every cell appended to
    ``cells`` (in place; the trace is not kept); returns the wall time [s] it took."""
    t0 = time.perf_counter()
    chunk = _round_chunk(plan, int(study.settings.vehicles))  # one chunk shape per sub-study: one compilation
    for i, res in enumerate(_look(study, chunk, have, target, executor)):
        cells[i] = _append(cells[i], {k: v for k, v in res.items() if k != "trace"})
    return time.perf_counter() - t0


def _decide(
    claim: Claim,
    data: Mapping[str, SweepData],
    studies: Mapping[str, Study],
    plan: SequentialPlan,
    j: int,
    base: Thresholds,
) -> ClaimResult | None:
    """``claim`` at look ``j`` (thresholds spent by ``plan.spend[j]``): its result with
    ``sequential`` set (the look, the vehicle-runs its sub-studies used and would use in the
    full run, why it stopped) once decided or at the last look; None while it stays
    inconclusive before the last look."""
    r = evaluate_claim(claim, data, base=base, spend=plan.spend[j])
    last = j == len(plan.fractions) - 1
    if r.outcome.verdict.verdict == "inconclusive" and not last:
        return None
    names = CLAIM_STUDIES[claim.number]
    runs = sum(data[n].runs for n in names)
    full_runs = sum(len(studies[n].cells()) * int(studies[n].settings.vehicles) for n in names)
    spent = base.spent(plan.spend[j])
    decided = r.outcome.verdict.verdict != "inconclusive"
    why = (
        f"decided at look {j + 1} of {len(plan.fractions)} ({plan.fractions[j]:.0%} of the vehicles; "
        f"intervals at {spent.conf:.4g}, Clopper–Pearson bound at {spent.cp_conf:.4g})"
        if decided
        else f"budget reached: still inconclusive at the last look ({plan.fractions[j]:.0%} of the vehicles)"
    )
    return replace(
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
