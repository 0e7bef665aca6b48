"""Theorem 6 checker: the rules of claims 3 (the floor and the approach to it) and 4 (the
smallness condition).  Pure functions of metric arrays and :class:`~.definitions.Thresholds`."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...mc.breakdown import breakdown_level
from .definitions import DEFAULT, Thresholds
from .rules import Verdict, bound_ci, json_float, significantly_below

__all__ = ["floor_envelope", "rule_floor", "rule_smallness"]


def floor_envelope(eps: float, Ts: float, *, lam: float, U1: float, th: Thresholds = DEFAULT) -> float:
    """The committed floor envelope [m]: ``floor_k × (ε + U1·Ts) / λ`` — the hysteresis half-width
    ε [m/s] plus the speed one sample period of full thrust adds (U1 [m/s²] × Ts [s]), turned
    into a position error by the position loop's rate λ [1/s]."""
    return float(th.floor_k * (eps + U1 * Ts) / lam)


def rule_floor(
    levels: Sequence[float],
    level_samples: Sequence[np.ndarray],
    Ts: Sequence[float],
    eps: Sequence[float],
    floor_samples: Sequence[Sequence[np.ndarray]],
    *,
    lam: float,
    U1: float,
    th: Thresholds = DEFAULT,
) -> Verdict:
    """Claim 3: what eq. (39) states about the floor, a class-K bound γK(ε + δ̄ + ν̄).

    ``level_samples[i]``: ``ult`` [m] at ``levels[i]`` (levels[0] = 0) at the default ε, Ts;
    ``floor_samples[t][e]``: ``ult`` at level 0 for ``Ts[t]`` [s], ``eps[e]`` [m/s]; ``lam`` [1/s],
    ``U1`` [m/s²] of those runs.  Positive levels below ``th.min_level`` are left out.

    (F) *floor under the envelope*: in every (ε, Ts) cell b₀ ≤ :func:`floor_envelope`; a cell
    whose whole interval lies above it contradicts F.  (A) *approach*: the excess over the
    floor at the smallest positive level a_min is at most ``approach_rho`` × the excess at the
    nominal level a_nom (needs a_min ≤ a_nom / ``approach_span``): supported when the upper
    end of the one excess is below ρ × the lower end of the other, contradicted when the lower
    end is above ρ × the upper end, or when b(0) lies significantly above b(a_nom).  Rule:
    *violated* if F or A is contradicted; *supported* if both hold with ≥ ``min_n`` vehicles per
    cell; else inconclusive.  Non-monotone steps of the floor along ε or Ts (significant and
    material) are reported: a class-K bound of ε does not force the floor itself to be monotone."""
    lv_all = np.asarray(levels, dtype=float)
    if lv_all.size == 0 or lv_all[0] != 0.0:
        raise ValueError("rule_floor: levels[0] must be 0")
    keep = [i for i, a in enumerate(lv_all) if a == 0.0 or a >= th.min_level]
    lv = lv_all[keep]
    b = [bound_ci(level_samples[i], th) for i in keep]
    n_levels = [int(np.size(level_samples[i])) for i in keep]
    k_nom = int(np.argmin(np.abs(lv - th.nominal_level)))
    b0, bn = b[0], b[k_nom]
    a_min = float(lv[1]) if lv.size > 1 else float("nan")
    b1 = b[1] if lv.size > 1 else (float("nan"),) * 3
    applicable = bool(lv.size > 2 and 0 < k_nom and a_min <= lv[k_nom] / th.approach_span)
    rho = th.approach_rho
    approach_ok = applicable and bool(b1[2] - b0[1] <= rho * (bn[1] - b0[2]))
    approach_bad = applicable and bool(b1[1] - b0[2] > rho * (bn[2] - b0[1]))
    floor_above_nominal = bool(b0[1] > bn[2])
    A = "contradicted" if (approach_bad or floor_above_nominal) else ("holds" if approach_ok else "unclear")
    T, E = np.asarray(Ts, float), np.asarray(eps, float)
    grid = np.full((T.size, E.size, 3), np.nan)
    env = np.zeros((T.size, E.size))
    ns = np.zeros((T.size, E.size), int)
    for t in range(T.size):
        for e in range(E.size):
            grid[t, e] = bound_ci(floor_samples[t][e], th)
            env[t, e] = floor_envelope(float(E[e]), float(T[t]), lam=lam, U1=U1, th=th)
            ns[t, e] = np.size(floor_samples[t][e])
    above = [
        {"Ts": float(T[t]), "eps": float(E[e]), "p90": json_float(grid[t, e, 0]), "envelope": float(env[t, e])}
        for t in range(T.size)
        for e in range(E.size)
        if grid[t, e, 1] > env[t, e]
    ]
    under = bool(np.all(grid[:, :, 2] <= env))
    F = "contradicted" if above else ("holds" if under else "unclear")

    def drops(g: np.ndarray, along: np.ndarray, other: np.ndarray, along_name: str, other_name: str) -> list:
        return [
            {
                "axis": along_name,
                other_name: float(other[o]),
                "from": float(along[a1]),
                "to": float(along[a2]),
                "b_from": json_float(g[o, a1, 0]),
                "b_to": json_float(g[o, a2, 0]),
            }
            for o in range(g.shape[0])
            for a1 in range(g.shape[1])
            for a2 in range(a1 + 1, g.shape[1])
            if significantly_below(tuple(g[o, a2]), tuple(g[o, a1]), th.material)
        ]

    decreases = drops(grid, E, T, "eps", "Ts") + drops(grid.transpose(1, 0, 2), T, E, "Ts", "eps")
    enough = bool(ns.min() >= th.min_n and min(n_levels) >= th.min_n) if ns.size else False
    ev = {
        "levels": lv.tolist(),
        "n_levels": n_levels,
        "b": [json_float(x[0]) for x in b],
        "b_ci": [[json_float(x[1]), json_float(x[2])] for x in b],
        "b0": json_float(b0[0]),
        "b_nominal": json_float(bn[0]),
        "nominal_level": float(lv[k_nom]),
        "smallest_positive_level": json_float(a_min),
        "b_smallest_positive": json_float(b1[0]),
        "excess_smallest": json_float(b1[0] - b0[0]),
        "excess_nominal": json_float(bn[0] - b0[0]),
        "approach_applicable": applicable,
        "approach": A,
        "Ts": T.tolist(),
        "eps": E.tolist(),
        "lam": lam,
        "U1": U1,
        "floor_p90": [[json_float(v) for v in row] for row in grid[:, :, 0]],
        "floor_ci_low": [[json_float(v) for v in row] for row in grid[:, :, 1]],
        "floor_ci_high": [[json_float(v) for v in row] for row in grid[:, :, 2]],
        "envelope": env.tolist(),
        "max_floor_over_envelope": json_float(np.nanmax(grid[:, :, 0] / env)),
        "cells_above_envelope": above,
        "floor": F,
        "significant_decreases": decreases,
        "min_n": int(ns.min()) if ns.size else 0,
    }
    if "contradicted" in (A, F):
        v = "violated"
    elif A == "holds" and F == "holds" and enough:
        v = "supported"
    else:
        v = "inconclusive"
    rule = (
        f"(F) every noise-free floor b₀(ε, Ts) (p90, {th.conf:.4g} order-statistic interval) below "
        f"{th.floor_k:g} (ε + U1·Ts)/λ, contradicted by a cell whose interval lies above it; (A) with a_min ≤ "
        f"a_nom/{th.approach_span:g} (a_nom = {th.nominal_level:g}): b(a_min) − b(0) ≤ {th.approach_rho:g} "
        "(b(a_nom) − b(0)), interval ends taken against the claim for 'holds' and for it for 'contradicted' "
        "(also contradicted if b(0) lies significantly above b(a_nom)); violated if F or A is contradicted, "
        f"supported if both hold with ≥ {th.min_n} vehicles per cell, else inconclusive (non-monotone steps "
        "in ε or Ts are reported, not scored)"
    )
    return Verdict(v, rule, ev)


def rule_smallness(
    levels: Sequence[float],
    converged: Sequence[int],
    lost: Sequence[int],
    n: Sequence[int],
    p90: Sequence[float],
    *,
    U1: float,
    label: str = "",
    th: Thresholds = DEFAULT,
) -> Verdict:
    """Claim 4 for one reference, as a prediction with committed constants.

    Per level [level units: m/s², m, rad ... as the level scales noise and disturbance]:
    ``converged``, ``lost`` of ``n`` vehicles and the p90 [m] of the window-max error over all
    vehicles (reported).  Each level is *intact*, *broken* or *undecided* by
    :func:`hovercraft_jax.mc.breakdown.level_state` (fewer than ``break_converged`` converge;
    the ``lost`` variant: the same with the vehicles not lost against
    ``1 − break_lost``); a* = the smallest broken level.  Prediction:
    every level ≤ ``c_lo``·U1 is intact and a* ≤ ``c_hi``·U1.  Rule: *violated* if a level ≤
    ``c_lo``·U1 is broken, or every level ≤ ``c_hi``·U1 is intact while the grid reaches
    ``c_hi``·U1; *supported* if the prediction holds; else inconclusive (undecided levels, or
    a grid that reaches neither bound)."""
    lv = np.asarray(levels, float)
    if th.breakdown_by == "lost":  # broken when at least break_lost are lost: fewer than 1 - break_lost kept
        kept = [int(m) - int(x) for x, m in zip(lost, n, strict=True)]
        bd = breakdown_level(lv, kept, n, prob=1.0 - th.break_lost, conf=th.conf)
    else:
        bd = breakdown_level(lv, converged, n, prob=th.break_converged, conf=th.conf)
    states, a_star = bd.states, bd.a_star
    tol = 1 + 1e-9
    low = [i for i in range(lv.size) if lv[i] <= th.c_lo * U1 * tol]
    high = [i for i in range(lv.size) if lv[i] <= th.c_hi * U1 * tol]
    low_bad = any(states[i] == "broken" for i in low)
    low_ok = bool(low) and all(states[i] == "intact" for i in low)
    high_ok = any(states[i] == "broken" for i in high)
    high_bad = bool(lv.max() >= th.c_hi * U1 / tol) and all(states[i] == "intact" for i in high)
    ev = {
        "label": label,
        "levels": lv.tolist(),
        "n": [int(x) for x in n],
        "p90": [json_float(x) for x in p90],
        "lost_frac": [json_float(x / m) if m else None for x, m in zip(lost, n, strict=True)],
        "converged_frac": [json_float(x / m) if m else None for x, m in zip(converged, n, strict=True)],
        "states": list(states),
        "a_star": a_star,
        "a_star_over_U1": json_float(a_star / U1) if a_star is not None else None,
        "c_lo_U1": th.c_lo * U1,
        "c_hi_U1": th.c_hi * U1,
        "breakdown_by": th.breakdown_by,
        "U1": U1,
    }
    if low_bad or high_bad:
        v = "violated"
    elif low_ok and high_ok:
        v = "supported"
    else:
        v = "inconclusive"
    what = (
        f"fewer than {th.break_converged:.0%} converge"
        if th.breakdown_by != "lost"
        else f"at least {th.break_lost:.0%} are lost"
    )
    rule = (
        f"a level is broken when {what} (two-sided {th.conf:.4g} Clopper–Pearson interval entirely on that side; "
        f"intact when entirely on the other); supported if every level ≤ {th.c_lo:g} U1 is intact and some level "
        f"≤ {th.c_hi:g} U1 is broken; violated if a level ≤ {th.c_lo:g} U1 is broken or every level ≤ {th.c_hi:g} "
        "U1 is intact; else inconclusive"
    )
    return Verdict(v, rule, ev)
