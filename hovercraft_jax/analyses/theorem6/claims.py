"""Theorem 6 checker: run the sweeps of ``studies/theorem6/``, turn per-vehicle
results into evidence for the seven claims of MODEL.md §6 and a verdict for each.

Two layers:

* **Rules** (``rule_*``): pure functions of metric arrays (NumPy) that return a
  verdict dict ``{"verdict", "rule", "evidence"}``; each verdict is one of
  :data:`VERDICTS` and is produced by the stated rule only, so the rules can be
  tested on synthetic data (e.g. a bound that decreases with the level gives
  ``violated``).
* **Runner** (:func:`check_theorem6`): runs the studies with
  :func:`hovercraft_jax.sweep.run_study`, extracts the metrics, applies the rules,
  draws the figures (:mod:`hovercraft_jax.plots_theorem6`) and writes
  ``theorem6.json`` and ``theorem6.md``.

Per-vehicle definitions used throughout (units: m, s, rad):

* ``lost``: diverged (non-finite state or ‖e‖ > cap, see montecarlo.run_chunk) or
  *escaped*: the window maximum ‖e‖ (``ult``) reached ``init.offset + L``, with L the
  reference size (circle radius; max(ax, ay) of a Lissajous): farther than its start
  disk plus the size of the whole path.
* ``converged``: not diverged and ``ult < min(CONVERGED_ULT, CONVERGED_REL × L')`` with
  0.5 m, 0.5 and L' the smallest reference size (radius; min(ax, ay)), so a vehicle
  idling inside a small circle does not count.  Measured on the
  gains sweep at level 0.05 (R = 2 m): vehicles that catch the reference have
  ult ≈ 0.07–0.45 m (≈ 0.29–0.31 m at the weakest gains k = λ = 0.5, so 0.3 m would
  misclassify them), the ones stuck away from it have ult ≈ 1–3 m; 0.5 m sits in
  the gap except for a thin tail at k = 4, λ = 2.
* ``b``: ultimate bound of a cell = 90th percentile of ``ult`` over its non-lost
  vehicles, with a percentile-bootstrap 95 % CI (2000 resamples, Generator seeded
  from the study seed).
* settling time: last time ‖e‖ exceeded 1.1 × the vehicle's own ``ult``
  (:func:`hovercraft_jax.montecarlo.settling_times`, factor 1.1); orientation
  settling: the same on ``theta_max`` / ``last_exceed_theta``.
"""

from __future__ import annotations

import json
import math
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...mc.stats import (
    bootstrap_quantile_ci,
    clopper_pearson_lower,
    clopper_pearson_upper,
    isotonic_fit,
    rng_from_seed,
    spearman,
)
from ...study.schema import CellConfig
from ...util.provenance import environment

__all__ = [
    "VERDICTS",
    "CONVERGED_ULT",
    "SETTLE_FACTOR",
    "STUDY_NAMES",
    "CLAIMS",
    "SweepData",
    "rule_boundedness",
    "rule_monotone",
    "rule_floor",
    "rule_smallness",
    "rule_tradeoff",
    "rule_dfeasibility",
    "rule_transient",
    "combine",
    "region_of_attraction",
    "breakdown_level",
    "run_sweeps",
    "evaluate",
    "check_theorem6",
    "write_report",
    "render_markdown",
    "default_studies_dir",
]

VERDICTS = ("supported", "violated", "inconclusive")
#: ult below this [m] (and not diverged) counts as converged
CONVERGED_ULT = 0.5
#: ... and below this fraction of the reference size (a vehicle idling at the centre of a
#: small circle must not count as converged)
CONVERGED_REL = 0.5
#: settling factor on the vehicle's own ultimate bound
SETTLE_FACTOR = 1.1
#: bound quantile, confidence of CIs, bootstrap resamples
Q_BOUND = 0.9
CONF = 0.95
N_BOOT = 2000
#: claim 1: one-sided confidence of the Clopper-Pearson bound and the tolerated fraction
CP_CONF = 0.99
BOUNDED_TOL = 1e-3
#: claim 2 / 3 / 5: smallest sample for a bootstrap of the p90 to count
MIN_N = 100
#: claim 4: lost fraction / jump ratio (per doubling of the level) that mark breakdown
BREAK_LOST = 0.01
BREAK_JUMP = 10.0
#: a decrease counts only if the CIs are disjoint *and* it exceeds this relative size
MATERIAL = 0.05
#: claim 6: a D-feasible set "reaches the edge" when its smallest margin is below this
EDGE_MARGIN = 0.1
#: claim 5 / 6: convergence probability that counts as "converges"
ROA_PROB = 0.99

STUDY_NAMES = (
    "radius_speed",
    "lissajous",
    "level_both",
    "level_noise",
    "level_dist",
    "floor",
    "smallness",
    "gains",
    "transient",
)

CLAIMS = {
    1: (
        "Boundedness",
        "Every run on a D-feasible reference with bounded initial error and small noise and "
        "disturbance stays bounded: no vehicle diverges or escapes (MODEL.md §6.1, eq. 39).",
    ),
    2: (
        "Ultimate bound non-decreasing in the level",
        "After the transient ‖e‖ stays below a bound "
        "b(δ̄, ν̄, ε) that is non-decreasing in the noise/disturbance level (eq. 39: γK(ε + δ̄ + ν̄), "
        "γK of class K), for noise and disturbance together and for each alone (MODEL.md §6.2).",
    ),
    3: (
        "Vanishing floor",
        "As the noise and disturbance vanish the bound tends to a small floor set by the "
        "hysteresis width ε and the sampling period Ts, the residual error of the discrete actuation "
        "(MODEL.md §6.2; γK(ε) in eq. 39).",
    ),
    4: (
        "Smallness condition",
        "The result holds only for noise and disturbance small relative to the thrust "
        "authority U1 = F/m; past some level a* the bound breaks down (MODEL.md §6.3).",
    ),
    5: (
        "Remark 7 trade-off",
        "Larger gains shrink the ultimate bound but shrink the region of attraction (Remark 7; MODEL.md §6.4).",
    ),
    6: (
        "Radius and D-feasibility",
        "At fixed speed a smaller radius shrinks the D-feasibility margin (eq. 10) and "
        "the error bound grows; D-feasibility is sufficient, not necessary: the controller still converges on "
        "some feasible but not D-feasible references (Sec. 7.1.2-7.1.3, Figs. 9-12; MODEL.md §6, §2).",
    ),
    7: (
        "Transient",
        "After a transient set by the initial error the error settles to its ultimate bound; the "
        "orientation error settles before the position error (Sec. 7.1.1, βKL term of eq. 39).",
    ),
}


def _f(x: Any) -> float | None:
    """JSON-safe float (None for NaN/inf)."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _verdict(verdict: str, rule: str, evidence: dict[str, Any]) -> dict[str, Any]:
    if verdict not in VERDICTS:
        raise ValueError(f"verdict {verdict!r} not in {VERDICTS}")
    return {"verdict": verdict, "rule": rule, "evidence": evidence}


def combine(verdicts: Sequence[str]) -> str:
    """Overall verdict of several sub-verdicts: any ``violated`` -> violated; all
    ``supported`` -> supported; otherwise inconclusive."""
    if any(v == "violated" for v in verdicts):
        return "violated"
    if verdicts and all(v == "supported" for v in verdicts):
        return "supported"
    return "inconclusive"


def _bound_ci(x: np.ndarray, rng: np.random.Generator) -> tuple[float, float, float]:
    return bootstrap_quantile_ci(x, Q_BOUND, rng=rng, n_boot=N_BOOT, conf=CONF)


# ============================================================================ rules


def rule_boundedness(
    lost: Sequence[int], n: Sequence[int], *, conf: float = CP_CONF, tol: float = BOUNDED_TOL
) -> dict[str, Any]:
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
        "fraction": _f(x / m if m else float("nan")),
        "cp_upper": _f(pu),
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
    return _verdict(v, rule, ev)


def rule_monotone(
    levels: Sequence[float], samples: Sequence[np.ndarray], *, rng: np.random.Generator, min_n: int = MIN_N
) -> dict[str, Any]:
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
        e, a, b = _bound_ci(np.asarray(s, dtype=float), rng)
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
                        "b_low": _f(est_a[i]),
                        "b_high": _f(est_a[j]),
                        "ci_low": [_f(lo_a[i]), _f(hi_a[i])],
                        "ci_high": [_f(lo_a[j]), _f(hi_a[j])],
                    }
                )
    resid = np.nanmax(np.abs(est_a - iso)) if finite.any() else float("nan")
    ev = {
        "levels": lv.tolist(),
        "n": ns,
        "p90": [_f(v) for v in est_a],
        "ci_low": [_f(v) for v in lo_a],
        "ci_high": [_f(v) for v in hi_a],
        "isotonic": [_f(v) for v in iso],
        "max_isotonic_residual": _f(resid),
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
        f"of p90(a_i) and p90(a_j) < {1 - MATERIAL:g} p90(a_i); supported if no such pair and every level has ≥ {min_n} vehicles; else inconclusive"
    )
    return _verdict(v, rule, ev)


def rule_floor(
    levels: Sequence[float],
    level_samples: Sequence[np.ndarray],
    Ts: Sequence[float],
    eps: Sequence[float],
    floor_samples: Sequence[Sequence[np.ndarray]],
    *,
    rng: np.random.Generator,
    nominal_level: float = 0.05,
    min_n: int = MIN_N,
) -> dict[str, Any]:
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
    b = [_bound_ci(np.asarray(s, float), rng) for s in level_samples]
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
            grid[t, e] = _bound_ci(s, rng)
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
                                "b_from": _f(g[o, a1, 0]),
                                "b_to": _f(g[o, a2, 0]),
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
        slopes = {"p_eps": _f(coef[1]), "p_Ts": _f(coef[2])}
    set_ok = bool(along_eps >= 1.5 and along_Ts >= 1.5)
    flat = bool(not (along_eps >= 1.2) and not (along_Ts >= 1.2))
    ev = {
        "levels": lv.tolist(),
        "b": [_f(x[0]) for x in b],
        "b_ci": [[_f(x[1]), _f(x[2])] for x in b],
        "b0": _f(b0),
        "b_nominal": _f(b_nom),
        "nominal_level": float(lv[k_nom]),
        "b_smallest_positive": _f(b1),
        "vanishing": vanish_ok,
        "Ts": T.tolist(),
        "eps": E.tolist(),
        "floor_p90": [[_f(v) for v in row] for row in fl],
        "floor_ci_low": [[_f(v) for v in row] for row in grid[:, :, 1]],
        "floor_ci_high": [[_f(v) for v in row] for row in grid[:, :, 2]],
        "floor_ratio_max_min": _f(ratio),
        "max_ratio_along_eps": _f(along_eps),
        "max_ratio_along_Ts": _f(along_Ts),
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
        "supported if b(0) < b(0.05)/2, |b(a_min) − b(0)| ≤ 0.5 b(0) for the smallest positive level a_min, and "
        "the noise-free floor varies ≥ 1.5× along ε (at some Ts) and along Ts (at some ε), with ≥ "
        f"{min_n} vehicles per cell; violated if b(0) ≥ b(0.05) or the floor varies < 1.2× along both axes; else "
        "inconclusive (non-monotone steps in ε or Ts are reported, not scored)"
    )
    return _verdict(v, rule, ev)


def breakdown_level(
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
) -> dict[str, Any]:
    """Claim 4 for one reference.  ``p90`` [m] and ``lost_frac`` per level [m/s² etc.].

    a* = :func:`breakdown_level` (so every level below a* has lost fraction < 1 % and no
    jump).  Rule: *supported* if a* exists in the grid with at least one level below it
    (a bound holds for small levels and breaks down past a*); *violated* if no breakdown
    is found although the grid reaches a level ≥ U1 (the smallness condition would be
    unnecessary); else *inconclusive* (grid stops below U1, or breakdown already at the
    smallest level)."""
    lv = np.asarray(levels, float)
    a_star, ratios = breakdown_level(lv, p90, lost_frac)
    ev = {
        "label": label,
        "levels": lv.tolist(),
        "p90": [_f(x) for x in p90],
        "lost_frac": [_f(x) for x in lost_frac],
        "jump_per_doubling": [_f(x) for x in ratios],
        "a_star": a_star,
        "a_star_over_U1": _f(a_star / U1) if a_star is not None else None,
        "last_good_level": _f(lv[lv < a_star].max()) if a_star is not None and (lv < a_star).any() else None,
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
        ev["p90_ratio_a_star_over_first"] = _f(float(p90[i]) / float(p90[0])) if p90[0] else None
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
    return _verdict(v, rule, ev)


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
) -> dict[str, Any]:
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
        [[_bound_ci(np.asarray(bound_samples[i][j], float), rng) for j in range(L.size)] for i in range(K.size)]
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
    return _verdict(v, rule, ev)


def rule_dfeasibility(
    cells: Sequence[dict[str, Any]], *, rng: np.random.Generator, edge_margin: float = EDGE_MARGIN
) -> dict[str, Any]:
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
        e, lo, hi = _bound_ci(np.asarray(c["ult"], float), rng)
        out_cells.append(
            {k: c[k] for k in ("label", "speed", "radius", "d_margin", "f_margin", "conv", "lost")}
            | {"p90": _f(e), "ci": [_f(lo), _f(hi)], "n": int(np.size(c["ult"]))}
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
            "spearman_margin_p90": _f(rho),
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
    return _verdict(verdict, rule, ev)


def rule_transient(cells: Sequence[dict[str, Any]], *, rng: np.random.Generator, min_n: int = MIN_N) -> dict[str, Any]:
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
                "median_t_pos": _f(np.median(tp)) if tp.size else None,
                "p90_t_pos": _f(np.quantile(tp, 0.9)) if tp.size else None,
                "median_t_theta": _f(np.median(tt)) if tt.size else None,
                "p90_t_theta": _f(np.quantile(tt, 0.9)) if tt.size else None,
                "median_diff": _f(m),
                "diff_ci": [_f(lo), _f(hi)],
                "frac_theta_first": _f(np.mean(tt < tp)) if d.size else None,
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
    return _verdict(v, rule, {"cells": res, "settle_factor": SETTLE_FACTOR})


# ============================================================================ data


@dataclass
class SweepData:
    """One finished sub-sweep: its study, resolved cell configs, swept values,
    per-vehicle arrays (cells, vehicles[, ...]) and per-cell margins."""

    name: str
    study: Any
    cfgs: list[CellConfig]
    values: list[dict[str, Any]]
    arrays: dict[str, np.ndarray]
    d_margin: np.ndarray
    f_margin: np.ndarray
    wall_s: float = 0.0
    compilations: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def seed(self) -> int:
        return int(self.study.settings.seed)

    def ult(self, i: int) -> np.ndarray:
        return np.asarray(self.arrays["ult"][i], float)

    def diverged(self, i: int) -> np.ndarray:
        return np.asarray(self.arrays["diverged"][i], bool)

    def escape_level(self, i: int) -> float:
        """``init.offset + L`` [m] (see module docstring)."""
        c = self.cfgs[i]
        size = c.reference.radius if c.reference.kind == "circle" else max(c.reference.ax, c.reference.ay)
        return float(c.init.offset + size)

    def lost(self, i: int) -> np.ndarray:
        return self.diverged(i) | ~(self.ult(i) < self.escape_level(i))

    def converge_level(self, i: int) -> float:
        """``min(CONVERGED_ULT, CONVERGED_REL × smallest reference size)`` [m]."""
        c = self.cfgs[i]
        size = c.reference.radius if c.reference.kind == "circle" else min(c.reference.ax, c.reference.ay)
        return float(min(CONVERGED_ULT, CONVERGED_REL * size))

    def converged(self, i: int) -> np.ndarray:
        return ~self.diverged(i) & (self.ult(i) < self.converge_level(i))

    def kept_ult(self, i: int) -> np.ndarray:
        return self.ult(i)[~self.lost(i)]

    def settling(self, i: int, *, engine: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Per-vehicle settling times [s] of ‖e‖ and of the orientation error (non-diverged).

        The last-exceedance grids are geometric (ratio r ≈ 1.12 for ‖e‖, ≈ 1.26 for θ̃) and
        ``settling_times`` reads the largest grid level ≤ factor × bound; with factor 1.1 < r
        that level can fall *below* the vehicle's own bound, which it then exceeds inside the
        window, giving a spurious late settling time (``engine=True`` reproduces that).  By
        default the factor is 1.1 r, i.e. the smallest grid level ≥ 1.1 × the bound: the time
        after which the error stays below a level in [1.1, 1.1 r] × its own bound."""
        from ...mc import settling_times

        ok = ~self.diverged(i)
        a = self.arrays
        if engine:
            fp = fa = SETTLE_FACTOR
        else:
            fp, fa = SETTLE_FACTOR * grid_ratio(a["thresholds"]), SETTLE_FACTOR * grid_ratio(a["angle_thresholds"])
        tp = settling_times(
            {"ult": a["ult"][i][ok], "last_exceed": a["last_exceed"][i][ok]}, a["thresholds"], factor=fp
        )
        tt = settling_times(
            {"ult": a["theta_max"][i][ok], "last_exceed": a["last_exceed_theta"][i][ok]},
            a["angle_thresholds"],
            factor=fa,
        )
        return tp, tt


def grid_ratio(thresholds: Any) -> float:
    """Largest ratio of consecutive levels of a threshold grid."""
    t = np.asarray(thresholds, float)
    return float(np.max(t[1:] / t[:-1])) if t.size > 1 else 1.0


def default_studies_dir() -> Path:
    """``studies/theorem6`` of the source tree."""
    return Path(__file__).resolve().parents[1] / "studies" / "theorem6"


def _feasibility_margin(cfg: dict[str, Any], settings: dict[str, Any]) -> float:
    from ...core.feasibility import feasibility_margin
    from ...core.params import VehicleParams
    from ...mc import VEHICLE_FIELDS
    from ...study.build import reference_from

    vehicle = VehicleParams(**{n: float(getattr(cfg.vehicle, n)) for n in VEHICLE_FIELDS})
    n_points = int(min(4001, max(201, settings.duration / 0.05)))
    return float(
        feasibility_margin(
            reference_from(cfg),
            vehicle,
            horizon=float(settings.duration),
            n_points=n_points,
            family=float(cfg.run.family),
        )
    )


def run_sweeps(
    out: str | Path,
    *,
    quick: bool = False,
    vehicles: int | None = None,
    studies_dir: str | Path | None = None,
    names: Sequence[str] = STUDY_NAMES,
    log: Callable[[str], None] | None = None,
    keep_cells: bool = False,
    reuse: bool = False,
) -> dict[str, SweepData]:
    """Run every sub-study into ``out/sweeps/NAME`` with :func:`hovercraft_jax.sweep.run_study`
    and load its per-vehicle results; the ``cells/`` folders are deleted afterwards
    (``samples.npz`` holds the same data) unless ``keep_cells``.  ``reuse``: keep a
    finished sub-sweep whose ``study.toml`` matches the study exactly."""
    from ...study.build import cell_margin
    from ...study.parse import load_study, to_toml
    from ...study.sweep import run_study

    sdir = Path(studies_dir) if studies_dir is not None else default_studies_dir()
    out = Path(out)
    data: dict[str, SweepData] = {}
    for name in names:
        study = load_study(sdir / f"{name}.toml", quick=quick, overrides={"vehicles": vehicles})
        folder = out / "sweeps" / name
        cfgs = study.cells()
        t0 = time.perf_counter()
        compilations = 0
        if (
            reuse
            and (folder / "samples.npz").exists()
            and (folder / "study.toml").exists()
            and (folder / "study.toml").read_text() == to_toml(study)
        ):
            d_margin = np.array([cell_margin(c, study.settings) for c in cfgs])
            reused = True
        else:
            if folder.exists():
                shutil.rmtree(folder)
            res = run_study(study, folder, figures=False)
            if not res.complete:
                raise RuntimeError(f"sweep {name} did not complete")
            d_margin = np.array([res.rows[i]["d_margin"] for i in range(len(cfgs))])
            compilations = res.compilations
            reused = False
        wall = time.perf_counter() - t0
        with np.load(folder / "samples.npz") as z:
            arrays = {k: z[k] for k in z.files}
        if not keep_cells:
            shutil.rmtree(folder / "cells", ignore_errors=True)
        f_margin = np.array([_feasibility_margin(c, study.settings) for c in cfgs])
        data[name] = SweepData(
            name=name,
            study=study,
            cfgs=cfgs,
            values=study.cell_values(),
            arrays=arrays,
            d_margin=d_margin,
            f_margin=f_margin,
            wall_s=wall,
            compilations=compilations,
            extra={"reused": reused},
        )
        if log:
            log(
                f"sweep {name}: {len(cfgs)} cells x {study.settings.vehicles} vehicles in {wall:.1f} s"
                + (" (reused)" if reused else "")
            )
    return data


def _cells_where(d: SweepData, **match: float) -> list[int]:
    out = []
    for i, v in enumerate(d.values):
        cfg = d.cfgs[i]
        if all(abs(float(cfg.get(k)) - float(x)) < 1e-12 for k, x in match.items()):
            out.append(i)
    return out


def _conditions(d: SweepData, fixed: Sequence[str] = ()) -> dict[str, Any]:
    s = d.study.settings
    cond = {
        "study": f"studies/theorem6/{d.name}.toml",
        "vehicles_per_cell": s.vehicles,
        "cells": len(d.cfgs),
        "duration_s": s.duration,
        "window_s": [s.transient, s.duration],
        "seed": s.seed,
        "swept": {k: list(v) for k, v in d.study.axes.items()},
    }
    base = d.cfgs[0]
    for k in fixed:
        cond[k] = base.get(k)
    return cond


_FIXED = (
    "reference.kind",
    "reference.radius",
    "reference.speed",
    "noise.level",
    "disturbance.level",
    "disturbance.model",
    "init.offset",
    "init.heading",
    "gains.k",
    "gains.lam",
    "gains.lam_theta",
    "gains.eps",
    "gains.eps_theta",
    "run.Ts",
)


def _fixed(d: SweepData) -> list[str]:
    swept = set(d.study.axes) | ({"noise.level", "disturbance.level"} if "level" in d.study.axes else set())
    return [k for k in _FIXED if k not in swept]


# ============================================================================ evaluation


def evaluate(data: dict[str, SweepData]) -> dict[str, Any]:
    """Apply the seven rules to the sweeps' data; returns the report dict (JSON-ready)
    with ``claims`` (one entry per claim) and the arrays the figures need under ``plot``."""
    claims: dict[int, dict[str, Any]] = {}
    plot: dict[str, Any] = {}
    from ...core.params import VehicleParams

    U1 = float(VehicleParams().U1_fwd)

    # ---- claim 1: boundedness on D-feasible references
    rs = data["radius_speed"]
    feas = [i for i in range(len(rs.cfgs)) if rs.d_margin[i] > 0]
    lost = [int(rs.lost(i).sum()) for i in feas]
    n = [int(rs.ult(i).size) for i in feas]
    r1 = rule_boundedness(lost, n)
    r1["evidence"]["per_cell"] = [
        {
            "radius": rs.cfgs[i].reference.radius,
            "speed": rs.cfgs[i].reference.speed,
            "d_margin": _f(rs.d_margin[i]),
            "lost": lost[k],
            "n": n[k],
            "max_ult": _f(rs.ult(i).max()),
            "escape_level": rs.escape_level(i),
        }
        for k, i in enumerate(feas)
    ]
    r1["evidence"]["lower_cp"] = _f(clopper_pearson_lower(sum(lost), max(sum(n), 1), CP_CONF)) if sum(n) else None
    r1["method"] = (
        "Pool every D-feasible cell (margin > 0) of the radius × speed sweep at level 0.05; count lost "
        "vehicles (diverged, or window-max ‖e‖ ≥ init.offset + radius); one-sided 99 % "
        "Clopper–Pearson upper bound on the lost fraction."
    )
    r1["conditions"] = _conditions(rs, _fixed(rs)) | {"d_feasible_cells": len(feas)}
    r1["key"] = f"{sum(lost)} lost of {sum(n)} runs; 99 % upper bound {r1['evidence']['cp_upper']:.2e}"
    claims[1] = r1
    plot["c1"] = {
        "speed": [rs.cfgs[i].reference.speed for i in range(len(rs.cfgs))],
        "radius": [rs.cfgs[i].reference.radius for i in range(len(rs.cfgs))],
        "d_margin": rs.d_margin.tolist(),
        "max_ult": [float(rs.ult(i).max()) for i in range(len(rs.cfgs))],
        "p99": [float(np.quantile(rs.ult(i), 0.99)) for i in range(len(rs.cfgs))],
        "escape": [rs.escape_level(i) for i in range(len(rs.cfgs))],
        "lost": [int(rs.lost(i).sum()) for i in range(len(rs.cfgs))],
    }

    # ---- claim 2: monotone in the level
    subs, c2plot = {}, {}
    for mode, key in (("both", "level"), ("noise", "noise.level"), ("dist", "disturbance.level")):
        d = data[f"level_{mode}"]
        axis = "noise.level" if key == "level" else key
        lv = [float(c.get(axis)) for c in d.cfgs]
        samples = [d.kept_ult(i) for i in range(len(d.cfgs))]
        r = rule_monotone(lv, samples, rng=rng_from_seed(d.seed, 2))
        r["evidence"]["lost"] = [int(d.lost(i).sum()) for i in range(len(d.cfgs))]
        subs[mode] = r
        c2plot[mode] = r["evidence"]
    v2 = combine([s["verdict"] for s in subs.values()])
    nd = sum(len(s["evidence"]["significant_decreases"]) for s in subs.values())
    claims[2] = {
        "verdict": v2,
        "rule": "per family (noise + disturbance, noise alone, disturbance alone): "
        + subs["both"]["rule"]
        + "; overall: violated if any family is, supported if all are",
        "evidence": {m: s["evidence"] | {"verdict": s["verdict"]} for m, s in subs.items()},
        "method": "Per level, p90 of the window-max ‖e‖ over the non-lost vehicles with a percentile-bootstrap "
        "95 % CI (2000 resamples); isotonic (non-decreasing) fit with scipy.optimize.isotonic_regression; "
        "every level pair tested for a significant decrease.",
        "conditions": {m: _conditions(data[f"level_{m}"], _fixed(data[f"level_{m}"])) for m in subs},
        "key": f"{nd} significant decrease(s); b(0.2)/b(0) = "
        f"{_ratio(subs['both']['evidence']['p90'])} (noise + disturbance)",
    }
    plot["c2"] = c2plot

    # ---- claim 3: floor
    lb = data["level_both"]
    fl = data["floor"]
    Ts = list(fl.study.axes["run.Ts"])
    eps = list(fl.study.axes["gains.eps"])
    fs = [[fl.kept_ult(_cells_where(fl, **{"run.Ts": t, "gains.eps": e})[0]) for e in eps] for t in Ts]
    lv = [float(c.noise.level) for c in lb.cfgs]
    r3 = rule_floor(lv, [lb.kept_ult(i) for i in range(len(lb.cfgs))], Ts, eps, fs, rng=rng_from_seed(fl.seed, 3))
    r3["method"] = (
        "b(a) of the noise + disturbance level sweep at the smallest levels against b(0); the noise-free "
        "bound (p90, bootstrap CI) on a grid of ε (hysteresis half-width of eq. 19, εθ fixed) × Ts "
        "(control period); log-log least-squares slopes of the floor in ε and Ts."
    )
    r3["conditions"] = {"level_sweep": _conditions(lb, _fixed(lb)), "floor_grid": _conditions(fl, _fixed(fl))}
    ev3 = r3["evidence"]
    r3["key"] = (
        f"b(0) = {ev3['b0']:.3g} m (b({ev3['levels'][1]:g}) = {_fmt(ev3['b_smallest_positive'])}, b(0.05) = "
        f"{ev3['b_nominal']:.3g} m); noise-free floor {_rng(ev3['floor_p90'])} m over ε × Ts (max ratio along ε "
        f"{_fmt(ev3['max_ratio_along_eps'])}, along Ts {_fmt(ev3['max_ratio_along_Ts'])}; "
        f"{len(ev3['significant_decreases'])} non-monotone step(s))"
    )
    claims[3] = r3
    plot["c3"] = ev3

    # ---- claim 4: smallness
    sm = data["smallness"]
    radii = list(sm.study.axes["reference.radius"])
    levels = list(sm.study.axes["level"])
    subs4 = []
    for R in radii:
        idx = [_cells_where(sm, **{"reference.radius": R, "noise.level": a})[0] for a in levels]
        p90 = [
            float(np.quantile(sm.ult(i)[~sm.diverged(i)], Q_BOUND)) if (~sm.diverged(i)).any() else float("inf")
            for i in idx
        ]
        lf = [float(sm.lost(i).mean()) for i in idx]
        subs4.append(rule_smallness(levels, p90, lf, U1=U1, label=f"R = {R:g} m"))
        subs4[-1]["evidence"]["diverged_frac"] = [float(sm.diverged(i).mean()) for i in idx]
    v4 = combine([s["verdict"] for s in subs4])
    claims[4] = {
        "verdict": v4,
        "rule": subs4[0]["rule"] + "; per radius, combined: violated if any, supported if all",
        "evidence": {"per_radius": [s["evidence"] | {"verdict": s["verdict"]} for s in subs4], "U1": U1},
        "method": "Common level a of noise and constant disturbance from 0.05 to beyond U1 = F/m; per level "
        "the p90 of the window-max ‖e‖ (non-diverged vehicles) and the lost fraction; breakdown level a* "
        "by the stated rule, per radius.",
        "conditions": _conditions(sm, _fixed(sm)),
        "key": "; ".join(
            f"R={R:g}: a*={_fmt(s['evidence']['a_star'])} "
            f"({_fmt(s['evidence']['a_star_over_U1'])} U1, {s['evidence'].get('trigger', '-')})"
            for R, s in zip(radii, subs4)
        ),
    }
    plot["c4"] = [s["evidence"] for s in subs4]

    # ---- claim 5: Remark 7
    g = data["gains"]
    K, Lm, R0 = (list(g.study.axes[a]) for a in ("gains.k", "gains.lam", "init.offset"))
    cp = np.zeros((len(K), len(Lm), len(R0)))
    bs: list[list[np.ndarray]] = []
    for a, kk in enumerate(K):
        row = []
        for b, ll in enumerate(Lm):
            for c, rr in enumerate(R0):
                i = _cells_where(g, **{"gains.k": kk, "gains.lam": ll, "init.offset": rr})[0]
                cp[a, b, c] = g.converged(i).mean()
            i0 = _cells_where(g, **{"gains.k": kk, "gains.lam": ll, "init.offset": min(R0)})[0]
            row.append(g.ult(i0)[g.converged(i0)])
        bs.append(row)
    r5 = rule_tradeoff(K, Lm, R0, cp, bs, rng=rng_from_seed(g.seed, 5))
    r5["method"] = (
        f"Grid k × λ × r0 (start uniform in a disk of radius r0 about p_r(0)); converged = not diverged "
        f"and window-max ‖e‖ < {CONVERGED_ULT} m (= min(0.5 m, R/2) at R = 2 m); convergence probability per cell; ROA = largest r0 with "
        f"probability ≥ {ROA_PROB:.0%}; bound = p90 of converged vehicles at the smallest r0."
    )
    r5["conditions"] = _conditions(g, _fixed(g))
    ev5 = r5["evidence"]
    r5["key"] = "; ".join(
        f"λ={ll:g} {res}: k {K[0]:g}→{K[-1]:g}: ROA {ev5['roa'][0][j]:g}→{ev5['roa'][-1][j]:g} m, b "
        f"{_fmt(ev5['bound_p90'][0][j])}→{_fmt(ev5['bound_p90'][-1][j])} m"
        for j, (ll, res) in enumerate(zip(Lm, ev5["tradeoff_in_k_per_lam"]))
    )
    # convergence of the untrimmed ult distribution (bimodality evidence for the threshold)
    allult = np.concatenate([g.ult(i)[~g.diverged(i)] for i in range(len(g.cfgs))])
    ev5["ult_histogram_counts"] = {
        "<0.2": int((allult < 0.2).sum()),
        "0.2-0.3": int(((allult >= 0.2) & (allult < 0.3)).sum()),
        "0.3-0.5": int(((allult >= 0.3) & (allult < 0.5)).sum()),
        ">=0.5": int((allult >= 0.5).sum()),
    }
    claims[5] = r5
    plot["c5"] = ev5

    # ---- claim 6: radius / D-feasibility
    cells6 = []
    for i, c in enumerate(rs.cfgs):
        cells6.append(
            {
                "label": f"circle R={c.reference.radius:g} v={c.reference.speed:g}",
                "speed": c.reference.speed,
                "radius": c.reference.radius,
                "d_margin": float(rs.d_margin[i]),
                "f_margin": float(rs.f_margin[i]),
                "ult": rs.kept_ult(i),
                "conv": float(rs.converged(i).mean()),
                "lost": float(rs.lost(i).mean()),
            }
        )
    li = data["lissajous"]
    for i, c in enumerate(li.cfgs):
        cells6.append(
            {
                "label": f"figure-eight wx={c.reference.wx:g} wy={c.reference.wy:g}",
                "speed": None,
                "radius": None,
                "d_margin": float(li.d_margin[i]),
                "f_margin": float(li.f_margin[i]),
                "ult": li.kept_ult(i),
                "conv": float(li.converged(i).mean()),
                "lost": float(li.lost(i).mean()),
            }
        )
    r6 = rule_dfeasibility(cells6, rng=rng_from_seed(rs.seed, 6))
    r6["method"] = (
        "Circles over radius × speed and the figure-eight of Sec. 7.1.3 (and faster variants) at level 0.05; "
        "per cell the D-feasibility margin (eq. 10) and feasibility margin of the nominal reference, the "
        "p90 bound (bootstrap CI), the convergence probability (window-max ‖e‖ < "
        f"min({CONVERGED_ULT} m, {CONVERGED_REL:g} R)) and the lost fraction."
    )
    r6["conditions"] = {"circles": _conditions(rs, _fixed(rs)), "figure_eight": _conditions(li, _fixed(li))}
    ev6 = r6["evidence"]
    r6["key"] = (
        f"{len(ev6['converged_outside'])} of {ev6['not_d_feasible']} non-D-feasible cells converge ≥ 99 %; "
        "edge test: "
        + "; ".join(
            f"v={p['speed']:g}: {p['result']}"
            + (f" (edge p90 {_fmt(p['edge_p90'])} vs {_fmt(p['far_p90'])} m)" if "edge_p90" in p else "")
            + (
                f", ρ(margin, p90) = {_fmt(p['spearman_margin_p90'])}"
                if p.get("spearman_margin_p90") is not None
                else ""
            )
            for p in ev6["per_speed"]
        )
    )
    claims[6] = r6
    plot["c6"] = ev6["cells"]

    # ---- claim 7: transient
    tr = data["transient"]
    cells7, c7plot = [], []
    for i, c in enumerate(tr.cfgs):
        tp, tt = tr.settling(i)
        lab = f"level {c.noise.level:g}, r0 {c.init.offset:g} m"
        cells7.append({"label": lab, "t_pos": tp, "t_theta": tt})
        c7plot.append({"label": lab, "t_pos": tp.tolist(), "t_theta": tt.tolist()})
    r7 = rule_transient(cells7, rng=rng_from_seed(tr.seed, 7))
    for i, c in enumerate(r7["evidence"]["cells"]):
        tp_e, tt_e = tr.settling(i, engine=True)
        c["engine_factor_1.1_median_t_pos"] = _f(np.median(tp_e)) if tp_e.size else None
        c["engine_factor_1.1_median_t_theta"] = _f(np.median(tt_e)) if tt_e.size else None
    r7["evidence"]["grid_ratio_pos"] = grid_ratio(tr.arrays["thresholds"])
    r7["evidence"]["grid_ratio_theta"] = grid_ratio(tr.arrays["angle_thresholds"])
    r7["method"] = (
        f"Per vehicle, the settling time of ‖e‖: the last time it exceeded the smallest grid level ≥ "
        f"{SETTLE_FACTOR} × its own window max (montecarlo.settling_times with factor {SETTLE_FACTOR} × grid "
        "ratio, on the last-exceedance grid), and the same for the orientation error θ̃ on theta_max / "
        "last_exceed_theta over DEFAULT_ANGLE_THRESHOLDS; paired difference per vehicle. The engine's "
        f"plain factor {SETTLE_FACTOR} (largest grid level ≤ 1.1 × bound, which can lie below the bound "
        "itself) is reported alongside."
    )
    r7["conditions"] = _conditions(tr, _fixed(tr))
    r7["key"] = "; ".join(
        f"{x['label']}: median t_e {_fmt(x['median_t_pos'])} s vs t_θ {_fmt(x['median_t_theta'])} s"
        for x in r7["evidence"]["cells"]
    )
    claims[7] = r7
    plot["c7"] = c7plot

    report = {"claims": {}, "plot": plot, "notes": _notes(claims)}
    for num, c in claims.items():
        title, text = CLAIMS[num]
        report["claims"][str(num)] = {
            "claim": text,
            "title": title,
            "method": c["method"],
            "conditions": c["conditions"],
            "evidence": c["evidence"],
            "verdict": c["verdict"],
            "rule": c["rule"],
            "key": c["key"],
        }
    return report


def _notes(claims: dict[int, dict[str, Any]]) -> dict[str, str]:
    """Caveats per claim, written from the evidence (what the numbers do and do not show)."""
    n: dict[str, str] = {}
    e1 = claims[1]["evidence"]
    n["1"] = (
        f"Tested at the paper's level 0.05 with starts within 0.5 m and default gains only; the bound "
        f"{_fmt(e1['cp_upper'])} is on the lost fraction of these conditions, not of all gains or starts "
        "(claim 5 shows far starts with large gains getting stuck)."
    )
    n["2"] = (
        "b is the p90 of the measured window-max error, an estimate of the tightest bound for these draws, not "
        "the theorem's γK; 'supported' means no level pair shows a significant and material (> 5 %) decrease."
    )
    e3 = claims[3]["evidence"]
    steps = "; ".join(
        f"{d['axis']} {d['from']:g}→{d['to']:g} at "
        + (f"Ts={d['Ts']:g}" if d["axis"] == "eps" else f"ε={d['eps']:g}")
        + f": {_fmt(d['b_from'])}→{_fmt(d['b_to'])} m"
        for d in e3["significant_decreases"]
    )
    n["3"] = (
        "The floor is not a monotone function of ε alone"
        + (f" ({steps})" if steps else "")
        + "; eq. (39) only bounds it from above by γK(ε), so these steps are reported, not scored. "
        f"Log-log slopes of the floor: ε {_fmt(e3['loglog_slopes']['p_eps'])}, Ts "
        f"{_fmt(e3['loglog_slopes']['p_Ts'])}."
        if steps
        else f"Log-log slopes of the floor: ε {_fmt(e3['loglog_slopes']['p_eps'])}, Ts "
        f"{_fmt(e3['loglog_slopes']['p_Ts'])}."
    )
    e4 = claims[4]["evidence"]["per_radius"]
    trig = sorted({e.get("trigger", "none") for e in e4})
    max_div = max(max(e["diverged_frac"]) for e in e4)
    max_jump = max((x for e in e4 for x in e["jump_per_doubling"] if x is not None), default=float("nan"))
    n["4"] = (
        f"Breakdown triggered by: {', '.join(trig)}. a* lies in [last good level, a*] of the grid. Largest "
        f"diverged fraction (‖e‖ > cap) at any level: {_fmt(max_div)}; largest p90 jump per doubling of the "
        f"level: {_fmt(max_jump)}"
        + (
            " — so the breakdown is escape (error beyond start disk + radius), the bound grows without a cliff, "
            "and a* depends on that definition."
            if max_div < BREAK_LOST and not max_jump >= BREAK_JUMP
            else "."
        )
    )
    e5 = claims[5]["evidence"]
    parts = [f"λ={lam:g}: {r}" for lam, r in zip(e5["lam"], e5["tradeoff_in_k_per_lam"])]
    n["5"] = (
        "Per-λ outcome of the k test: " + ", ".join(parts) + ". The rule compares only the smallest and largest "
        "k of the grid; the ROA is censored at the largest r0 of the grid and uses disk-radius cells, not the "
        "exact initial distance."
    )
    e6 = claims[6]["evidence"]
    ns = [p for p in e6["per_speed"] if p["result"] == "n/a" and p.get("spearman_margin_p90") is not None]
    n["6"] = "The edge test is scored only where the D-feasible set reaches margin < 0.1. " + " ".join(
        f"At v={p['speed']:g} m/s (smallest margin {_fmt(p['edge_margin'])}) the bound moves with "
        f"the margin with Spearman ρ = {_fmt(p['spearman_margin_p90'])} (p90 "
        f"{_fmt(p['edge_p90'])} m at R={p['edge_radius']:g} vs {_fmt(p['far_p90'])} m at "
        f"R={p['far_radius']:g}), i.e. far from the edge a smaller radius does not raise the bound."
        for p in ns
    )
    e7 = claims[7]["evidence"]["cells"]
    n["7"] = (
        "With the engine's plain factor 1.1 (grid level at or below 1.1 × bound) the medians would be "
        + "; ".join(
            f"{c['label']}: t_e {_fmt(c['engine_factor_1.1_median_t_pos'])} s, t_θ "
            f"{_fmt(c['engine_factor_1.1_median_t_theta'])} s"
            for c in e7
        )
        + " — inflated by grid levels below the vehicle's own bound (the angle grid's ratio is larger), hence "
        "the rounded-up reading used here."
    )
    return n


def _ratio(p90: Sequence[float | None]) -> str:
    a, b = p90[0], p90[-1]
    return f"{b / a:.3g}" if a and b else "n/a"


def _rng(grid: Sequence[Sequence[float | None]]) -> str:
    vals = [v for row in grid for v in row if v is not None]
    return f"{min(vals):.3g}–{max(vals):.3g}" if vals else "n/a"


def _fmt(v: Any, nd: int = 3) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.{nd}g}"
    return str(v)


# ============================================================================ report

FIGURES = {
    1: "theorem6_c1_boundedness.png",
    2: "theorem6_c2_level.png",
    3: "theorem6_c3_floor.png",
    4: "theorem6_c4_smallness.png",
    5: "theorem6_c5_tradeoff.png",
    6: "theorem6_c6_dfeasibility.png",
    7: "theorem6_c7_transient.png",
}


def _json_clean(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_clean(v) for v in obj]
    if isinstance(obj, (np.ndarray,)):
        return _json_clean(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _f(obj)
    return obj


def render_markdown(report: dict[str, Any]) -> str:
    """theorem6.md text from the report dict (figures linked relative to the file)."""
    meta = report.get("meta", {})
    L = [
        "# Theorem 6 check",
        "",
        f"Generated by `hovercraft-mc check-theorem6{' --quick' if meta.get('quick') else ''}` "
        f"({meta.get('vehicles_note', '')}) in {meta.get('wall_s', float('nan')):.0f} s"
        + (
            f" (sub-sweeps reused from an earlier run: {', '.join(meta['reused_sweeps'])})"
            if meta.get("reused_sweeps")
            else ""
        )
        + " on "
        f"{meta.get('device', '?')}, git {meta.get('git_commit') or '?'}. "
        "Claims are those of MODEL.md §6 (Theorem 6, eq. 39, Remark 7) tested on the reconstructed model; "
        "every verdict below is computed from this run's data by the rule stated under it.",
        "",
        "Definitions: *lost* = diverged (non-finite or ‖e‖ > 50 m) or window-max ‖e‖ ≥ init.offset + reference "
        f"size; *converged* = not diverged and window-max ‖e‖ < min({CONVERGED_ULT} m, {CONVERGED_REL:g} × reference "
        "size (radius, or min(ax, ay))); bound b = 90th percentile of "
        "the window-max ‖e‖ (window = second half of the run) over non-lost vehicles, with a percentile-bootstrap "
        "95 % CI.",
        "",
        "| # | claim | verdict | key number |",
        "|---|---|---|---|",
    ]
    for num, c in report["claims"].items():
        L.append(f"| {num} | {c['title']} | **{c['verdict']}** | {c['key']} |")
    L.append("")
    for num, c in report["claims"].items():
        L += [
            f"## {num}. {c['title']} — {c['verdict']}",
            "",
            f"**Claim.** {c['claim']}",
            "",
            f"**Method.** {c['method']}",
            "",
            "**Conditions.**",
            "",
            *_conditions_md(c["conditions"]),
            "",
            "**Evidence.**",
            "",
        ]
        L += _evidence_md(int(num), c["evidence"])
        L += ["", f"**Verdict: {c['verdict']}.** Rule: {c['rule']}.", ""]
        notes = report.get("notes", {}).get(num)
        if notes:
            L += [f"*Note.* {notes}", ""]
        fig = FIGURES.get(int(num))
        if fig:
            L += [f"![claim {num}]({fig})", ""]
    return "\n".join(L) + "\n"


def _conditions_md(cond: dict[str, Any]) -> list[str]:
    if "study" in cond:
        return ["- " + "; ".join(f"{k} = {_cond_val(v)}" for k, v in cond.items())]
    out = []
    for name, sub in cond.items():
        if isinstance(sub, dict):
            out.append(f"- *{name}*: " + "; ".join(f"{k} = {_cond_val(v)}" for k, v in sub.items()))
        else:
            out.append(f"- {name} = {_cond_val(sub)}")
    return out


def _cond_val(v: Any) -> str:
    if isinstance(v, dict):
        return ", ".join(f"{k} ∈ {_cond_val(x)}" for k, x in v.items())
    if isinstance(v, list):
        return "[" + ", ".join(_cond_val(x) for x in v) + "]"
    if isinstance(v, float):
        return f"{v:g}"
    return f"`{v}`" if isinstance(v, str) and "/" in v else str(v)


def _table(head: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        out.append("| " + " | ".join(_fmt(x) if not isinstance(x, str) else x for x in r) + " |")
    return out


def _ci(lo: Any, hi: Any) -> str:
    return f"[{_fmt(lo)}, {_fmt(hi)}]"


def _evidence_md(num: int, ev: dict[str, Any]) -> list[str]:
    L: list[str] = []
    if num == 1:
        L.append(
            f"{ev['lost']} lost of {ev['runs']} runs in {ev['cells']} D-feasible cells; observed fraction "
            f"{_fmt(ev['fraction'])}; one-sided {ev['cp_conf']:.0%} Clopper–Pearson upper bound "
            f"**{ev['cp_upper']:.3g}** (tolerance {ev['tolerance']:g})."
        )
        L.append("")
        L += _table(
            ["v [m/s]", "R [m]", "D-margin", "lost / n", "max ‖e‖ window [m]", "escape level [m]"],
            [
                [c["speed"], c["radius"], c["d_margin"], f"{c['lost']} / {c['n']}", c["max_ult"], c["escape_level"]]
                for c in ev["per_cell"]
            ],
        )
    elif num == 2:
        for mode, e in ev.items():
            L.append(
                f"*{ {'both': 'noise + disturbance', 'noise': 'noise alone', 'dist': 'disturbance alone'}[mode] }* "
                f"— sub-verdict **{e['verdict']}**, max |p90 − isotonic| = {_fmt(e['max_isotonic_residual'])} m, "
                f"significant decreases: {len(e['significant_decreases'])}"
            )
            L.append("")
            L += _table(
                ["level", "n", "p90 [m]", "95 % CI", "isotonic [m]", "lost"],
                [
                    [a, n, p, _ci(lo, hi), iso, lo_]
                    for a, n, p, lo, hi, iso, lo_ in zip(
                        e["levels"], e["n"], e["p90"], e["ci_low"], e["ci_high"], e["isotonic"], e["lost"]
                    )
                ],
            )
            for p in e["significant_decreases"][:10]:
                L.append(
                    f"- decrease: level {p['low_level']:g} → {p['high_level']:g}: p90 {_fmt(p['b_low'])} → "
                    f"{_fmt(p['b_high'])} m (CIs {_ci(*p['ci_low'])} vs {_ci(*p['ci_high'])})"
                )
            L.append("")
    elif num == 3:
        L.append(
            f"Level sweep: b(0) = {_fmt(ev['b0'])} m, b at the smallest positive level "
            f"{ev['levels'][1]:g} = {_fmt(ev['b_smallest_positive'])} m, b({ev['nominal_level']:g}) = "
            f"{_fmt(ev['b_nominal'])} m → vanishing criterion {'met' if ev['vanishing'] else 'not met'}."
        )
        L.append("")
        L.append("Noise-free floor p90 [m] (rows Ts [s], columns ε [m/s]):")
        L.append("")
        L += _table(
            ["Ts \\ ε", *[f"{e:g}" for e in ev["eps"]]],
            [
                [f"{t:g}", *[f"{_fmt(v)} {_ci(lo, hi)}" for v, lo, hi in zip(row, rl, rh)]]
                for t, row, rl, rh in zip(ev["Ts"], ev["floor_p90"], ev["floor_ci_low"], ev["floor_ci_high"])
            ],
        )
        L.append("")
        L.append(
            f"Floor max/min over the grid {_fmt(ev['floor_ratio_max_min'])} (largest ratio along ε at fixed Ts "
            f"{_fmt(ev['max_ratio_along_eps'])}, along Ts at fixed ε {_fmt(ev['max_ratio_along_Ts'])}); "
            f"log-log least-squares slopes: ∂log b/∂log ε = {_fmt(ev['loglog_slopes']['p_eps'])}, "
            f"∂log b/∂log Ts = {_fmt(ev['loglog_slopes']['p_Ts'])}."
        )
        L.append("")
        L.append(
            "Non-monotone steps (floor significantly lower, by > 5 %, at the larger ε or Ts; reported, not scored):"
        )
        L.append("")
        for d in ev["significant_decreases"] or []:
            fixed = f"Ts = {d['Ts']:g} s" if d["axis"] == "eps" else f"ε = {d['eps']:g} m/s"
            L.append(f"- {d['axis']} {d['from']:g} → {d['to']:g} at {fixed}: {_fmt(d['b_from'])} → {_fmt(d['b_to'])} m")
        if not ev["significant_decreases"]:
            L.append("- none")
    elif num == 4:
        for e in ev["per_radius"]:
            L.append(
                f"*{e['label']}* — a* = {_fmt(e['a_star'])} (a*/U1 = {_fmt(e['a_star_over_U1'])}; last good level "
                f"{_fmt(e['last_good_level'])}; triggered by: {e.get('trigger', 'n/a')}; p90(a*)/p90(first level) = "
                f"{_fmt(e.get('p90_ratio_a_star_over_first'))}), sub-verdict **{e['verdict']}**"
            )
            L.append("")
            L += _table(
                ["level", "p90 [m]", "lost fraction", "p90(a)/p90(a/2)"],
                list(zip(e["levels"], e["p90"], e["lost_frac"], e["jump_per_doubling"])),
            )
            L.append("")
    elif num == 5:
        K, Lm, R0 = ev["k"], ev["lam"], ev["r0"]
        L.append(
            f"Convergence probability (rows k, λ; columns r0 [m]); ROA = largest r0 with ≥ {ev['roa_prob']:.0%}; "
            "bound = p90 of converged vehicles at the smallest r0."
        )
        L.append("")
        rows = []
        for a, kk in enumerate(K):
            for b, ll in enumerate(Lm):
                rows.append(
                    [
                        kk,
                        ll,
                        *[f"{p:.3f}" for p in ev["conv_prob"][a][b]],
                        ev["roa"][a][b],
                        f"{_fmt(ev['bound_p90'][a][b])} {_ci(ev['bound_ci_low'][a][b], ev['bound_ci_high'][a][b])}",
                    ]
                )
        L += _table(["k", "λ", *[f"r0={r:g}" for r in R0], "ROA [m]", "bound [m]"], rows)
        L.append("")
        L.append(
            f"Trade-off in k per λ ({', '.join(f'{x:g}' for x in Lm)}): {ev['tradeoff_in_k_per_lam']}; "
            f"in λ per k: {ev['tradeoff_in_lam_per_k']}. Distribution of window-max ‖e‖ of all non-diverged "
            f"vehicles (threshold check): {ev['ult_histogram_counts']}."
        )
    elif num == 6:
        L += _table(
            ["cell", "D-margin", "feas. margin", "p90 [m]", "95 % CI", "converged", "lost"],
            [
                [c["label"], c["d_margin"], c["f_margin"], c["p90"], _ci(*c["ci"]), c["conv"], c["lost"]]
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
                    f"{_fmt(p['edge_margin'])}) p90 {_fmt(p['edge_p90'])} m vs R = {p['far_radius']:g} m (margin "
                    f"{_fmt(p['far_margin'])}) p90 {_fmt(p['far_p90'])} m; Spearman(margin, p90) = "
                    f"{_fmt(p['spearman_margin_p90'])}"
                )
            else:
                L.append(
                    f"- v = {p['speed']:g} m/s: edge R = {p['edge_radius']:g} m (margin {_fmt(p['edge_margin'])}) "
                    f"p90 {_fmt(p['edge_p90'])} m vs far R = {p['far_radius']:g} m (margin {_fmt(p['far_margin'])}) "
                    f"p90 {_fmt(p['far_p90'])} m → {p['result']}; Spearman(margin, p90) = "
                    f"{_fmt(p['spearman_margin_p90'])}"
                )
        L.append(
            f"- not D-feasible cells: {ev['not_d_feasible']}; converging ≥ 99 % outside the D-feasible set: "
            f"{', '.join(ev['converged_outside']) or 'none'}"
        )
    elif num == 7:
        L += _table(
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
                    f"{_fmt(c['median_t_pos'])} / {_fmt(c['p90_t_pos'])}",
                    f"{_fmt(c['median_t_theta'])} / {_fmt(c['p90_t_theta'])}",
                    c["median_diff"],
                    _ci(*c["diff_ci"]),
                    c["frac_theta_first"],
                    c["result"],
                ]
                for c in ev["cells"]
            ],
        )
    return L


def write_report(report: dict[str, Any], out: str | Path) -> tuple[Path, Path]:
    """Write ``theorem6.json`` (without the plot arrays) and ``theorem6.md``."""
    from ...util.io import atomic_write_text

    out = Path(out)
    js = {k: v for k, v in report.items() if k != "plot"}
    pj = out / "theorem6.json"
    atomic_write_text(pj, json.dumps(_json_clean(js), indent=1, ensure_ascii=False) + "\n")
    pm = out / "theorem6.md"
    atomic_write_text(pm, render_markdown(_json_clean(js)))
    return pj, pm


def check_theorem6(
    out: str | Path,
    *,
    quick: bool = False,
    vehicles: int | None = None,
    studies_dir: str | Path | None = None,
    log: Callable[[str], None] | None = None,
    figures: bool = True,
    reuse: bool = False,
) -> dict[str, Any]:
    """Run the sweeps, evaluate the seven claims, write figures, JSON and Markdown
    into ``out``; returns the report dict."""
    import jax

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    data = run_sweeps(out, quick=quick, vehicles=vehicles, studies_dir=studies_dir, log=log, reuse=reuse)
    t_sweeps = time.perf_counter() - t0
    report = evaluate(data)
    report["meta"] = {
        "quick": quick,
        "vehicles_override": vehicles,
        "vehicles_note": ", ".join(f"{n}: {len(d.cfgs)}×{d.study.settings.vehicles}" for n, d in data.items()),
        "sweep_wall_s": {n: d.wall_s for n, d in data.items()},
        "reused_sweeps": [n for n, d in data.items() if d.extra.get("reused")],
        "sweeps_s": t_sweeps,
        **environment(),
        "float": "float64" if jax.config.read("jax_enable_x64") else "float32",
    }
    if figures:
        from ...figures.theorem6 import theorem6_figures

        theorem6_figures(report["plot"], out, FIGURES)
    report["meta"]["wall_s"] = time.perf_counter() - t0
    write_report(report, out)
    return report
