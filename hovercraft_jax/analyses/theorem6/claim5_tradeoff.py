"""Theorem 6 claim 5, the Remark 7 trade-off: larger gains shrink the ultimate bound but shrink
the region of attraction (MODEL.md §6.4), over the whole k × λ × noise × Ts grid.

A conditional verdict: the committed domain (:func:`tradeoff_domain`) is named in it;
supported inside it means the claim holds there, violated means it fails there; outside it the
slices are reported (where the claim holds and where it does not), not scored.

The rule (:func:`rule_tradeoff`, with :func:`region_of_attraction`; pure: counts and samples
in, :class:`~.verdict.Verdict` out), its sensitivity variants (:data:`TRADEOFF_VARIANTS`) and its
registry entry :data:`TRADEOFF` (evaluation on the gains study, note, evidence table, figure)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ...mc.stats import clopper_pearson_interval
from .claim import Claim, ClaimOutcome
from .definitions import DEFAULT, Thresholds, Variant
from .sweeps import SweepData
from .text import ci_text, fmt, table
from .verdict import Verdict, bound_ci, json_float, significantly_below

__all__ = ["region_of_attraction", "tradeoff_domain", "rule_tradeoff", "TRADEOFF_VARIANTS", "TRADEOFF"]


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
    out = [_tradeoff_slice(s, K, R, far, th) for s in slices]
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
        "holds_outside": _outside_slices(out, holds=True),
        "fails_outside": _outside_slices(out, holds=False),
    }
    return Verdict(v, _tradeoff_rule_text(K, R, far, th), ev, domain=tradeoff_domain(th))


def _tradeoff_slice(s: dict[str, Any], K: np.ndarray, R: np.ndarray, far: int, th: Thresholds) -> dict[str, Any]:
    """One slice (λ, noise, Ts) of claim 5, the smallest k against the largest: the converged
    fractions and ROA [m] per k, the bound per k with its interval, whether the bound shrinks or
    grows, whether the converged fraction at the largest r0 (index ``far``) grows, and the
    slice's ``result`` (holds, contradicted or unclear) and whether it lies in the domain."""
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
    return {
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


def _outside_slices(out: Sequence[dict[str, Any]], *, holds: bool) -> list[str]:
    """The slices outside the domain where the trade-off holds (``holds``) or does not, as
    ``λ=… noise=… Ts=…`` labels (reported, not scored)."""
    return [
        f"λ={x['lam']:g} noise={x['noise']:g} Ts={x['Ts']:g}"
        for x in out
        if not x["in_domain"] and (x["result"] == "holds") == holds
    ]


def _tradeoff_rule_text(K: np.ndarray, R: np.ndarray, far: int, th: Thresholds) -> str:
    """The rule of claim 5 in words, with its grid ends and thresholds."""
    return (
        f"per slice (λ, noise, Ts), k = {K[0]:g} against k = {K[-1]:g}: holds if the p90 of all vehicles from the "
        f"smallest r0 is significantly ({th.conf:.4g} order-statistic intervals) and materially (> "
        f"{th.material:.0%}) lower at the larger k and the converged fraction at r0 = {R[far]:g} m is not "
        "significantly higher; contradicted if the bound is significantly higher or that fraction is; violated "
        f"if contradicted in a slice of the domain ({tradeoff_domain(th)}), supported if it holds in every one, "
        "else inconclusive; slices outside the domain are reported"
    )


#: the sensitivity variants of claim 5 (:data:`~.claims.VARIANTS`)
TRADEOFF_VARIANTS: tuple[Variant, ...] = (
    Variant("domain λ ≤ 2", {"tradeoff_domain_lam": 2.0}, "every slice in the domain"),
    Variant("domain λ ≤ 0.5", {"tradeoff_domain_lam": 0.5}, "a smaller domain"),
    Variant("q_bound=0.5", {"q_bound": 0.5}, "the median bound"),
    Variant("roa_prob=0.95", {"roa_prob": 0.95}, "ROA at 95 % convergence"),
)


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
