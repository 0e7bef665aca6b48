"""Theorem 6 checker: the verdict rules.

Each ``rule_*`` is a pure function of metric arrays (NumPy in) that returns a
:class:`Verdict`: one of :data:`~.definitions.VERDICTS`, the rule that produced it
(stated in words) and the evidence (a JSON-ready dict).  The rules can be tested on
synthetic data (e.g. a bound that decreases with the level gives ``violated``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ...mc.stats import bootstrap_quantile_ci, clopper_pearson_upper, isotonic_fit, spearman
from .definitions import (
    BOUNDED_TOL,
    BREAK_JUMP,
    BREAK_LOST,
    CONF,
    CP_CONF,
    EDGE_MARGIN,
    MATERIAL,
    MIN_N,
    N_BOOT,
    NOMINAL_LEVEL,
    Q_BOUND,
    ROA_PROB,
    SETTLE_FACTOR,
    VERDICTS,
)

__all__ = [
    "Verdict",
    "combine",
    "json_float",
    "bound_ci",
    "rule_boundedness",
    "rule_monotone",
    "rule_floor",
    "breakdown_level_per_doubling",
    "rule_smallness",
    "region_of_attraction",
    "rule_tradeoff",
    "rule_dfeasibility",
    "rule_transient",
]


@dataclass(frozen=True)
class Verdict:
    """The outcome of a rule: ``verdict`` (one of :data:`VERDICTS`), the ``rule`` that gave it
    (words) and the ``evidence`` (JSON-ready dict of the numbers it was computed from)."""

    verdict: str
    rule: str
    evidence: dict[str, Any]

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict {self.verdict!r} not in {VERDICTS}")

    def to_dict(self) -> dict[str, Any]:
        """``{"verdict", "rule", "evidence"}`` (the evidence dict itself, not a copy)."""
        return {"verdict": self.verdict, "rule": self.rule, "evidence": self.evidence}

    def with_evidence(self, **extra: Any) -> Verdict:
        """A copy with ``extra`` merged into the evidence (existing keys keep their place)."""
        return replace(self, evidence=self.evidence | extra)


def json_float(x: Any) -> float | None:
    """JSON-safe float (None for NaN/inf or a non-number)."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def combine(verdicts: Sequence[str]) -> str:
    """Overall verdict of several sub-verdicts: any ``violated`` -> violated; all
    ``supported`` -> supported; otherwise inconclusive."""
    if any(v == "violated" for v in verdicts):
        return "violated"
    if verdicts and all(v == "supported" for v in verdicts):
        return "supported"
    return "inconclusive"


def bound_ci(x: np.ndarray, rng: np.random.Generator) -> tuple[float, float, float]:
    """The bound b of a sample ``x`` of window-max errors [m]: its :data:`Q_BOUND` quantile with a
    percentile-bootstrap :data:`CONF` CI, ``(estimate, low, high)``."""
    return bootstrap_quantile_ci(x, Q_BOUND, rng=rng, n_boot=N_BOOT, conf=CONF)


def rule_boundedness(
    lost: Sequence[int], n: Sequence[int], *, conf: float = CP_CONF, tol: float = BOUNDED_TOL
) -> Verdict:
    """Claim 1.  ``lost[i]`` of ``n[i]`` vehicles lost in D-feasible cell ``i``.

    Pooled fraction p̂ = Σlost/Σn with the one-sided ``conf`` Clopper–Pearson upper
    bound p_u.  Rule: *violated* if any vehicle is lost (a counterexample to "every
    run stays bounded"); *supported* if none is lost and p_u ≤ ``tol``; otherwise
    (none lost but too few runs to push p_u below ``tol``) *inconclusive*.
    """
    x, m = int(np.sum(lost)), int(np.sum(n))
    pu = clopper_pearson_upper(x, m, conf)
    ev = {
        "lost": x,
        "runs": m,
        "cells": len(n),
        "fraction": json_float(x / m if m else float("nan")),
        "cp_upper": json_float(pu),
        "cp_conf": conf,
        "tolerance": tol,
    }
    if x > 0:
        v = "violated"
    elif pu <= tol:
        v = "supported"
    else:
        v = "inconclusive"
    rule = (
        f"violated if any D-feasible run is lost; supported if none is and the one-sided {conf:.0%} "
        f"Clopper–Pearson upper bound on the lost fraction is ≤ {tol:g}; else inconclusive"
    )
    return Verdict(v, rule, ev)


def rule_monotone(
    levels: Sequence[float], samples: Sequence[np.ndarray], *, rng: np.random.Generator, min_n: int = MIN_N
) -> Verdict:
    """Claim 2 for one family of levels.  ``samples[i]``: per-vehicle ``ult`` [m] of
    the non-lost vehicles at level ``levels[i]`` (strictly increasing).

    b(a) = p90 with a 95 % bootstrap CI per level; isotonic (non-decreasing) fit of
    the p90s.  A pair (a_i < a_j) is a *significant decrease* when the CI of b(a_j)
    lies entirely below that of b(a_i).  Rule: *violated* if any such pair exists;
    *supported* if none and every level has ≥ ``min_n`` vehicles; else inconclusive.
    """
    lv = np.asarray(levels, dtype=float)
    if lv.size < 2 or np.any(np.diff(lv) <= 0):
        raise ValueError("rule_monotone: need >= 2 strictly increasing levels")
    est, lo, hi, ns = [], [], [], []
    for s in samples:
        e, a, b = bound_ci(np.asarray(s, dtype=float), rng)
        est.append(e), lo.append(a), hi.append(b), ns.append(int(np.size(s)))
    est_a, lo_a, hi_a = np.asarray(est), np.asarray(lo), np.asarray(hi)
    finite = np.isfinite(est_a)
    iso = np.full_like(est_a, np.nan)
    if finite.sum() >= 1:
        iso[finite] = isotonic_fit(est_a[finite])
    pairs = []
    for i in range(lv.size):
        for j in range(i + 1, lv.size):
            if finite[i] and finite[j] and hi_a[j] < lo_a[i] and est_a[j] < (1 - MATERIAL) * est_a[i]:
                pairs.append(
                    {
                        "low_level": float(lv[i]),
                        "high_level": float(lv[j]),
                        "b_low": json_float(est_a[i]),
                        "b_high": json_float(est_a[j]),
                        "ci_low": [json_float(lo_a[i]), json_float(hi_a[i])],
                        "ci_high": [json_float(lo_a[j]), json_float(hi_a[j])],
                    }
                )
    resid = np.nanmax(np.abs(est_a - iso)) if finite.any() else float("nan")
    ev = {
        "levels": lv.tolist(),
        "n": ns,
        "p90": [json_float(v) for v in est_a],
        "ci_low": [json_float(v) for v in lo_a],
        "ci_high": [json_float(v) for v in hi_a],
        "isotonic": [json_float(v) for v in iso],
        "max_isotonic_residual": json_float(resid),
        "significant_decreases": pairs,
    }
    if pairs:
        v = "violated"
    elif min(ns) >= min_n and finite.all():
        v = "supported"
    else:
        v = "inconclusive"
    rule = (
        "violated if for some levels a_i < a_j the 95 % bootstrap CI of p90(a_j) lies entirely below the CI "
        f"of p90(a_i) and p90(a_j) < {1 - MATERIAL:g} p90(a_i); supported if no such pair and every level has "
        f"≥ {min_n} vehicles; else inconclusive"
    )
    return Verdict(v, rule, ev)


def rule_floor(
    levels: Sequence[float],
    level_samples: Sequence[np.ndarray],
    Ts: Sequence[float],
    eps: Sequence[float],
    floor_samples: Sequence[Sequence[np.ndarray]],
    *,
    rng: np.random.Generator,
    nominal_level: float = NOMINAL_LEVEL,
    min_n: int = MIN_N,
) -> Verdict:
    """Claim 3.  ``level_samples[i]``: ``ult`` [m] at ``levels[i]`` (levels[0] = 0) at the
    default ε, Ts; ``floor_samples[t][e]``: ``ult`` at level 0 for ``Ts[t]`` [s], ``eps[e]`` [m/s].

    (V) vanishing: b(0) < b(nominal_level)/2 and b at the smallest positive level is
    within 50 % of b(0) (the curve flattens onto b(0)).  (S) set by ε and Ts: along ε
    (at some Ts) and along Ts (at some ε) the floor varies by ≥ 1.5×.  Rule:
    *supported* if V and S (≥ ``min_n`` vehicles per cell); *violated* if b(0) ≥
    b(nominal) (no vanishing) or the floor varies by < 1.2× along both axes everywhere
    (not set by ε or Ts); else inconclusive.  Material, significant decreases of the
    floor as ε or Ts grows (disjoint CIs, > 5 %) are reported: eq. (39) bounds the
    error by a class-K function of ε, which does not force the error itself to be
    monotone in ε."""
    lv = np.asarray(levels, dtype=float)
    if lv[0] != 0.0:
        raise ValueError("rule_floor: levels[0] must be 0")
    b = [bound_ci(np.asarray(s, float), rng) for s in level_samples]
    b0 = b[0][0]
    k_nom = int(np.argmin(np.abs(lv - nominal_level)))
    b_nom = b[k_nom][0]
    b1 = b[1][0] if lv.size > 1 else float("nan")
    vanish_ok = bool(b0 < b_nom / 2 and abs(b1 - b0) <= 0.5 * b0)
    no_vanish = bool(b0 >= b_nom)
    T, E = np.asarray(Ts, float), np.asarray(eps, float)
    grid = np.full((T.size, E.size, 3), np.nan)
    ns = np.zeros((T.size, E.size), int)
    for t in range(T.size):
        for e in range(E.size):
            s = np.asarray(floor_samples[t][e], float)
            grid[t, e] = bound_ci(s, rng)
            ns[t, e] = s.size

    def drops(g: np.ndarray, along: np.ndarray, other: np.ndarray, along_name: str, other_name: str) -> list:
        """Significant, material decreases of the floor along the second axis of ``g``."""
        found = []
        for o in range(g.shape[0]):
            for a1 in range(g.shape[1]):
                for a2 in range(a1 + 1, g.shape[1]):
                    if g[o, a2, 2] < g[o, a1, 1] and g[o, a2, 0] < (1 - MATERIAL) * g[o, a1, 0]:
                        found.append(
                            {
                                "axis": along_name,
                                other_name: float(other[o]),
                                "from": float(along[a1]),
                                "to": float(along[a2]),
                                "b_from": json_float(g[o, a1, 0]),
                                "b_to": json_float(g[o, a2, 0]),
                            }
                        )
        return found

    decreases = drops(grid, E, T, "eps", "Ts") + drops(grid.transpose(1, 0, 2), T, E, "Ts", "eps")
    fl = grid[:, :, 0]

    def spread(a: np.ndarray) -> float:
        a = a[np.isfinite(a) & (a > 0)]
        return float(a.max() / a.min()) if a.size > 1 else float("nan")

    along_eps = max((spread(fl[t]) for t in range(T.size)), default=float("nan"))
    along_Ts = max((spread(fl[:, e]) for e in range(E.size)), default=float("nan"))
    ratio = spread(fl.ravel())
    slopes: dict[str, float | None] = {"p_eps": None, "p_Ts": None}
    ok = np.isfinite(fl) & (fl > 0)
    if ok.sum() >= 3 and E.size > 1 and T.size > 1:
        TT, EE = np.meshgrid(T, E, indexing="ij")
        A = np.stack([np.ones(ok.sum()), np.log(EE[ok]), np.log(TT[ok])], axis=1)
        coef, *_ = np.linalg.lstsq(A, np.log(fl[ok]), rcond=None)
        slopes = {"p_eps": json_float(coef[1]), "p_Ts": json_float(coef[2])}
    set_ok = bool(along_eps >= 1.5 and along_Ts >= 1.5)
    flat = bool(not (along_eps >= 1.2) and not (along_Ts >= 1.2))
    ev = {
        "levels": lv.tolist(),
        "b": [json_float(x[0]) for x in b],
        "b_ci": [[json_float(x[1]), json_float(x[2])] for x in b],
        "b0": json_float(b0),
        "b_nominal": json_float(b_nom),
        "nominal_level": float(lv[k_nom]),
        "b_smallest_positive": json_float(b1),
        "vanishing": vanish_ok,
        "Ts": T.tolist(),
        "eps": E.tolist(),
        "floor_p90": [[json_float(v) for v in row] for row in fl],
        "floor_ci_low": [[json_float(v) for v in row] for row in grid[:, :, 1]],
        "floor_ci_high": [[json_float(v) for v in row] for row in grid[:, :, 2]],
        "floor_ratio_max_min": json_float(ratio),
        "max_ratio_along_eps": json_float(along_eps),
        "max_ratio_along_Ts": json_float(along_Ts),
        "set_by_eps_and_Ts": set_ok,
        "loglog_slopes": slopes,
        "significant_decreases": decreases,
        "min_n": int(ns.min()) if ns.size else 0,
    }
    if no_vanish or flat:
        v = "violated"
    elif vanish_ok and set_ok and ns.min() >= min_n and min(np.size(s) for s in level_samples) >= min_n:
        v = "supported"
    else:
        v = "inconclusive"
    rule = (
        f"supported if b(0) < b({nominal_level:g})/2, |b(a_min) − b(0)| ≤ 0.5 b(0) for the smallest positive "
        "level a_min, and the noise-free floor varies ≥ 1.5× along ε (at some Ts) and along Ts (at some ε), with ≥ "
        f"{min_n} vehicles per cell; violated if b(0) ≥ b({nominal_level:g}) or the floor varies < 1.2× along both "
        "axes; else "
        "inconclusive (non-monotone steps in ε or Ts are reported, not scored)"
    )
    return Verdict(v, rule, ev)


def breakdown_level_per_doubling(
    levels: Sequence[float],
    p90: Sequence[float],
    lost_frac: Sequence[float],
    *,
    lost_tol: float = BREAK_LOST,
    jump: float = BREAK_JUMP,
) -> tuple[float | None, list[float]]:
    """Smallest level a at which the lost fraction is ≥ ``lost_tol`` or the bound
    jumped by ≥ ``jump`` per doubling: ``p90(a) / p90(a/2) ≥ jump``, with ``p90(a/2)``
    interpolated log-log on the grid (a linear bound b ∝ a gives 2).  Returns
    ``(a*, jump_ratios)`` (a* = None if no level qualifies; ratios NaN where a/2 is
    below the grid)."""
    lv = np.asarray(levels, float)
    b = np.asarray(p90, float)
    lf = np.asarray(lost_frac, float)
    ratios = []
    for i, a in enumerate(lv):
        half = a / 2
        ok = np.isfinite(b) & (b > 0) & (lv > 0)
        if half < lv[ok].min() if ok.any() else True:
            ratios.append(float("nan"))
            continue
        bh = float(np.exp(np.interp(np.log(half), np.log(lv[ok]), np.log(b[ok]))))
        ratios.append(float(b[i] / bh) if np.isfinite(b[i]) else float("inf"))
    for i, a in enumerate(lv):
        if lf[i] >= lost_tol or (np.isfinite(ratios[i]) and ratios[i] >= jump) or (not np.isfinite(b[i])):
            return float(a), ratios
    return None, ratios


def rule_smallness(
    levels: Sequence[float], p90: Sequence[float], lost_frac: Sequence[float], *, U1: float, label: str = ""
) -> Verdict:
    """Claim 4 for one reference.  ``p90`` [m] and ``lost_frac`` per level [m/s² etc.].

    a* = :func:`breakdown_level_per_doubling` (so every level below a* has lost fraction < 1 % and no
    jump).  Rule: *supported* if a* exists in the grid with at least one level below it
    (a bound holds for small levels and breaks down past a*); *violated* if no breakdown
    is found although the grid reaches a level ≥ U1 (the smallness condition would be
    unnecessary); else *inconclusive* (grid stops below U1, or breakdown already at the
    smallest level)."""
    lv = np.asarray(levels, float)
    a_star, ratios = breakdown_level_per_doubling(lv, p90, lost_frac)
    ev = {
        "label": label,
        "levels": lv.tolist(),
        "p90": [json_float(x) for x in p90],
        "lost_frac": [json_float(x) for x in lost_frac],
        "jump_per_doubling": [json_float(x) for x in ratios],
        "a_star": a_star,
        "a_star_over_U1": json_float(a_star / U1) if a_star is not None else None,
        "last_good_level": json_float(lv[lv < a_star].max()) if a_star is not None and (lv < a_star).any() else None,
        "U1": U1,
    }
    if a_star is not None:
        i = int(np.flatnonzero(lv == a_star)[0])
        ev["trigger"] = (
            "lost fraction"
            if lost_frac[i] >= BREAK_LOST
            else "jump"
            if np.isfinite(ratios[i]) and ratios[i] >= BREAK_JUMP
            else "non-finite bound"
        )
        ev["p90_ratio_a_star_over_first"] = json_float(float(p90[i]) / float(p90[0])) if p90[0] else None
    if a_star is not None and (lv < a_star).any():
        v = "supported"
    elif a_star is None and lv.max() >= U1:
        v = "violated"
    else:
        v = "inconclusive"
    rule = (
        f"a* = smallest level with lost fraction ≥ {BREAK_LOST:.0%} or p90(a)/p90(a/2) ≥ {BREAK_JUMP:g}; "
        "supported if a* is inside the grid with at least one good level below it; violated if no breakdown "
        "up to a level ≥ U1; else inconclusive"
    )
    return Verdict(v, rule, ev)


def region_of_attraction(r0: Sequence[float], conv_prob: Sequence[float], *, prob: float = ROA_PROB) -> float:
    """Largest initial-offset radius r0 [m] of the grid such that every r0' ≤ r0 has
    convergence probability ≥ ``prob`` (0 if the smallest already fails)."""
    r = np.asarray(r0, float)
    p = np.asarray(conv_prob, float)
    order = np.argsort(r)
    best = 0.0
    for i in order:
        if not p[i] >= prob:
            break
        best = float(r[i])
    return best


def rule_tradeoff(
    k: Sequence[float],
    lam: Sequence[float],
    r0: Sequence[float],
    conv_prob: np.ndarray,
    bound_samples: Sequence[Sequence[np.ndarray]],
    *,
    rng: np.random.Generator,
) -> Verdict:
    """Claim 5 (Remark 7).  ``conv_prob[i, j, r]``: convergence probability at gains
    ``k[i]``, ``lam[j]`` and offset ``r0[r]``; ``bound_samples[i][j]``: ``ult`` [m] of the
    converged vehicles from the smallest offset at (k[i], lam[j]).

    Per λ: bound b = p90 (bootstrap CI), ROA = :func:`region_of_attraction`.  The
    trade-off in k *holds* at that λ if b(k_max) < b(k_min) with disjoint CIs and
    ROA(k_max) < ROA(k_min); it is *contradicted* if b(k_max) > b(k_min) (disjoint CIs)
    or ROA(k_max) > ROA(k_min).  Rule: *supported* if it holds at every λ; *violated*
    if contradicted at some λ; else inconclusive.  (The same test along λ at each k is
    reported as evidence.)"""
    K, L, R = np.asarray(k, float), np.asarray(lam, float), np.asarray(r0, float)
    cp = np.asarray(conv_prob, float)
    roa = np.array([[region_of_attraction(R, cp[i, j]) for j in range(L.size)] for i in range(K.size)])
    bci = np.array(
        [[bound_ci(np.asarray(bound_samples[i][j], float), rng) for j in range(L.size)] for i in range(K.size)]
    )

    def test(a: tuple[int, int], b: tuple[int, int]) -> str:
        lo_gain, hi_gain = bci[a], bci[b]
        shrink = hi_gain[2] < lo_gain[1]
        grow = hi_gain[1] > lo_gain[2]
        if grow or roa[b] > roa[a]:
            return "contradicted"
        if shrink and roa[b] < roa[a]:
            return "holds"
        return "unclear"

    per_lam = [test((0, j), (K.size - 1, j)) for j in range(L.size)] if K.size > 1 else []
    per_k = [test((i, 0), (i, L.size - 1)) for i in range(K.size)] if L.size > 1 else []
    ev = {
        "k": K.tolist(),
        "lam": L.tolist(),
        "r0": R.tolist(),
        "conv_prob": cp.tolist(),
        "roa": roa.tolist(),
        "bound_p90": bci[..., 0].tolist(),
        "bound_ci_low": bci[..., 1].tolist(),
        "bound_ci_high": bci[..., 2].tolist(),
        "tradeoff_in_k_per_lam": per_lam,
        "tradeoff_in_lam_per_k": per_k,
        "roa_prob": ROA_PROB,
    }
    if "contradicted" in per_lam:
        v = "violated"
    elif per_lam and all(x == "holds" for x in per_lam):
        v = "supported"
    else:
        v = "inconclusive"
    rule = (
        "per λ: the trade-off in k holds if p90(k_max) < p90(k_min) (disjoint 95 % CIs) and "
        f"ROA(k_max) < ROA(k_min) (ROA: largest r0 with convergence ≥ {ROA_PROB:.0%} at it and all smaller "
        "r0); contradicted if the bound grows significantly or the ROA grows with k; supported if it holds at "
        "every λ, violated if contradicted at any λ, else inconclusive"
    )
    return Verdict(v, rule, ev)


def rule_dfeasibility(
    cells: Sequence[dict[str, Any]], *, rng: np.random.Generator, edge_margin: float = EDGE_MARGIN
) -> Verdict:
    """Claim 6.  Each cell: ``label``, ``speed`` (None for non-circles), ``radius``,
    ``d_margin``, ``f_margin``, ``ult`` (non-lost vehicles, m), ``conv`` (fraction),
    ``lost`` (fraction).

    (G) bound grows toward the edge: at every speed with ≥ 3 D-feasible radii whose
    D-feasible set reaches the edge (smallest margin < ``edge_margin``), the p90 of the
    smallest-margin D-feasible cell exceeds that of the largest-margin one with
    disjoint 95 % CIs (*contradicted* if it is significantly lower).  Speeds whose
    D-feasible cells all keep a wide margin are reported (Spearman ρ of margin vs p90)
    but not scored: the paper's statement is about references "close to be unfeasible".  (C)
    conservative: some feasible, not D-feasible cell converges with probability ≥ 99 %.
    Rule: *supported* if G holds at every such speed and C; *violated* if G is
    contradicted at some speed; else inconclusive."""
    out_cells = []
    for c in cells:
        e, lo, hi = bound_ci(np.asarray(c["ult"], float), rng)
        out_cells.append(
            {k: c[k] for k in ("label", "speed", "radius", "d_margin", "f_margin", "conv", "lost")}
            | {"p90": json_float(e), "ci": [json_float(lo), json_float(hi)], "n": int(np.size(c["ult"]))}
        )
    speeds = sorted({c["speed"] for c in out_cells if c["speed"] is not None})
    per_speed = []
    for v in speeds:
        feas = [c for c in out_cells if c["speed"] == v and c["d_margin"] > 0 and c["p90"] is not None]
        rho = spearman([c["d_margin"] for c in feas], [c["p90"] for c in feas])
        if len(feas) < 3:
            per_speed.append({"speed": v, "result": "n/a", "cells": len(feas), "why": "fewer than 3 D-feasible radii"})
            continue
        edge = min(feas, key=lambda c: c["d_margin"])
        far = max(feas, key=lambda c: c["d_margin"])
        info = {
            "speed": v,
            "cells": len(feas),
            "edge_radius": edge["radius"],
            "edge_margin": edge["d_margin"],
            "edge_p90": edge["p90"],
            "far_radius": far["radius"],
            "far_margin": far["d_margin"],
            "far_p90": far["p90"],
            "spearman_margin_p90": json_float(rho),
        }
        if edge["d_margin"] >= edge_margin:
            per_speed.append(info | {"result": "n/a", "why": f"D-feasible set does not reach margin < {edge_margin:g}"})
            continue
        if edge["ci"][0] > far["ci"][1]:
            res = "holds"
        elif edge["ci"][1] < far["ci"][0]:
            res = "contradicted"
        else:
            res = "unclear"
        per_speed.append(info | {"result": res})
    outside = [c for c in out_cells if c["d_margin"] <= 0]
    conv_outside = [c for c in outside if c["f_margin"] > 0 and c["conv"] >= ROA_PROB]
    ev = {
        "cells": out_cells,
        "per_speed": per_speed,
        "not_d_feasible": len(outside),
        "converged_outside": [c["label"] for c in conv_outside],
        "conservative": bool(conv_outside),
    }
    results = [p["result"] for p in per_speed if p["result"] != "n/a"]
    if "contradicted" in results:
        verdict = "violated"
    elif results and all(r == "holds" for r in results) and conv_outside:
        verdict = "supported"
    else:
        verdict = "inconclusive"
    rule = (
        f"at each speed with ≥ 3 D-feasible radii reaching margin < {edge_margin:g}, compare p90 at the smallest "
        "and largest D-feasibility margin: "
        "holds if the edge bound is higher (disjoint 95 % CIs), contradicted if lower; supported if it holds at "
        f"every such speed and some feasible, not D-feasible cell converges with probability ≥ {ROA_PROB:.0%}; "
        "violated if contradicted at any speed; else inconclusive"
    )
    return Verdict(verdict, rule, ev)


def rule_transient(cells: Sequence[dict[str, Any]], *, rng: np.random.Generator, min_n: int = MIN_N) -> Verdict:
    """Claim 7.  Each cell: ``label``, ``t_pos`` and ``t_theta`` (per-vehicle settling
    times [s] of position and orientation, paired, non-diverged vehicles).

    Paired difference d = t_pos − t_theta; median with a 95 % bootstrap CI.  A cell
    *supports* "orientation first" if the CI lies above 0, *contradicts* it if below.
    Rule: *violated* if any cell contradicts; *supported* if every cell supports and
    has ≥ ``min_n`` vehicles; else inconclusive."""
    res = []
    for c in cells:
        tp, tt = np.asarray(c["t_pos"], float), np.asarray(c["t_theta"], float)
        d = tp - tt
        m, lo, hi = bootstrap_quantile_ci(d, 0.5, rng=rng, n_boot=N_BOOT, conf=CONF)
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
    elif rs and all(r == "supports" for r in rs) and min(r["n"] for r in res) >= min_n:
        v = "supported"
    else:
        v = "inconclusive"
    rule = (
        "per cell, 95 % bootstrap CI of the median paired difference t_settle(‖e‖) − t_settle(θ̃): supported if "
        f"above 0 in every cell (≥ {min_n} vehicles each), violated if below 0 in any cell, else inconclusive"
    )
    return Verdict(v, rule, {"cells": res, "settle_factor": SETTLE_FACTOR})
