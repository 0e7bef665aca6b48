"""Theorem 6 checker: the rules of claims 5 (the Remark 7 trade-off over the whole k × λ ×
noise × Ts grid) and 6 (radius and D-feasibility, every speed scored).  Both give conditional
verdicts: the committed domain of :class:`~.definitions.Thresholds` is named in the verdict;
supported inside it means the claim holds there, violated means it fails there; outside it the
results are reported (where the claim holds and where it does not), not scored."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ...mc.stats import clopper_pearson_interval, spearman
from .definitions import DEFAULT, Thresholds
from .rules import Verdict, bound_ci, json_float, significantly_below

__all__ = ["region_of_attraction", "tradeoff_domain", "rule_tradeoff", "edge_domain", "rule_dfeasibility"]


def region_of_attraction(r0: Sequence[float], conv_prob: Sequence[float], *, prob: float = DEFAULT.roa_prob) -> float:
    """Largest initial-offset radius r0 [m] of the grid such that every r0' ≤ r0 has
    convergence probability ≥ ``prob`` (0 if the smallest already fails)."""
    r = np.asarray(r0, float)
    p = np.asarray(conv_prob, float)
    best = 0.0
    for i in np.argsort(r):
        if not p[i] >= prob:
            break
        best = float(r[i])
    return best


def tradeoff_domain(th: Thresholds = DEFAULT) -> str:
    """The committed domain of claim 5, in words."""
    return f"noise-free slices or λ ≤ {th.tradeoff_domain_lam:g} 1/s"


def rule_tradeoff(
    k: Sequence[float], r0: Sequence[float], slices: Sequence[dict[str, Any]], th: Thresholds = DEFAULT
) -> Verdict:
    """Claim 5 (Remark 7) over every slice of the grid.  ``k`` [s/m] and ``r0`` [m]: the gain and
    start-offset axes; each slice: ``lam`` [1/s], ``noise`` (level), ``Ts`` [s], ``converged`` and
    ``n`` (arrays (k, r0) of counts), ``bound`` (per k: ``ult`` [m] of *all* vehicles from the
    smallest r0, lost ones as +inf).

    Per slice, k_min against k_max: the bound b (p90, order-statistic interval) *shrinks* if
    b(k_max) is significantly and materially below b(k_min), *grows* if the reverse; the
    region of attraction *grows* if the converged fraction at the largest r0 is significantly
    higher at k_max (disjoint two-sided Clopper–Pearson intervals).  The trade-off *holds* if
    the bound shrinks and the region does not grow; it is *contradicted* if the bound grows
    or the region grows; else unclear.  The ROA (largest r0 with convergence ≥ ``roa_prob``
    there and below) is reported.  Rule: *violated* if contradicted in a slice of the committed
    domain (:func:`tradeoff_domain`); *supported* if it holds in every slice of the domain (≥
    ``min_n`` vehicles per cell); else inconclusive.  Slices outside the domain are reported."""
    K, R = np.asarray(k, float), np.asarray(r0, float)
    if K.size < 2:
        raise ValueError("rule_tradeoff: need >= 2 values of k")
    far = int(np.argmax(R))
    out = []
    for s in slices:
        conv, n = np.asarray(s["converged"], int), np.asarray(s["n"], int)
        with np.errstate(invalid="ignore", divide="ignore"):
            prob = conv / n
        roa = [region_of_attraction(R, prob[i], prob=th.roa_prob) for i in range(K.size)]
        b = [bound_ci(x, th) for x in s["bound"]]
        lo_k, hi_k = 0, K.size - 1
        shrink = significantly_below(b[hi_k], b[lo_k], th.material)
        grow = significantly_below(b[lo_k], b[hi_k], th.material)
        c_lo = clopper_pearson_interval(int(conv[lo_k, far]), int(n[lo_k, far]), th.conf)
        c_hi = clopper_pearson_interval(int(conv[hi_k, far]), int(n[hi_k, far]), th.conf)
        roa_grows = bool(c_hi[0] > c_lo[1])
        roa_shrinks = bool(c_hi[1] < c_lo[0]) or roa[hi_k] < roa[lo_k]
        result = "contradicted" if (grow or roa_grows) else ("holds" if shrink else "unclear")
        in_domain = bool(float(s["noise"]) == 0.0 or float(s["lam"]) <= th.tradeoff_domain_lam * (1 + 1e-12))
        out.append(
            {
                "lam": float(s["lam"]),
                "noise": float(s["noise"]),
                "Ts": float(s["Ts"]),
                "in_domain": in_domain,
                "conv_prob": prob.tolist(),
                "roa": roa,
                "bound_p90": [json_float(x[0]) for x in b],
                "bound_ci_low": [json_float(x[1]) for x in b],
                "bound_ci_high": [json_float(x[2]) for x in b],
                "bound_shrinks": shrink,
                "bound_grows": grow,
                "roa_grows": roa_grows,
                "roa_shrinks": roa_shrinks,
                "min_n": int(n.min()),
                "result": result,
            }
        )
    dom = [x for x in out if x["in_domain"]]
    if any(x["result"] == "contradicted" for x in dom):
        v = "violated"
    elif dom and all(x["result"] == "holds" for x in dom) and min(x["min_n"] for x in dom) >= th.min_n:
        v = "supported"
    else:
        v = "inconclusive"
    ev = {
        "k": K.tolist(),
        "r0": R.tolist(),
        "slices": out,
        "roa_prob": th.roa_prob,
        "domain": tradeoff_domain(th),
        "holds_outside": [
            f"λ={x['lam']:g} noise={x['noise']:g} Ts={x['Ts']:g}"
            for x in out
            if not x["in_domain"] and x["result"] == "holds"
        ],
        "fails_outside": [
            f"λ={x['lam']:g} noise={x['noise']:g} Ts={x['Ts']:g}"
            for x in out
            if not x["in_domain"] and x["result"] != "holds"
        ],
    }
    rule = (
        f"per slice (λ, noise, Ts), k = {K[0]:g} against k = {K[-1]:g}: holds if the p90 of all vehicles from the "
        f"smallest r0 is significantly ({th.conf:.4g} order-statistic intervals) and materially (> "
        f"{th.material:.0%}) lower at the larger k and the converged fraction at r0 = {R[far]:g} m is not "
        "significantly higher; contradicted if the bound is significantly higher or that fraction is; violated "
        f"if contradicted in a slice of the domain ({tradeoff_domain(th)}), supported if it holds in every one, "
        "else inconclusive; slices outside the domain are reported"
    )
    return Verdict(v, rule, ev, domain=tradeoff_domain(th))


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
    out_cells = []
    for c in cells:
        e, lo, hi = bound_ci(c["ult"], th)
        out_cells.append(
            {k: c[k] for k in ("label", "speed", "radius", "d_margin", "f_margin", "conv", "lost")}
            | {
                "p90": json_float(e),
                "ci": [json_float(lo), json_float(hi)],
                "n": int(np.size(c["ult"])),
                "_b": (e, lo, hi),
            }
        )

    def trend(cs: list[dict[str, Any]]) -> tuple[str, list[dict[str, Any]]]:
        """Pair test over ``cs`` (ascending margin)."""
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

    per_speed = []
    for v in sorted({c["speed"] for c in out_cells if c["speed"] is not None}):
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
            res, falls = trend(zone)
            per_speed.append(info | {"scored": True, "result": res, "falls_toward_edge": falls})
        else:
            res, falls = trend(feas) if len(feas) >= 2 else ("n/a", [])
            per_speed.append(
                info
                | {
                    "scored": False,
                    "result": "outside domain",
                    "trend_over_d_feasible": res,
                    "falls_toward_edge": falls,
                }
            )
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
    rule = (
        f"at every speed, over its D-feasible circles with {edge_domain(th)} ordered by margin (p90 of all vehicles, "
        f"{th.conf:.4g} order-statistic intervals): contradicted if a cell's bound is significantly and materially "
        f"(> {th.material:.0%}) below that of a cell with a larger margin, holds if not and the smallest-margin "
        "bound is significantly above the largest-margin one; violated if contradicted at any speed, supported if "
        "it holds at every speed with ≥ 2 cells in the domain, else inconclusive; speeds with fewer are reported"
    )
    return Verdict(verdict, rule, ev, domain=edge_domain(th))
