"""Theorem 6 claims 5-7, about where and how fast the error settles: the Remark 7
trade-off, radius and D-feasibility, the transient.  One :class:`~.claim.Claim` each
(evaluation, note, Markdown evidence, figure name), collected by :mod:`.claims`."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ...mc.stats import rng_from_seed
from .claim import Claim, ClaimOutcome
from .data import SweepData
from .definitions import CONVERGED_REL, CONVERGED_ULT, EDGE_MARGIN, ROA_PROB, SETTLE_FACTOR, grid_ratio
from .rules import json_float, rule_dfeasibility, rule_tradeoff, rule_transient
from .text import ci_text, fmt, table

__all__ = ["TRADEOFF", "DFEASIBILITY", "TRANSIENT"]

# ---------------------------------------------------------------------------- claim 5


def _evaluate_tradeoff(data: Mapping[str, SweepData]) -> ClaimOutcome:
    g = data["gains"]
    K, Lm, R0 = (list(g.study.axes[a]) for a in ("gains.k", "gains.lam", "init.offset"))
    cp = np.zeros((len(K), len(Lm), len(R0)))
    bs: list[list[np.ndarray]] = []
    for a, kk in enumerate(K):
        row = []
        for b, ll in enumerate(Lm):
            for c, rr in enumerate(R0):
                i = g.cells_where({"gains.k": kk, "gains.lam": ll, "init.offset": rr})[0]
                cp[a, b, c] = g.converged(i).mean()
            i0 = g.cells_where({"gains.k": kk, "gains.lam": ll, "init.offset": min(R0)})[0]
            row.append(g.ult(i0)[g.converged(i0)])
        bs.append(row)
    r5 = rule_tradeoff(K, Lm, R0, cp, bs, rng=rng_from_seed(g.seed, 5))
    ev = r5.evidence
    key = "; ".join(
        f"λ={ll:g} {res}: k {K[0]:g}→{K[-1]:g}: ROA {ev['roa'][0][j]:g}→{ev['roa'][-1][j]:g} m, b "
        f"{fmt(ev['bound_p90'][0][j])}→{fmt(ev['bound_p90'][-1][j])} m"
        for j, (ll, res) in enumerate(zip(Lm, ev["tradeoff_in_k_per_lam"], strict=False))
    )
    # convergence of the untrimmed ult distribution (bimodality evidence for the threshold)
    allult = np.concatenate([g.ult(i)[~g.diverged(i)] for i in range(len(g.cfgs))])
    r5 = r5.with_evidence(
        ult_histogram_counts={
            "<0.2": int((allult < 0.2).sum()),
            "0.2-0.3": int(((allult >= 0.2) & (allult < 0.3)).sum()),
            "0.3-0.5": int(((allult >= 0.3) & (allult < 0.5)).sum()),
            ">=0.5": int((allult >= 0.5).sum()),
        }
    )
    return ClaimOutcome(
        verdict=r5,
        method=f"Grid k × λ × r0 (start uniform in a disk of radius r0 about p_r(0)); converged = not diverged "
        f"and window-max ‖e‖ < {CONVERGED_ULT} m (= min(0.5 m, R/2) at R = 2 m); convergence probability per cell; "
        f"ROA = largest r0 with probability ≥ {ROA_PROB:.0%}; bound = p90 of converged vehicles at the smallest r0.",
        conditions=g.conditions(),
        key=key,
        plot=r5.evidence,
    )


def _note_tradeoff(ev: dict[str, Any]) -> str:
    parts = [f"λ={lam:g}: {r}" for lam, r in zip(ev["lam"], ev["tradeoff_in_k_per_lam"], strict=False)]
    return (
        "Per-λ outcome of the k test: " + ", ".join(parts) + ". The rule compares only the smallest and largest "
        "k of the grid; the ROA is censored at the largest r0 of the grid and uses disk-radius cells, not the "
        "exact initial distance."
    )


def _md_tradeoff(ev: dict[str, Any]) -> list[str]:
    K, Lm, R0 = ev["k"], ev["lam"], ev["r0"]
    L = [
        f"Convergence probability (rows k, λ; columns r0 [m]); ROA = largest r0 with ≥ {ev['roa_prob']:.0%}; "
        "bound = p90 of converged vehicles at the smallest r0.",
        "",
    ]
    rows = []
    for a, kk in enumerate(K):
        for b, ll in enumerate(Lm):
            rows.append(
                [
                    kk,
                    ll,
                    *[f"{p:.3f}" for p in ev["conv_prob"][a][b]],
                    ev["roa"][a][b],
                    f"{fmt(ev['bound_p90'][a][b])} {ci_text(ev['bound_ci_low'][a][b], ev['bound_ci_high'][a][b])}",
                ]
            )
    L += table(["k", "λ", *[f"r0={r:g}" for r in R0], "ROA [m]", "bound [m]"], rows)
    L.append("")
    L.append(
        f"Trade-off in k per λ ({', '.join(f'{x:g}' for x in Lm)}): {ev['tradeoff_in_k_per_lam']}; "
        f"in λ per k: {ev['tradeoff_in_lam_per_k']}. Distribution of window-max ‖e‖ of all non-diverged "
        f"vehicles (threshold check): {ev['ult_histogram_counts']}."
    )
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


def _cell6(d: SweepData, i: int, label: str, speed: float | None, radius: float | None) -> dict[str, Any]:
    return {
        "label": label,
        "speed": speed,
        "radius": radius,
        "d_margin": float(d.d_margin[i]),
        "f_margin": float(d.f_margin[i]),
        "ult": d.kept_ult(i),
        "conv": float(d.converged(i).mean()),
        "lost": float(d.lost(i).mean()),
    }


def _evaluate_dfeasibility(data: Mapping[str, SweepData]) -> ClaimOutcome:
    rs, li = data["radius_speed"], data["lissajous"]
    cells = [
        _cell6(rs, i, f"circle R={c.reference.radius:g} v={c.reference.speed:g}", c.reference.speed, c.reference.radius)
        for i, c in enumerate(rs.cfgs)
    ] + [
        _cell6(li, i, f"figure-eight wx={c.reference.wx:g} wy={c.reference.wy:g}", None, None)
        for i, c in enumerate(li.cfgs)
    ]
    r6 = rule_dfeasibility(cells, rng=rng_from_seed(rs.seed, 6))
    ev = r6.evidence
    key = (
        f"{len(ev['converged_outside'])} of {ev['not_d_feasible']} non-D-feasible cells converge "
        f"≥ {100 * ROA_PROB:g} %; edge test: "
        + "; ".join(
            f"v={p['speed']:g}: {p['result']}"
            + (f" (edge p90 {fmt(p['edge_p90'])} vs {fmt(p['far_p90'])} m)" if "edge_p90" in p else "")
            + (
                f", ρ(margin, p90) = {fmt(p['spearman_margin_p90'])}"
                if p.get("spearman_margin_p90") is not None
                else ""
            )
            for p in ev["per_speed"]
        )
    )
    return ClaimOutcome(
        verdict=r6,
        method="Circles over radius × speed and the figure-eight of Sec. 7.1.3 (and faster variants) at level 0.05; "
        "per cell the D-feasibility margin (eq. 10) and feasibility margin of the nominal reference, the "
        "p90 bound (bootstrap CI), the convergence probability (window-max ‖e‖ < "
        f"min({CONVERGED_ULT} m, {CONVERGED_REL:g} R)) and the lost fraction.",
        conditions={"circles": rs.conditions(), "figure_eight": li.conditions()},
        key=key,
        plot=ev["cells"],
    )


def _note_dfeasibility(ev: dict[str, Any]) -> str:
    ns = [p for p in ev["per_speed"] if p["result"] == "n/a" and p.get("spearman_margin_p90") is not None]
    return f"The edge test is scored only where the D-feasible set reaches margin < {EDGE_MARGIN:g}. " + " ".join(
        f"At v={p['speed']:g} m/s (smallest margin {fmt(p['edge_margin'])}) the bound moves with "
        f"the margin with Spearman ρ = {fmt(p['spearman_margin_p90'])} (p90 "
        f"{fmt(p['edge_p90'])} m at R={p['edge_radius']:g} vs {fmt(p['far_p90'])} m at "
        f"R={p['far_radius']:g}), i.e. far from the edge a smaller radius does not raise the bound."
        for p in ns
    )


def _md_dfeasibility(ev: dict[str, Any]) -> list[str]:
    L = table(
        ["cell", "D-margin", "feas. margin", "p90 [m]", "95 % CI", "converged", "lost"],
        [
            [c["label"], c["d_margin"], c["f_margin"], c["p90"], ci_text(*c["ci"]), c["conv"], c["lost"]]
            for c in ev["cells"]
        ],
    )
    L.append("")
    for p in ev["per_speed"]:
        if p["result"] == "n/a" and "edge_radius" not in p:
            L.append(f"- v = {p['speed']:g} m/s: {p['cells']} D-feasible radii: not tested ({p['why']})")
        elif p["result"] == "n/a":
            L.append(
                f"- v = {p['speed']:g} m/s: not scored ({p['why']}): R = {p['edge_radius']:g} m (margin "
                f"{fmt(p['edge_margin'])}) p90 {fmt(p['edge_p90'])} m vs R = {p['far_radius']:g} m (margin "
                f"{fmt(p['far_margin'])}) p90 {fmt(p['far_p90'])} m; Spearman(margin, p90) = "
                f"{fmt(p['spearman_margin_p90'])}"
            )
        else:
            L.append(
                f"- v = {p['speed']:g} m/s: edge R = {p['edge_radius']:g} m (margin {fmt(p['edge_margin'])}) "
                f"p90 {fmt(p['edge_p90'])} m vs far R = {p['far_radius']:g} m (margin {fmt(p['far_margin'])}) "
                f"p90 {fmt(p['far_p90'])} m → {p['result']}; Spearman(margin, p90) = "
                f"{fmt(p['spearman_margin_p90'])}"
            )
    L.append(
        f"- not D-feasible cells: {ev['not_d_feasible']}; converging ≥ {100 * ROA_PROB:g} % outside the "
        "D-feasible set: "
        f"{', '.join(ev['converged_outside']) or 'none'}"
    )
    return L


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


def _evaluate_transient(data: Mapping[str, SweepData]) -> ClaimOutcome:
    tr = data["transient"]
    cells, plot = [], []
    for i, c in enumerate(tr.cfgs):
        tp, tt = tr.settling(i)
        lab = f"level {c.noise.level:g}, r0 {c.init.offset:g} m"
        cells.append({"label": lab, "t_pos": tp, "t_theta": tt})
        plot.append({"label": lab, "t_pos": tp.tolist(), "t_theta": tt.tolist()})
    r7 = rule_transient(cells, rng=rng_from_seed(tr.seed, 7))
    with_engine = []
    for i, c in enumerate(r7.evidence["cells"]):
        tp_e, tt_e = tr.settling(i, engine=True)
        with_engine.append(
            c
            | {
                "engine_factor_1.1_median_t_pos": json_float(np.median(tp_e)) if tp_e.size else None,
                "engine_factor_1.1_median_t_theta": json_float(np.median(tt_e)) if tt_e.size else None,
            }
        )
    r7 = r7.with_evidence(
        cells=with_engine,
        grid_ratio_pos=grid_ratio(tr.arrays["thresholds"]),
        grid_ratio_theta=grid_ratio(tr.arrays["angle_thresholds"]),
    )
    return ClaimOutcome(
        verdict=r7,
        method=f"Per vehicle, the settling time of ‖e‖: the last time it exceeded the smallest grid level ≥ "
        f"{SETTLE_FACTOR} × its own window max (montecarlo.settling_times with factor {SETTLE_FACTOR} × grid "
        "ratio, on the last-exceedance grid), and the same for the orientation error θ̃ on theta_max / "
        "last_exceed_theta over DEFAULT_ANGLE_THRESHOLDS; paired difference per vehicle. The engine's "
        f"plain factor {SETTLE_FACTOR} (largest grid level ≤ 1.1 × bound, which can lie below the bound "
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
        f"With the engine's plain factor {SETTLE_FACTOR} (grid level at or below {SETTLE_FACTOR} × bound) the "
        "medians would be "
        + "; ".join(
            f"{c['label']}: t_e {fmt(c['engine_factor_1.1_median_t_pos'])} s, t_θ "
            f"{fmt(c['engine_factor_1.1_median_t_theta'])} s"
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
