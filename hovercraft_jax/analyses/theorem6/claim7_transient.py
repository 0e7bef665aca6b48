"""Theorem 6 claim 7, the transient: after a transient set by the initial error the error
settles to its ultimate bound, the orientation error before the position error (Sec. 7.1.1,
βKL term of eq. 39).

The rule (:func:`rule_transient`; pure: paired settling times in, :class:`~.verdict.Verdict`
out), its sensitivity variants (:data:`TRANSIENT_VARIANTS`) and its registry entry
:data:`TRANSIENT` (evaluation on the transient study, note, evidence table, figure)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .claim import Claim, ClaimOutcome
from .definitions import DEFAULT, Thresholds, Variant, grid_ratio
from .sweeps import SweepData
from .text import ci_text, fmt, table
from .verdict import Verdict, bound_ci, json_float

__all__ = ["rule_transient", "TRANSIENT_VARIANTS", "TRANSIENT"]


def rule_transient(cells: Sequence[dict[str, Any]], th: Thresholds = DEFAULT) -> Verdict:
    """Claim 7.  Each cell: ``label``, ``t_pos`` and ``t_theta`` (per-vehicle settling
    times [s] of position and orientation, paired, non-diverged vehicles).

    Paired difference d = t_pos − t_theta; its ``th.transient_q`` quantile (the median by
    default) with the order-statistic ``th.conf`` interval.  A cell *supports* "orientation
    first" if the interval lies above 0, *contradicts* it if below.  Rule: *violated* if any
    cell contradicts; *supported* if every cell supports and has ≥ ``th.min_n`` vehicles; else
    inconclusive."""
    res = []
    for c in cells:
        tp, tt = np.asarray(c["t_pos"], float), np.asarray(c["t_theta"], float)
        d = tp - tt
        m, lo, hi = bound_ci(d, th, q=th.transient_q)
        r = "supports" if lo > 0 else ("contradicts" if hi < 0 else "unclear")
        res.append(
            {
                "label": c["label"],
                "n": int(d.size),
                "median_t_pos": json_float(np.median(tp)) if tp.size else None,
                "p90_t_pos": json_float(np.quantile(tp, 0.9)) if tp.size else None,
                "median_t_theta": json_float(np.median(tt)) if tt.size else None,
                "p90_t_theta": json_float(np.quantile(tt, 0.9)) if tt.size else None,
                "median_diff": json_float(m),
                "diff_ci": [json_float(lo), json_float(hi)],
                "frac_theta_first": json_float(np.mean(tt < tp)) if d.size else None,
                "result": r,
            }
        )
    rs = [r["result"] for r in res]
    if "contradicts" in rs:
        v = "violated"
    elif rs and all(r == "supports" for r in rs) and min(r["n"] for r in res) >= th.min_n:
        v = "supported"
    else:
        v = "inconclusive"
    rule = (
        f"per cell, {th.conf:.4g} order-statistic interval of the {th.transient_q:g} quantile of the paired "
        "difference t_settle(‖e‖) − t_settle(θ̃): supported if above 0 in every cell (≥ "
        f"{th.min_n} vehicles each), violated if below 0 in any cell, else inconclusive"
    )
    return Verdict(v, rule, {"cells": res, "settle_factor": th.settle_factor, "quantile": th.transient_q})


#: the sensitivity variants of claim 7 (:data:`~.claims.VARIANTS`)
TRANSIENT_VARIANTS: tuple[Variant, ...] = (
    Variant("settle_factor=1.5", {"settle_factor": 1.5}, "settling at 1.5 × the own bound"),
    Variant("settle_factor=2", {"settle_factor": 2.0}, "settling at 2 × the own bound"),
    Variant("transient_q=0.25", {"transient_q": 0.25}, "the lower quartile of t_e − t_θ must be > 0"),
)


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
