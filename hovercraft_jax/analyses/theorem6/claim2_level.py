"""Theorem 6 claim 2, the ultimate bound non-decreasing in the noise/disturbance level (eq. 39:
γK(ε + δ̄ + ν̄), γK of class K; MODEL.md §6.2).

The rule (:func:`rule_monotone`, one family of levels; pure: samples in,
:class:`~.verdict.Verdict` out), its sensitivity variants (:data:`LEVEL_VARIANTS`) and its
registry entry :data:`LEVEL` (evaluation on the three level sweeps, note, evidence table, figure)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ...mc.stats import isotonic_fit
from .claim import Claim, ClaimOutcome
from .definitions import DEFAULT, Thresholds, Variant
from .sweeps import SweepData
from .text import ci_text, fmt, ratio_text, table
from .verdict import Verdict, bound_ci, combine_verdicts, json_float, significantly_below

__all__ = ["rule_monotone", "LEVEL_VARIANTS", "LEVEL"]


def rule_monotone(levels: Sequence[float], samples: Sequence[np.ndarray], th: Thresholds = DEFAULT) -> Verdict:
    """Claim 2 for one family of levels.  ``samples[i]``: per-vehicle ``ult`` [m] of
    the non-lost vehicles at level ``levels[i]`` (strictly increasing).

    b(a) = the ``th.q_bound`` quantile with its order-statistic ``th.conf`` interval per level;
    isotonic (non-decreasing) fit of the estimates.  A pair (a_i < a_j) is a *significant
    decrease* when the interval of b(a_j) lies entirely below that of b(a_i) and b(a_j) <
    (1 − ``th.material``) b(a_i).  Rule: *violated* if any such pair exists; *supported* if
    none and every level has ≥ ``th.min_n`` vehicles; else inconclusive.
    """
    lv = np.asarray(levels, dtype=float)
    if lv.size < 2 or np.any(np.diff(lv) <= 0):
        raise ValueError("rule_monotone: need >= 2 strictly increasing levels")
    b = [bound_ci(s, th) for s in samples]
    ns = [int(np.size(s)) for s in samples]
    est_a = np.asarray([x[0] for x in b])
    finite = np.isfinite(est_a)
    iso = np.full_like(est_a, np.nan)
    if finite.any():
        iso[finite] = isotonic_fit(est_a[finite])
    pairs = [
        {
            "low_level": float(lv[i]),
            "high_level": float(lv[j]),
            "b_low": json_float(b[i][0]),
            "b_high": json_float(b[j][0]),
            "ci_low": [json_float(b[i][1]), json_float(b[i][2])],
            "ci_high": [json_float(b[j][1]), json_float(b[j][2])],
        }
        for i in range(lv.size)
        for j in range(i + 1, lv.size)
        if significantly_below(b[j], b[i], th.material)
    ]
    resid = np.nanmax(np.abs(est_a - iso)) if finite.any() else float("nan")
    ev = {
        "levels": lv.tolist(),
        "n": ns,
        "p90": [json_float(x[0]) for x in b],
        "ci_low": [json_float(x[1]) for x in b],
        "ci_high": [json_float(x[2]) for x in b],
        "isotonic": [json_float(v) for v in iso],
        "max_isotonic_residual": json_float(resid),
        "significant_decreases": pairs,
        "q_bound": th.q_bound,
    }
    if pairs:
        v = "violated"
    elif min(ns) >= th.min_n and finite.all():
        v = "supported"
    else:
        v = "inconclusive"
    rule = (
        f"violated if for some levels a_i < a_j the {th.conf:.4g} order-statistic interval of b(a_j) (the "
        f"{th.q_bound:g} quantile) lies entirely below that of b(a_i) and b(a_j) < {1 - th.material:g} b(a_i); "
        f"supported if no such pair and every level has ≥ {th.min_n} vehicles; else inconclusive"
    )
    return Verdict(v, rule, ev)


#: the sensitivity variants of claim 2 (:data:`~.claims.VARIANTS`)
LEVEL_VARIANTS: tuple[Variant, ...] = (
    Variant("material=0", {"material": 0.0}, "any significant decrease counts"),
    Variant("q_bound=0.5", {"q_bound": 0.5}, "the median instead of the p90"),
    Variant("conf=0.9", {"conf": 0.9}, "90 % intervals"),
    Variant("q_bound=0.99", {"q_bound": 0.99}, "the p99"),
)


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
