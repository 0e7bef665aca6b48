"""Theorem 6 claim 4, the smallness condition: the result holds only for noise and disturbance
small relative to the thrust authority U1 = F/m; past some level a* the bound breaks down
(MODEL.md §6.3).

The rule (:func:`rule_smallness`, one reference; pure: counts in, :class:`~.verdict.Verdict`
out), its sensitivity variants (:data:`SMALLNESS_VARIANTS`) and its registry entry
:data:`SMALLNESS` (evaluation per radius, note, evidence table, figure)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ...core.params import VehicleParams
from ...mc.breakdown import breakdown_level
from .claim import Claim, ClaimOutcome
from .definitions import DEFAULT, Thresholds, Variant
from .sweeps import SweepData
from .text import fmt, table
from .verdict import Verdict, bound_ci, combine_verdicts, json_float

__all__ = ["rule_smallness", "SMALLNESS_VARIANTS", "SMALLNESS"]


def rule_smallness(
    levels: Sequence[float],
    converged: Sequence[int],
    lost: Sequence[int],
    n: Sequence[int],
    p90: Sequence[float],
    *,
    U1: float,
    label: str = "",
    th: Thresholds = DEFAULT,
) -> Verdict:
    """Claim 4 for one reference, as a prediction with committed constants.

    Per level [level units: m/s², m, rad ... as the level scales noise and disturbance]:
    ``converged``, ``lost`` of ``n`` vehicles and the p90 [m] of the window-max error over all
    vehicles (reported).  Each level is *intact*, *broken* or *undecided* by
    :func:`hovercraft_jax.mc.breakdown.level_state` (fewer than ``break_converged`` converge;
    the ``lost`` variant: the same with the vehicles not lost against
    ``1 − break_lost``); a* = the smallest broken level.  Prediction:
    every level ≤ ``c_lo``·U1 is intact and a* ≤ ``c_hi``·U1.  Rule: *violated* if a level ≤
    ``c_lo``·U1 is broken, or every level ≤ ``c_hi``·U1 is intact while the grid reaches
    ``c_hi``·U1; *supported* if the prediction holds; else inconclusive (undecided levels, or
    a grid that reaches neither bound)."""
    lv = np.asarray(levels, float)
    if th.breakdown_by == "lost":  # broken when at least break_lost are lost: fewer than 1 - break_lost kept
        kept = [int(m) - int(x) for x, m in zip(lost, n, strict=True)]
        bd = breakdown_level(lv, kept, n, prob=1.0 - th.break_lost, conf=th.conf)
    else:
        bd = breakdown_level(lv, converged, n, prob=th.break_converged, conf=th.conf)
    states, a_star = bd.states, bd.a_star
    tol = 1 + 1e-9
    low = [i for i in range(lv.size) if lv[i] <= th.c_lo * U1 * tol]
    high = [i for i in range(lv.size) if lv[i] <= th.c_hi * U1 * tol]
    low_bad = any(states[i] == "broken" for i in low)
    low_ok = bool(low) and all(states[i] == "intact" for i in low)
    high_ok = any(states[i] == "broken" for i in high)
    high_bad = bool(lv.max() >= th.c_hi * U1 / tol) and all(states[i] == "intact" for i in high)
    ev = {
        "label": label,
        "levels": lv.tolist(),
        "n": [int(x) for x in n],
        "p90": [json_float(x) for x in p90],
        "lost_frac": [json_float(x / m) if m else None for x, m in zip(lost, n, strict=True)],
        "converged_frac": [json_float(x / m) if m else None for x, m in zip(converged, n, strict=True)],
        "states": list(states),
        "a_star": a_star,
        "a_star_over_U1": json_float(a_star / U1) if a_star is not None else None,
        "c_lo_U1": th.c_lo * U1,
        "c_hi_U1": th.c_hi * U1,
        "breakdown_by": th.breakdown_by,
        "U1": U1,
    }
    if low_bad or high_bad:
        v = "violated"
    elif low_ok and high_ok:
        v = "supported"
    else:
        v = "inconclusive"
    what = (
        f"fewer than {th.break_converged:.0%} converge"
        if th.breakdown_by != "lost"
        else f"at least {th.break_lost:.0%} are lost"
    )
    rule = (
        f"a level is broken when {what} (two-sided {th.conf:.4g} Clopper–Pearson interval entirely on that side; "
        f"intact when entirely on the other); supported if every level ≤ {th.c_lo:g} U1 is intact and some level "
        f"≤ {th.c_hi:g} U1 is broken; violated if a level ≤ {th.c_lo:g} U1 is broken or every level ≤ {th.c_hi:g} "
        "U1 is intact; else inconclusive"
    )
    return Verdict(v, rule, ev)


#: the sensitivity variants of claim 4 (:data:`~.claims.VARIANTS`)
SMALLNESS_VARIANTS: tuple[Variant, ...] = (
    Variant("breakdown by escape", {"breakdown_by": "lost"}, "breakdown = lost fraction ≥ 1 % (previous rule)"),
    Variant("break_converged=0.5", {"break_converged": 0.5}, "broken when fewer than half converge"),
    Variant("c_lo=0.3", {"c_lo": 0.3}, "the bound must hold up to 0.3 U1"),
    Variant("c_lo=0.1", {"c_lo": 0.1}, "the bound must hold up to 0.1 U1"),
)


def _evaluate_smallness(data: Mapping[str, SweepData], th: Thresholds) -> ClaimOutcome:
    U1 = float(VehicleParams().U1_fwd)
    sm = data["smallness"]
    radii = list(sm.study.axes["reference.radius"])
    levels = list(sm.study.axes["level"])
    subs: list[Verdict] = []
    for R in radii:
        idx = [sm.cells_where({"reference.radius": R, "noise.level": a})[0] for a in levels]
        r = rule_smallness(
            levels,
            [int(sm.converged(i).sum()) for i in idx],
            [int(sm.lost(i, th).sum()) for i in idx],
            [int(sm.ult(i).size) for i in idx],
            [bound_ci(sm.all_ult(i, th), th)[0] for i in idx],
            U1=U1,
            label=f"R = {R:g} m",
            th=th,
        )
        subs.append(r.with_evidence(diverged_frac=[float(sm.diverged(i).mean()) for i in idx]))
    verdict = Verdict(
        combine_verdicts([s.verdict for s in subs]),
        subs[0].rule + "; per radius, combined: violated if any, supported if all",
        {"per_radius": [s.evidence | {"verdict": s.verdict} for s in subs], "U1": U1},
    )
    return ClaimOutcome(
        verdict=verdict,
        method="Common level a of noise and constant disturbance from 0.05 to beyond U1 = F/m; per level the converged "
        f"fraction (window-max ‖e‖ < study.converge_bound = {sm.converge_bound:g} m) with its Clopper–Pearson "
        "interval, "
        "the lost fraction and the p90 over all vehicles; the breakdown level a* (the definition the sweep figures use "
        "too) against the committed range [c_lo, c_hi]·U1, per radius.",
        conditions=sm.conditions(),
        key="; ".join(
            f"R={R:g}: a*={fmt(s.evidence['a_star'])} ({fmt(s.evidence['a_star_over_U1'])} U1)"
            for R, s in zip(radii, subs, strict=True)
        )
        + f"; predicted in ({th.c_lo:g}, {th.c_hi:g}] U1",
        plot=[s.evidence for s in subs],
    )


def _note_smallness(ev: dict[str, Any]) -> str:
    per = ev["per_radius"]
    max_div = max(max(e["diverged_frac"]) for e in per)
    return (
        "a* lies between the last intact level and a* itself on this grid. Largest diverged fraction (‖e‖ > cap) "
        "at any "
        f"level: {fmt(max_div)}; past a* the vehicles mostly stay bounded but far from the path (escape or idle), so "
        "the breakdown is of the bound, not of boundedness."
    )


def _md_smallness(ev: dict[str, Any]) -> list[str]:
    L: list[str] = []
    for e in ev["per_radius"]:
        L.append(
            f"*{e['label']}* — a* = {fmt(e['a_star'])} (a*/U1 = {fmt(e['a_star_over_U1'])}; predicted: intact up to "
            f"{e['c_lo_U1']:g}, broken by {e['c_hi_U1']:g}; breakdown by {e['breakdown_by']}), sub-verdict "
            f"**{e['verdict']}**"
        )
        L.append("")
        L += table(
            ["level", "n", "converged", "lost", "p90 all [m]", "state"],
            list(zip(e["levels"], e["n"], e["converged_frac"], e["lost_frac"], e["p90"], e["states"], strict=True)),
        )
        L.append("")
    return L


SMALLNESS = Claim(
    number=4,
    title="Smallness condition",
    statement="The result holds only for noise and disturbance small relative to the thrust "
    "authority U1 = F/m; past some level a* the bound breaks down (MODEL.md §6.3).",
    evaluate=_evaluate_smallness,
    note=_note_smallness,
    evidence_md=_md_smallness,
    figure="theorem6_c4_smallness.png",
)
