"""Theorem 6 claim 3, the vanishing floor: as the noise and disturbance vanish the bound tends
to a small floor set by the hysteresis width ε and the sampling period Ts (γK(ε) in eq. 39;
MODEL.md §6.2).

The rule (:func:`rule_floor`: (A) the approach to the floor along the level, (F) the floor
under its envelope :func:`floor_envelope` on an ε × Ts grid; pure: samples in,
:class:`~.verdict.Verdict` out), its sensitivity variants (:data:`FLOOR_VARIANTS`) and its
registry entry :data:`FLOOR` (evaluation, note, evidence table, figure)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ...core.params import VehicleParams
from .claim import Claim, ClaimOutcome
from .definitions import DEFAULT, Thresholds, Variant
from .sweeps import SweepData
from .text import ci_text, fmt, table
from .verdict import Verdict, bound_ci, json_float, significantly_below

__all__ = ["floor_envelope", "rule_floor", "FLOOR_VARIANTS", "FLOOR"]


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
    approach = _approach_evidence(levels, level_samples, th)
    floor, ns = _floor_evidence(Ts, eps, floor_samples, lam=lam, U1=U1, th=th)
    A, F = approach["approach"], floor["floor"]
    n_levels = approach["n_levels"]
    enough = bool(ns.min() >= th.min_n and min(n_levels) >= th.min_n) if ns.size else False
    if "contradicted" in (A, F):
        v = "violated"
    elif A == "holds" and F == "holds" and enough:
        v = "supported"
    else:
        v = "inconclusive"
    return Verdict(v, _floor_rule_text(th), approach | floor)


def _approach_evidence(levels: Sequence[float], level_samples: Sequence[np.ndarray], th: Thresholds) -> dict[str, Any]:
    """(A) of claim 3, the approach to the floor along the level: b(a) with its interval at level 0
    and the levels ≥ ``th.min_level``, the excess over b(0) at the smallest positive level a_min
    and at the nominal level a_nom [m], and whether it shrinks by ``approach_rho`` between them
    (``approach``: holds, contradicted or unclear; contradicted also when b(0) lies significantly
    above b(a_nom)).  The evidence entries from ``levels`` to ``approach``."""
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
    return {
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
    }


def _floor_evidence(
    Ts: Sequence[float],
    eps: Sequence[float],
    floor_samples: Sequence[Sequence[np.ndarray]],
    *,
    lam: float,
    U1: float,
    th: Thresholds,
) -> tuple[dict[str, Any], np.ndarray]:
    """(F) of claim 3, the noise-free floor on the ε × Ts grid: per cell b₀ with its interval
    against :func:`floor_envelope` [m] (``floor``: holds if every interval lies below its
    envelope, contradicted if one lies above, else unclear) and the floor's non-monotone steps
    along ε and Ts (reported).  The evidence entries from ``Ts`` to ``min_n``, and the vehicles
    per cell (Ts, ε)."""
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
    decreases = _floor_steps(grid, E, T, "eps", "Ts", th) + _floor_steps(grid.transpose(1, 0, 2), T, E, "Ts", "eps", th)
    ev = {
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
    return ev, ns


def _floor_steps(
    g: np.ndarray, along: np.ndarray, other: np.ndarray, along_name: str, other_name: str, th: Thresholds
) -> list[dict[str, Any]]:
    """The non-monotone steps of the floor along one axis of the grid ``g`` (other axis, axis
    ``along``, (b, low, high)): every pair of values of ``along`` at which b₀ is significantly
    and materially lower at the larger one, at each value of ``other``."""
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


def _floor_rule_text(th: Thresholds) -> str:
    """The rule of claim 3 in words, with its thresholds."""
    return (
        f"(F) every noise-free floor b₀(ε, Ts) (p90, {th.conf:.4g} order-statistic interval) below "
        f"{th.floor_k:g} (ε + U1·Ts)/λ, contradicted by a cell whose interval lies above it; (A) with a_min ≤ "
        f"a_nom/{th.approach_span:g} (a_nom = {th.nominal_level:g}): b(a_min) − b(0) ≤ {th.approach_rho:g} "
        "(b(a_nom) − b(0)), interval ends taken against the claim for 'holds' and for it for 'contradicted' "
        "(also contradicted if b(0) lies significantly above b(a_nom)); violated if F or A is contradicted, "
        f"supported if both hold with ≥ {th.min_n} vehicles per cell, else inconclusive (non-monotone steps "
        "in ε or Ts are reported, not scored)"
    )


#: the sensitivity variants of claim 3 (:data:`~.claims.VARIANTS`)
FLOOR_VARIANTS: tuple[Variant, ...] = (
    Variant("floor_k=0.5", {"floor_k": 0.5}, "a floor envelope half as high"),
    Variant("approach_rho=0.25", {"approach_rho": 0.25}, "the excess must shrink 4× instead of 2×"),
    Variant("levels from 0.002", {"min_level": 0.002}, "the level grid starting at 0.002 (review: was inconclusive)"),
    Variant("nominal_level=0.1", {"nominal_level": 0.1}, "the excess measured from level 0.1"),
)


def _evaluate_floor(data: Mapping[str, SweepData], th: Thresholds) -> ClaimOutcome:
    lb = data["level_both"]
    fl = data["floor"]
    Ts = list(fl.study.axes["run.Ts"])
    eps = list(fl.study.axes["gains.eps"])
    fs = [[fl.kept_ult(fl.cells_where({"run.Ts": t, "gains.eps": e})[0], th) for e in eps] for t in Ts]
    lv = [float(c.noise.level) for c in lb.cfgs]
    lam = float(fl.cfgs[0].gains.lam)
    if any(abs(float(c.gains.lam) - lam) > 1e-12 for c in fl.cfgs):
        raise ValueError("claim 3: the floor study must keep gains.lam fixed")
    U1 = float(VehicleParams().U1_fwd)
    r3 = rule_floor(lv, [lb.kept_ult(i, th) for i in range(len(lb.cfgs))], Ts, eps, fs, lam=lam, U1=U1, th=th)
    ev = r3.evidence
    return ClaimOutcome(
        verdict=r3,
        method="(F) the noise-free bound (p90, order-statistic interval) on a grid of ε (hysteresis half-width of "
        "eq. 19, εθ fixed) × Ts (control period) against the committed envelope floor_k (ε + U1·Ts)/λ; (A) b(a) of the "
        "noise + disturbance level sweep at the smallest positive level against b(0) and b(a_nom).",
        conditions={"level_sweep": lb.conditions(), "floor_grid": fl.conditions()},
        key=f"floor ≤ {fmt(ev['max_floor_over_envelope'])} × envelope "
        f"({len(ev['cells_above_envelope'])} cell(s) above), "
        f"b(0) = {fmt(ev['b0'])} m; excess over b(0) at a = {fmt(ev['smallest_positive_level'])}: "
        f"{fmt(ev['excess_smallest'])} m vs {fmt(ev['excess_nominal'])} m at a = {ev['nominal_level']:g} "
        f"(approach {ev['approach']})",
        plot=ev,
    )


def _note_floor(ev: dict[str, Any]) -> str:
    steps = "; ".join(
        f"{d['axis']} {d['from']:g}→{d['to']:g} at "
        + (f"Ts={d['Ts']:g}" if d["axis"] == "eps" else f"ε={d['eps']:g}")
        + f": {fmt(d['b_from'])}→{fmt(d['b_to'])} m"
        for d in ev["significant_decreases"]
    )
    base = (
        "The envelope (ε + U1·Ts)/λ is an upper bound of the class-K form eq. (39) allows, not the floor itself; "
        "the floor lies below it everywhere it is stated to."
    )
    if not steps:
        return base
    return base + f" The floor is not monotone in ε or Ts ({steps}); a class-K bound does not require it to be."


def _md_floor(ev: dict[str, Any]) -> list[str]:
    L = [
        f"(A) Level sweep: b(0) = {fmt(ev['b0'])} m, b({fmt(ev['smallest_positive_level'])}) = "
        f"{fmt(ev['b_smallest_positive'])} m, b({ev['nominal_level']:g}) = {fmt(ev['b_nominal'])} m; excess over the "
        f"floor {fmt(ev['excess_smallest'])} m vs {fmt(ev['excess_nominal'])} m → **{ev['approach']}**"
        + ("" if ev["approach_applicable"] else " (grid does not reach a small enough level)")
        + ".",
        "",
        f"(F) Noise-free floor p90 [m] with its interval, / envelope (ε + U1·Ts)/λ [m] (rows Ts [s], columns ε [m/s]; "
        f"λ = {ev['lam']:g} 1/s, U1 = {ev['U1']:g} m/s²) → **{ev['floor']}**:",
        "",
    ]
    L += table(
        ["Ts \\ ε", *[f"{e:g}" for e in ev["eps"]]],
        [
            [
                f"{t:g}",
                *[f"{fmt(v)} {ci_text(lo, hi)} / {fmt(g)}" for v, lo, hi, g in zip(row, rl, rh, gr, strict=True)],
            ]
            for t, row, rl, rh, gr in zip(
                ev["Ts"], ev["floor_p90"], ev["floor_ci_low"], ev["floor_ci_high"], ev["envelope"], strict=True
            )
        ],
    )
    L += [
        "",
        "Non-monotone steps of the floor (significantly and materially lower at the larger ε or Ts; reported):",
        "",
    ]
    for d in ev["significant_decreases"] or []:
        fixed = f"Ts = {d['Ts']:g} s" if d["axis"] == "eps" else f"ε = {d['eps']:g} m/s"
        L.append(f"- {d['axis']} {d['from']:g} → {d['to']:g} at {fixed}: {fmt(d['b_from'])} → {fmt(d['b_to'])} m")
    if not ev["significant_decreases"]:
        L.append("- none")
    return L


FLOOR = Claim(
    number=3,
    title="Vanishing floor",
    statement="As the noise and disturbance vanish the bound tends to a small floor set by the "
    "hysteresis width ε and the sampling period Ts, the residual error of the discrete actuation "
    "(MODEL.md §6.2; γK(ε) in eq. 39).",
    evaluate=_evaluate_floor,
    note=_note_floor,
    evidence_md=_md_floor,
    figure="theorem6_c3_floor.png",
)
