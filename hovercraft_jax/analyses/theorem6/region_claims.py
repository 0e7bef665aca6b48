"""Theorem 6 claims 5-7, about where and how fast the error settles: the Remark 7
trade-off, radius and D-feasibility, the transient.  One :class:`~.claim.Claim` each
(evaluation, note, Markdown evidence, figure name), collected by :mod:`.claims`."""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from typing import Any

import numpy as np

from .claim import Claim, ClaimOutcome
from .data import SweepData
from .definitions import Thresholds, grid_ratio
from .rules import json_float, rule_transient
from .rules_region import edge_domain, rule_dfeasibility, rule_tradeoff
from .text import ci_text, fmt, table

__all__ = ["TRADEOFF", "DFEASIBILITY", "TRANSIENT"]

# ---------------------------------------------------------------------------- claim 5


def _slice_axes(g: SweepData) -> tuple[list[float], list[float]]:
    """The noise levels and control periods of the gains study (swept or fixed)."""
    noise = list(g.study.axes.get("noise.level", [float(g.cfgs[0].noise.level)]))
    Ts = list(g.study.axes.get("run.Ts", [float(g.cfgs[0].run.Ts)]))
    return noise, Ts


def _evaluate_tradeoff(data: Mapping[str, SweepData], th: Thresholds) -> ClaimOutcome:
    g = data["gains"]
    K, Lm, R0 = (list(g.study.axes[a]) for a in ("gains.k", "gains.lam", "init.offset"))
    noise, Ts = _slice_axes(g)
    slices = []
    for lam in Lm:
        for nz in noise:
            for ts in Ts:
                conv = np.zeros((len(K), len(R0)), int)
                n = np.zeros((len(K), len(R0)), int)
                bound = []
                for a, kk in enumerate(K):
                    for c, rr in enumerate(R0):
                        i = g.cells_where(
                            {"gains.k": kk, "gains.lam": lam, "init.offset": rr, "noise.level": nz, "run.Ts": ts}
                        )[0]
                        conv[a, c], n[a, c] = int(g.converged(i).sum()), int(g.ult(i).size)
                        if c == int(np.argmin(R0)):
                            bound.append(g.all_ult(i, th))
                slices.append({"lam": lam, "noise": nz, "Ts": ts, "converged": conv, "n": n, "bound": bound})
    r5 = rule_tradeoff(K, R0, slices, th)
    ev = r5.evidence
    dom = [x for x in ev["slices"] if x["in_domain"]]
    key = (
        f"in the domain ({ev['domain']}): "
        + ", ".join(f"{r} {c}" for r, c in Counter(x["result"] for x in dom).items())
        + f"; outside: holds at {', '.join(ev['holds_outside']) or 'none'}; "
        f"fails at {', '.join(ev['fails_outside']) or 'none'}"
    )
    return ClaimOutcome(
        verdict=r5,
        method=f"Grid k × λ × r0 × noise level × Ts (start uniform in a disk of radius r0 about p_r(0)); converged = "
        f"not diverged and window-max ‖e‖ < study.converge_bound = {g.converge_bound:g} m; per slice (λ, noise, Ts) "
        f"the p90 of all vehicles (lost ones counted as +inf) from the smallest r0 and the converged fraction at the "
        f"largest r0, at the smallest against the largest k; ROA = largest r0 with ≥ {th.roa_prob:.0%} converged.",
        conditions=g.conditions(),
        key=key,
        plot=r5.evidence,
    )


def _note_tradeoff(ev: dict[str, Any]) -> str:
    return (
        "The rule compares the smallest and largest k of the grid in each slice; the ROA is censored at the largest "
        "r0 of the grid and uses disk-radius cells, not the exact initial distance. Where it fails outside the "
        f"domain ({', '.join(ev['fails_outside']) or 'nowhere'}) the larger gains raise the bound: high-gain "
        "amplification of position/velocity noise through the sampled inner loop."
    )


def _md_tradeoff(ev: dict[str, Any]) -> list[str]:
    K, R0 = ev["k"], ev["r0"]
    rows = []
    for x in ev["slices"]:
        for a, kk in enumerate(K):
            rows.append(
                [
                    f"{x['lam']:g}",
                    f"{x['noise']:g}",
                    f"{x['Ts']:g}",
                    kk,
                    *[f"{p:.3f}" for p in x["conv_prob"][a]],
                    x["roa"][a],
                    f"{fmt(x['bound_p90'][a])} {ci_text(x['bound_ci_low'][a], x['bound_ci_high'][a])}",
                    (x["result"] + (" (domain)" if x["in_domain"] else "")) if a == len(K) - 1 else "",
                ]
            )
    L = [
        f"Converged fraction (columns r0 [m]), ROA (≥ {ev['roa_prob']:.0%}) and bound (p90 of all vehicles from the "
        "smallest r0) per slice (λ, noise level, Ts) and k; the result of the slice on its last row.",
        "",
    ]
    L += table(["λ", "noise", "Ts", "k", *[f"r0={r:g}" for r in R0], "ROA [m]", "bound [m]", "trade-off"], rows)
    return L


TRADEOFF = Claim(
    number=5,
    title="Remark 7 trade-off",
    statement="Larger gains shrink the ultimate bound but shrink the region of attraction (Remark 7; MODEL.md §6.4).",
    evaluate=_evaluate_tradeoff,
    note=_note_tradeoff,
    evidence_md=_md_tradeoff,
    figure="theorem6_c5_tradeoff.png",
)

# ---------------------------------------------------------------------------- claim 6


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

# ---------------------------------------------------------------------------- claim 7


def _evaluate_transient(data: Mapping[str, SweepData], th: Thresholds) -> ClaimOutcome:
    tr = data["transient"]
    cells, plot = [], []
    for i, c in enumerate(tr.cfgs):
        tp, tt = tr.settling(i, th=th)
        lab = f"level {c.noise.level:g}, r0 {c.init.offset:g} m"
        cells.append({"label": lab, "t_pos": tp, "t_theta": tt})
        plot.append({"label": lab, "t_pos": tp.tolist(), "t_theta": tt.tolist()})
    r7 = rule_transient(cells, th)
    with_engine = []
    for i, c in enumerate(r7.evidence["cells"]):
        tp_e, tt_e = tr.settling(i, engine=True, th=th)
        with_engine.append(
            c
            | {
                "engine_factor_median_t_pos": json_float(np.median(tp_e)) if tp_e.size else None,
                "engine_factor_median_t_theta": json_float(np.median(tt_e)) if tt_e.size else None,
            }
        )
    r7 = r7.with_evidence(
        cells=with_engine,
        grid_ratio_pos=grid_ratio(tr.thresholds),
        grid_ratio_theta=grid_ratio(tr.angle_thresholds),
    )
    return ClaimOutcome(
        verdict=r7,
        method=f"Per vehicle, the settling time of ‖e‖: the last time it exceeded the smallest grid level ≥ "
        f"{th.settle_factor:g} × its own window max (mc.settling_times with factor {th.settle_factor:g} × grid "
        "ratio, on the last-exceedance grid), and the same for the orientation error θ̃ on theta_max / "
        "last_exceed_theta over DEFAULT_ANGLE_THRESHOLDS; paired difference per vehicle. The engine's "
        f"plain factor {th.settle_factor:g} (largest grid level ≤ that × bound, which can lie below the bound "
        "itself) is reported alongside.",
        conditions=tr.conditions(),
        key="; ".join(
            f"{x['label']}: median t_e {fmt(x['median_t_pos'])} s vs t_θ {fmt(x['median_t_theta'])} s"
            for x in r7.evidence["cells"]
        ),
        plot=plot,
    )


def _note_transient(ev: dict[str, Any]) -> str:
    return (
        f"With the engine's plain factor {ev['settle_factor']:g} (grid level at or below it × bound) the "
        "medians would be "
        + "; ".join(
            f"{c['label']}: t_e {fmt(c['engine_factor_median_t_pos'])} s, t_θ "
            f"{fmt(c['engine_factor_median_t_theta'])} s"
            for c in ev["cells"]
        )
        + " — inflated by grid levels below the vehicle's own bound (the angle grid's ratio is larger), hence "
        "the rounded-up reading used here."
    )


def _md_transient(ev: dict[str, Any]) -> list[str]:
    return table(
        [
            "cell",
            "n",
            "t_e median / p90 [s]",
            "t_θ median / p90 [s]",
            "median(t_e − t_θ) [s]",
            "95 % CI",
            "P(t_θ < t_e)",
            "result",
        ],
        [
            [
                c["label"],
                c["n"],
                f"{fmt(c['median_t_pos'])} / {fmt(c['p90_t_pos'])}",
                f"{fmt(c['median_t_theta'])} / {fmt(c['p90_t_theta'])}",
                c["median_diff"],
                ci_text(*c["diff_ci"]),
                c["frac_theta_first"],
                c["result"],
            ]
            for c in ev["cells"]
        ],
    )


TRANSIENT = Claim(
    number=7,
    title="Transient",
    statement="After a transient set by the initial error the error settles to its ultimate bound; the "
    "orientation error settles before the position error (Sec. 7.1.1, βKL term of eq. 39).",
    evaluate=_evaluate_transient,
    note=_note_transient,
    evidence_md=_md_transient,
    figure="theorem6_c7_transient.png",
)
