"""Theorem 6 claim 6, radius and D-feasibility: at fixed speed a smaller radius shrinks the
D-feasibility margin (eq. 10) and the error bound grows; D-feasibility is sufficient, not
necessary (Sec. 7.1.2-7.1.3, Figs. 9-12; MODEL.md §6, §2).  Every speed is scored.

A conditional verdict: the committed domain (:func:`edge_domain`, near the edge of
D-feasibility) is named in it; outside it each speed's trend is reported, not scored.

The rule (:func:`rule_dfeasibility`; pure: per-cell samples in, :class:`~.verdict.Verdict` out),
its sensitivity variants (:data:`DFEASIBILITY_VARIANTS`) and its registry entry
:data:`DFEASIBILITY` (evaluation on the circles and the figure-eight, note, evidence table,
figure)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ...mc.stats import spearman
from .claim import Claim, ClaimOutcome
from .definitions import DEFAULT, Thresholds, Variant
from .sweeps import SweepData
from .text import ci_text, fmt, table
from .verdict import Verdict, bound_ci, json_float, significantly_below

__all__ = ["edge_domain", "rule_dfeasibility", "DFEASIBILITY_VARIANTS", "DFEASIBILITY"]


def edge_domain(th: Thresholds = DEFAULT) -> str:
    """The committed domain of claim 6, in words."""
    return f"D-margin < {th.edge_zone:g}"


def rule_dfeasibility(cells: Sequence[dict[str, Any]], th: Thresholds = DEFAULT) -> Verdict:
    """Claim 6.  Each cell: ``label``, ``speed`` [m/s] (None for non-circles), ``radius`` [m],
    ``d_margin``, ``f_margin``, ``ult`` (all vehicles, lost as +inf, m), ``conv`` and ``lost``
    (fractions).

    Every speed is scored: its D-feasible circles with margin below ``edge_zone`` (the
    committed domain, near the edge), ordered by margin, must show a bound that does not fall
    toward the edge: *contradicted* if some cell's bound is significantly and materially below
    that of a cell of larger margin; *holds* if none is and the smallest-margin cell's bound lies
    significantly above the largest-margin one's (needs ≥ 2 cells in the zone); else unclear.  A
    speed with fewer than 2 D-feasible circles in the zone is outside the domain: its trend
    (Spearman ρ of margin vs p90 over all its D-feasible circles, and the same pair test over
    them) is reported, where the bound rises toward the edge and where it does not.  Rule:
    *violated* if contradicted at some speed; *supported* if it holds at every speed with ≥ 2
    cells in the zone (at least one); else inconclusive.  Feasible, not D-feasible cells that
    converge with probability ≥ ``roa_prob`` (D-feasibility sufficient, not necessary) are
    reported."""
    out_cells = [_bound_cell(c, th) for c in cells]
    speeds = sorted({c["speed"] for c in out_cells if c["speed"] is not None})
    per_speed = [_speed_trend(v, out_cells, th) for v in speeds]
    outside = [c for c in out_cells if c["d_margin"] <= 0]
    conv_outside = [c for c in outside if c["f_margin"] > 0 and c["conv"] >= th.roa_prob]
    for c in out_cells:
        del c["_b"]
    ev = {
        "cells": out_cells,
        "per_speed": per_speed,
        "domain": edge_domain(th),
        "not_d_feasible": len(outside),
        "converged_outside": [c["label"] for c in conv_outside],
        "conservative": bool(conv_outside),
    }
    scored = [p["result"] for p in per_speed if p["scored"]]
    if "contradicted" in scored:
        verdict = "violated"
    elif scored and all(r == "holds" for r in scored):
        verdict = "supported"
    else:
        verdict = "inconclusive"
    return Verdict(verdict, _dfeasibility_rule_text(th), ev, domain=edge_domain(th))


def _bound_cell(c: dict[str, Any], th: Thresholds) -> dict[str, Any]:
    """One cell of claim 6 as reported: its description, the p90 [m] of all its vehicles with
    the interval, its vehicle count and, under ``_b``, the (estimate, low, high) the pair tests
    read (removed before the evidence is returned)."""
    e, lo, hi = bound_ci(c["ult"], th)
    return {k: c[k] for k in ("label", "speed", "radius", "d_margin", "f_margin", "conv", "lost")} | {
        "p90": json_float(e),
        "ci": [json_float(lo), json_float(hi)],
        "n": int(np.size(c["ult"])),
        "_b": (e, lo, hi),
    }


def _edge_trend(cs: list[dict[str, Any]], th: Thresholds) -> tuple[str, list[dict[str, Any]]]:
    """The pair test over the cells ``cs`` (ascending margin): contradicted, with every pair
    whose bound falls significantly and materially toward the edge; holds if none does and the
    edge bound lies significantly above the far one; else unclear."""
    falls = [
        {"edge": a["radius"], "far": b["radius"], "p90_edge": a["p90"], "p90_far": b["p90"]}
        for i, a in enumerate(cs)
        for b in cs[i + 1 :]
        if significantly_below(a["_b"], b["_b"], th.material)
    ]
    if falls:
        return "contradicted", falls
    if len(cs) >= 2 and significantly_below(cs[-1]["_b"], cs[0]["_b"], 0.0):
        return "holds", falls
    return "unclear", falls


def _speed_trend(v: float, out_cells: list[dict[str, Any]], th: Thresholds) -> dict[str, Any]:
    """Speed ``v`` [m/s] of claim 6: its D-feasible circles (by margin) and those in the edge zone;
    scored by :func:`_edge_trend` over the zone with ≥ 2 cells there, else outside the domain
    with the trend over all its D-feasible circles reported; with the margin–p90 Spearman ρ and
    the bounds at its smallest and largest margin."""
    feas = sorted([c for c in out_cells if c["speed"] == v and c["d_margin"] > 0], key=lambda c: c["d_margin"])
    zone = [c for c in feas if c["d_margin"] < th.edge_zone]
    info: dict[str, Any] = {
        "speed": v,
        "d_feasible": len(feas),
        "in_zone": len(zone),
        "spearman_margin_p90": json_float(spearman([c["d_margin"] for c in feas], [c["p90"] for c in feas]))
        if len(feas) >= 3
        else None,
    }
    if feas:
        info |= {
            "edge_radius": feas[0]["radius"],
            "edge_margin": feas[0]["d_margin"],
            "edge_p90": feas[0]["p90"],
            "far_radius": feas[-1]["radius"],
            "far_margin": feas[-1]["d_margin"],
            "far_p90": feas[-1]["p90"],
        }
    if len(zone) >= 2:
        res, falls = _edge_trend(zone, th)
        return info | {"scored": True, "result": res, "falls_toward_edge": falls}
    res, falls = _edge_trend(feas, th) if len(feas) >= 2 else ("n/a", [])
    return info | {
        "scored": False,
        "result": "outside domain",
        "trend_over_d_feasible": res,
        "falls_toward_edge": falls,
    }


def _dfeasibility_rule_text(th: Thresholds) -> str:
    """The rule of claim 6 in words, with its thresholds."""
    return (
        f"at every speed, over its D-feasible circles with {edge_domain(th)} ordered by margin (p90 of all vehicles, "
        f"{th.conf:.4g} order-statistic intervals): contradicted if a cell's bound is significantly and materially "
        f"(> {th.material:.0%}) below that of a cell with a larger margin, holds if not and the smallest-margin "
        "bound is significantly above the largest-margin one; violated if contradicted at any speed, supported if "
        "it holds at every speed with ≥ 2 cells in the domain, else inconclusive; speeds with fewer are reported"
    )


#: the sensitivity variants of claim 6 (:data:`~.claims.VARIANTS`)
DFEASIBILITY_VARIANTS: tuple[Variant, ...] = (
    Variant("edge_zone=0.1", {"edge_zone": 0.1}, "a narrower edge zone"),
    Variant("edge_zone=0.3", {"edge_zone": 0.3}, "a wider edge zone"),
    Variant("edge_zone=1", {"edge_zone": 1.0}, "every D-feasible radius (every speed scored)"),
    Variant("q_bound=0.5", {"q_bound": 0.5}, "the median bound"),
)


def _cell6(
    d: SweepData, i: int, label: str, speed: float | None, radius: float | None, th: Thresholds
) -> dict[str, Any]:
    return {
        "label": label,
        "speed": speed,
        "radius": radius,
        "d_margin": float(d.d_margin[i]),
        "f_margin": float(d.f_margin[i]),
        "ult": d.all_ult(i, th),
        "conv": float(d.converged(i).mean()),
        "lost": float(d.lost(i, th).mean()),
    }


def _evaluate_dfeasibility(data: Mapping[str, SweepData], th: Thresholds) -> ClaimOutcome:
    rs, li = data["radius_speed"], data["lissajous"]
    cells = [
        _cell6(
            rs, i, f"circle R={c.reference.radius:g} v={c.reference.speed:g}", c.reference.speed, c.reference.radius, th
        )
        for i, c in enumerate(rs.cfgs)
    ] + [
        _cell6(li, i, f"figure-eight wx={c.reference.wx:g} wy={c.reference.wy:g}", None, None, th)
        for i, c in enumerate(li.cfgs)
    ]
    r6 = rule_dfeasibility(cells, th)
    ev = r6.evidence
    key = (
        "; ".join(
            f"v={p['speed']:g}: "
            + (p["result"] if p["scored"] else f"outside ({p['in_zone']} in zone; trend {p['trend_over_d_feasible']})")
            + (
                f", ρ(margin, p90) = {fmt(p['spearman_margin_p90'])}"
                if p.get("spearman_margin_p90") is not None
                else ""
            )
            for p in ev["per_speed"]
        )
        + f"; {len(ev['converged_outside'])} of {ev['not_d_feasible']} non-D-feasible cells converge "
        f"≥ {th.roa_prob:.0%}"
    )
    return ClaimOutcome(
        verdict=r6,
        method="Circles over radius × speed and the figure-eight of Sec. 7.1.3 (and faster variants) at level 0.05; "
        "per cell the D-feasibility margin (eq. 10) and feasibility margin of the nominal reference, the p90 of all "
        "vehicles (order-statistic interval), the converged fraction (window-max ‖e‖ < study.converge_bound = "
        f"{rs.converge_bound:g} m) and the lost fraction; every speed scored in the committed domain "
        f"{edge_domain(th)}.",
        conditions={"circles": rs.conditions(), "figure_eight": li.conditions()},
        key=key,
        plot=ev["cells"],
    )


def _note_dfeasibility(ev: dict[str, Any]) -> str:
    out = [p for p in ev["per_speed"] if not p["scored"] and p.get("edge_p90") is not None]
    return f"Scored only inside {ev['domain']}. " + " ".join(
        f"At v={p['speed']:g} m/s (smallest margin {fmt(p['edge_margin'])}) the bound "
        + ("falls" if p["falls_toward_edge"] else "does not fall")
        + f" as the radius shrinks (p90 {fmt(p['edge_p90'])} m at R={p['edge_radius']:g} vs {fmt(p['far_p90'])} m at "
        f"R={p['far_radius']:g}; Spearman ρ(margin, p90) = {fmt(p['spearman_margin_p90'])}): far from the edge a "
        "smaller "
        "radius does not raise the bound."
        for p in out
    )


def _md_dfeasibility(ev: dict[str, Any]) -> list[str]:
    L = table(
        ["cell", "D-margin", "feas. margin", "p90 [m]", "interval", "converged", "lost"],
        [
            [c["label"], c["d_margin"], c["f_margin"], c["p90"], ci_text(*c["ci"]), c["conv"], c["lost"]]
            for c in ev["cells"]
        ],
    )
    L.append("")
    for p in ev["per_speed"]:
        head = f"- v = {p['speed']:g} m/s: {p['d_feasible']} D-feasible radii, {p['in_zone']} in {ev['domain']}"
        if p["scored"]:
            L.append(f"{head}: **{p['result']}**" + _falls(p))
        else:
            L.append(
                f"{head}: outside the domain; trend over its D-feasible radii: {p['trend_over_d_feasible']}" + _falls(p)
            )
    L.append(
        f"- not D-feasible cells: {ev['not_d_feasible']}; converging ≥ 99 % outside the D-feasible set: "
        f"{', '.join(ev['converged_outside']) or 'none'} (reported: D-feasibility is sufficient, not necessary)"
    )
    return L


def _falls(p: dict[str, Any]) -> str:
    f = p["falls_toward_edge"]
    if not f:
        return ""
    return (
        " (bound lower at the smaller margin: "
        + ", ".join(f"R={x['edge']:g} {fmt(x['p90_edge'])} m < R={x['far']:g} {fmt(x['p90_far'])} m" for x in f[:4])
        + (", ..." if len(f) > 4 else "")
        + ")"
    )


DFEASIBILITY = Claim(
    number=6,
    title="Radius and D-feasibility",
    statement="At fixed speed a smaller radius shrinks the D-feasibility margin (eq. 10) and "
    "the error bound grows; D-feasibility is sufficient, not necessary: the controller still converges on "
    "some feasible but not D-feasible references (Sec. 7.1.2-7.1.3, Figs. 9-12; MODEL.md §6, §2).",
    evaluate=_evaluate_dfeasibility,
    note=_note_dfeasibility,
    evidence_md=_md_dfeasibility,
    figure="theorem6_c6_dfeasibility.png",
)
