"""Theorem 6 claims 1-4, about the ultimate bound: boundedness, monotone in the level,
vanishing floor, smallness condition.  One :class:`~.claim.Claim` each (evaluation,
note, Markdown evidence, figure name), collected by :mod:`.claims`."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from ...core.params import VehicleParams
from ...mc.stats import clopper_pearson_lower, zero_failure_certificate
from .claim import Claim, ClaimOutcome
from .data import SweepData
from .definitions import Thresholds
from .rules import Verdict, bound_ci, combine_verdicts, json_float, rule_boundedness, rule_monotone
from .rules_bound import rule_floor, rule_smallness
from .text import ci_text, fmt, ratio_text, table

__all__ = ["BOUNDEDNESS", "LEVEL", "FLOOR", "SMALLNESS"]

# ---------------------------------------------------------------------------- claim 1


def _evaluate_boundedness(data: Mapping[str, SweepData], th: Thresholds) -> ClaimOutcome:
    rs = data["radius_speed"]
    feas = [i for i in range(len(rs.cfgs)) if rs.d_margin[i] > 0]
    lost = [int(rs.lost(i, th).sum()) for i in feas]
    n = [int(rs.ult(i).size) for i in feas]
    per_cell = [
        {
            "radius": rs.cfgs[i].reference.radius,
            "speed": rs.cfgs[i].reference.speed,
            "d_margin": json_float(rs.d_margin[i]),
            "lost": lost[k],
            "n": n[k],
            "max_ult": json_float(rs.ult(i).max()),
            "escape_level": rs.escape_level(i, th),
        }
        for k, i in enumerate(feas)
    ]
    lower_cp = json_float(clopper_pearson_lower(sum(lost), max(sum(n), 1), th.cp_conf)) if sum(n) else None
    cert = zero_failure_certificate(sum(n), 0.95) if sum(n) and not sum(lost) else None
    r1 = rule_boundedness(lost, n, th).with_evidence(
        per_cell=per_cell,
        lower_cp=lower_cp,
        certificate=None if cert is None else dataclasses.asdict(cert) | {"text": cert.text("lost")},
    )
    cells = range(len(rs.cfgs))
    plot = {
        "speed": [rs.cfgs[i].reference.speed for i in cells],
        "radius": [rs.cfgs[i].reference.radius for i in cells],
        "d_margin": rs.d_margin.tolist(),
        "max_ult": [float(rs.ult(i).max()) for i in cells],
        "p99": [float(np.quantile(rs.ult(i), 0.99)) for i in cells],
        "escape": [rs.escape_level(i, th) for i in cells],
        "lost": [int(rs.lost(i, th).sum()) for i in cells],
    }
    return ClaimOutcome(
        verdict=r1,
        method="Pool every D-feasible cell (margin > 0) of the radius × speed sweep at level 0.05; count lost "
        f"vehicles (diverged, or window-max ‖e‖ ≥ init.offset + {th.escape_size:g} × radius); one-sided "
        f"{th.cp_conf:.4g} Clopper–Pearson upper bound on the lost fraction; where none is lost, the zero-failure "
        "certificate at 95 % and the runs the next decade would need.",
        conditions=rs.conditions() | {"d_feasible_cells": len(feas)},
        key=f"{sum(lost)} lost of {sum(n)} runs; {th.cp_conf:.4g} upper bound {fmt(r1.evidence['cp_upper'])}"
        + (f"; {cert.text('lost')}" if cert is not None else ""),
        plot=plot,
    )


def _note_boundedness(ev: dict[str, Any]) -> str:
    return (
        f"Tested at the paper's level 0.05 with starts within 0.5 m and default gains only; the bound "
        f"{fmt(ev['cp_upper'])} is on the lost fraction of these conditions, not of all gains or starts "
        "(claim 5 shows far starts with large gains getting stuck)."
        + (f" Zero-failure certificate: {ev['certificate']['text']}." if ev.get("certificate") else "")
    )


def _md_boundedness(ev: dict[str, Any]) -> list[str]:
    return [
        f"{ev['lost']} lost of {ev['runs']} runs in {ev['cells']} D-feasible cells; observed fraction "
        f"{fmt(ev['fraction'])}; one-sided {ev['cp_conf']:.0%} Clopper–Pearson upper bound "
        f"**{ev['cp_upper']:.3g}** (tolerance {ev['tolerance']:g}).",
        "",
        *table(
            ["v [m/s]", "R [m]", "D-margin", "lost / n", "max ‖e‖ window [m]", "escape level [m]"],
            [
                [c["speed"], c["radius"], c["d_margin"], f"{c['lost']} / {c['n']}", c["max_ult"], c["escape_level"]]
                for c in ev["per_cell"]
            ],
        ),
    ]


BOUNDEDNESS = Claim(
    number=1,
    title="Boundedness",
    statement="Every run on a D-feasible reference with bounded initial error and small noise and "
    "disturbance stays bounded: no vehicle diverges or escapes (MODEL.md §6.1, eq. 39).",
    evaluate=_evaluate_boundedness,
    note=_note_boundedness,
    evidence_md=_md_boundedness,
    figure="theorem6_c1_boundedness.png",
)

# ---------------------------------------------------------------------------- claim 2

_FAMILIES = {"both": "noise + disturbance", "noise": "noise alone", "dist": "disturbance alone"}


def _evaluate_level(data: Mapping[str, SweepData], th: Thresholds) -> ClaimOutcome:
    subs: dict[str, Verdict] = {}
    for mode, key in (("both", "level"), ("noise", "noise.level"), ("dist", "disturbance.level")):
        d = data[f"level_{mode}"]
        axis = "noise.level" if key == "level" else key
        lv = [float(c.get(axis)) for c in d.cfgs]
        samples = [d.kept_ult(i, th) for i in range(len(d.cfgs))]
        r = rule_monotone(lv, samples, th)
        subs[mode] = r.with_evidence(lost=[int(d.lost(i, th).sum()) for i in range(len(d.cfgs))])
    verdict = Verdict(
        combine_verdicts([s.verdict for s in subs.values()]),
        "per family (noise + disturbance, noise alone, disturbance alone): "
        + subs["both"].rule
        + "; overall: violated if any family is, supported if all are",
        {m: s.evidence | {"verdict": s.verdict} for m, s in subs.items()},
    )
    nd = sum(len(s.evidence["significant_decreases"]) for s in subs.values())
    both = subs["both"].evidence
    return ClaimOutcome(
        verdict=verdict,
        method=f"Per level, the {th.q_bound:g} quantile of the window-max ‖e‖ over the non-lost vehicles with its "
        f"distribution-free order-statistic {th.conf:.4g} interval; isotonic (non-decreasing) fit with "
        "scipy.optimize.isotonic_regression; every level pair tested for a significant decrease.",
        conditions={m: data[f"level_{m}"].conditions() for m in subs},
        key=f"{nd} significant decrease(s); b({both['levels'][-1]:g})/b({both['levels'][0]:g}) = "
        f"{ratio_text(both['p90'])} (noise + disturbance)",
        plot={m: s.evidence for m, s in subs.items()},
    )


def _note_level(ev: dict[str, Any]) -> str:
    return (
        "b is the p90 of the measured window-max error, an estimate of the tightest bound for these draws, not "
        "the theorem's γK; 'supported' means no level pair shows a significant and material decrease."
    )


def _md_level(ev: dict[str, Any]) -> list[str]:
    L: list[str] = []
    for mode, e in ev.items():
        L.append(
            f"*{_FAMILIES[mode]}* "
            f"— sub-verdict **{e['verdict']}**, max |p90 − isotonic| = {fmt(e['max_isotonic_residual'])} m, "
            f"significant decreases: {len(e['significant_decreases'])}"
        )
        L.append("")
        L += table(
            ["level", "n", f"q{e['q_bound']:g} [m]", "interval", "isotonic [m]", "lost"],
            [
                [a, n, p, ci_text(lo, hi), iso, lo_]
                for a, n, p, lo, hi, iso, lo_ in zip(
                    e["levels"], e["n"], e["p90"], e["ci_low"], e["ci_high"], e["isotonic"], e["lost"], strict=True
                )
            ],
        )
        for p in e["significant_decreases"][:10]:
            L.append(
                f"- decrease: level {p['low_level']:g} → {p['high_level']:g}: p90 {fmt(p['b_low'])} → "
                f"{fmt(p['b_high'])} m (CIs {ci_text(*p['ci_low'])} vs {ci_text(*p['ci_high'])})"
            )
        L.append("")
    return L


LEVEL = Claim(
    number=2,
    title="Ultimate bound non-decreasing in the level",
    statement="After the transient ‖e‖ stays below a bound "
    "b(δ̄, ν̄, ε) that is non-decreasing in the noise/disturbance level (eq. 39: γK(ε + δ̄ + ν̄), "
    "γK of class K), for noise and disturbance together and for each alone (MODEL.md §6.2).",
    evaluate=_evaluate_level,
    note=_note_level,
    evidence_md=_md_level,
    figure="theorem6_c2_level.png",
)

# ---------------------------------------------------------------------------- claim 3


def _evaluate_floor(data: Mapping[str, SweepData], th: Thresholds) -> ClaimOutcome:
    lb = data["level_both"]
    fl = data["floor"]
    Ts = list(fl.study.axes["run.Ts"])
    eps = list(fl.study.axes["gains.eps"])
    fs = [[fl.kept_ult(fl.cells_where({"run.Ts": t, "gains.eps": e})[0], th) for e in eps] for t in Ts]
    lv = [float(c.noise.level) for c in lb.cfgs]
    lam = float(fl.cfgs[0].gains.lam)
    if any(abs(float(c.gains.lam) - lam) > 1e-12 for c in fl.cfgs):
        raise ValueError("claim 3: the floor study must keep gains.lam fixed")
    U1 = float(VehicleParams().U1_fwd)
    r3 = rule_floor(lv, [lb.kept_ult(i, th) for i in range(len(lb.cfgs))], Ts, eps, fs, lam=lam, U1=U1, th=th)
    ev = r3.evidence
    return ClaimOutcome(
        verdict=r3,
        method="(F) the noise-free bound (p90, order-statistic interval) on a grid of ε (hysteresis half-width of "
        "eq. 19, εθ fixed) × Ts (control period) against the committed envelope floor_k (ε + U1·Ts)/λ; (A) b(a) of the "
        "noise + disturbance level sweep at the smallest positive level against b(0) and b(a_nom).",
        conditions={"level_sweep": lb.conditions(), "floor_grid": fl.conditions()},
        key=f"floor ≤ {fmt(ev['max_floor_over_envelope'])} × envelope "
        f"({len(ev['cells_above_envelope'])} cell(s) above), "
        f"b(0) = {fmt(ev['b0'])} m; excess over b(0) at a = {fmt(ev['smallest_positive_level'])}: "
        f"{fmt(ev['excess_smallest'])} m vs {fmt(ev['excess_nominal'])} m at a = {ev['nominal_level']:g} "
        f"(approach {ev['approach']})",
        plot=ev,
    )


def _note_floor(ev: dict[str, Any]) -> str:
    steps = "; ".join(
        f"{d['axis']} {d['from']:g}→{d['to']:g} at "
        + (f"Ts={d['Ts']:g}" if d["axis"] == "eps" else f"ε={d['eps']:g}")
        + f": {fmt(d['b_from'])}→{fmt(d['b_to'])} m"
        for d in ev["significant_decreases"]
    )
    base = (
        "The envelope (ε + U1·Ts)/λ is an upper bound of the class-K form eq. (39) allows, not the floor itself; "
        "the floor lies below it everywhere it is stated to."
    )
    if not steps:
        return base
    return base + f" The floor is not monotone in ε or Ts ({steps}); a class-K bound does not require it to be."


def _md_floor(ev: dict[str, Any]) -> list[str]:
    L = [
        f"(A) Level sweep: b(0) = {fmt(ev['b0'])} m, b({fmt(ev['smallest_positive_level'])}) = "
        f"{fmt(ev['b_smallest_positive'])} m, b({ev['nominal_level']:g}) = {fmt(ev['b_nominal'])} m; excess over the "
        f"floor {fmt(ev['excess_smallest'])} m vs {fmt(ev['excess_nominal'])} m → **{ev['approach']}**"
        + ("" if ev["approach_applicable"] else " (grid does not reach a small enough level)")
        + ".",
        "",
        f"(F) Noise-free floor p90 [m] with its interval, / envelope (ε + U1·Ts)/λ [m] (rows Ts [s], columns ε [m/s]; "
        f"λ = {ev['lam']:g} 1/s, U1 = {ev['U1']:g} m/s²) → **{ev['floor']}**:",
        "",
    ]
    L += table(
        ["Ts \\ ε", *[f"{e:g}" for e in ev["eps"]]],
        [
            [
                f"{t:g}",
                *[f"{fmt(v)} {ci_text(lo, hi)} / {fmt(g)}" for v, lo, hi, g in zip(row, rl, rh, gr, strict=True)],
            ]
            for t, row, rl, rh, gr in zip(
                ev["Ts"], ev["floor_p90"], ev["floor_ci_low"], ev["floor_ci_high"], ev["envelope"], strict=True
            )
        ],
    )
    L += [
        "",
        "Non-monotone steps of the floor (significantly and materially lower at the larger ε or Ts; reported):",
        "",
    ]
    for d in ev["significant_decreases"] or []:
        fixed = f"Ts = {d['Ts']:g} s" if d["axis"] == "eps" else f"ε = {d['eps']:g} m/s"
        L.append(f"- {d['axis']} {d['from']:g} → {d['to']:g} at {fixed}: {fmt(d['b_from'])} → {fmt(d['b_to'])} m")
    if not ev["significant_decreases"]:
        L.append("- none")
    return L


FLOOR = Claim(
    number=3,
    title="Vanishing floor",
    statement="As the noise and disturbance vanish the bound tends to a small floor set by the "
    "hysteresis width ε and the sampling period Ts, the residual error of the discrete actuation "
    "(MODEL.md §6.2; γK(ε) in eq. 39).",
    evaluate=_evaluate_floor,
    note=_note_floor,
    evidence_md=_md_floor,
    figure="theorem6_c3_floor.png",
)

# ---------------------------------------------------------------------------- claim 4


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
