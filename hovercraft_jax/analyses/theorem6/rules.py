"""Theorem 6 checker: the verdict rules shared by all claims (:class:`Verdict`, :func:`combine`,
:func:`bound_ci`) and the rules of claims 1, 2 and 7 (claims 3-4: :mod:`.rules_bound`, 5-6:
:mod:`.rules_region`).

Each ``rule_*`` is a pure function of metric arrays (NumPy in) and the pre-registered
:class:`~.definitions.Thresholds` that returns a :class:`Verdict`: one of
:data:`~.definitions.VERDICTS`, the rule that produced it (stated in words), the evidence (a
JSON-ready dict) and, for a conditional verdict, the committed domain it holds in.  Every rule
can return ``violated`` on synthetic data built to contradict it (tested).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ...mc.stats import clopper_pearson_upper, isotonic_fit, quantile_order_ci
from .definitions import DEFAULT, VERDICTS, Thresholds

__all__ = [
    "Verdict",
    "combine_verdicts",
    "json_float",
    "bound_ci",
    "significantly_below",
    "rule_boundedness",
    "rule_monotone",
    "rule_transient",
]


@dataclass(frozen=True)
class Verdict:
    """The outcome of a rule: ``verdict`` (one of :data:`VERDICTS`), the ``rule`` that gave it
    (words), the ``evidence`` (JSON-ready dict of the numbers it was computed from) and
    ``domain``: for a conditional verdict, the committed domain inside which it is given
    ('' for an unconditional one)."""

    verdict: str
    rule: str
    evidence: dict[str, Any]
    domain: str = ""

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict {self.verdict!r} not in {VERDICTS}")

    @property
    def label(self) -> str:
        """The verdict with its domain: ``supported``, or ``supported within D-margin < 0.2``."""
        return f"{self.verdict} within {self.domain}" if self.domain else self.verdict

    def to_dict(self) -> dict[str, Any]:
        """``{"verdict", "rule", "evidence"}`` (+ ``"domain"`` when conditional; the evidence dict itself)."""
        out = {"verdict": self.verdict, "rule": self.rule, "evidence": self.evidence}
        if self.domain:
            out["domain"] = self.domain
        return out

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


def combine_verdicts(verdicts: Sequence[str]) -> str:
    """Overall verdict of several sub-verdicts: any ``violated`` -> violated; all
    ``supported`` -> supported; otherwise inconclusive."""
    if any(v == "violated" for v in verdicts):
        return "violated"
    if verdicts and all(v == "supported" for v in verdicts):
        return "supported"
    return "inconclusive"


def bound_ci(x: Any, th: Thresholds = DEFAULT, *, q: float | None = None) -> tuple[float, float, float]:
    """The bound b of a sample ``x`` of window-max errors [m] (lost vehicles as +inf where a rule
    counts them): its ``q`` (default :attr:`~.definitions.Thresholds.q_bound`) quantile with the
    distribution-free order-statistic ``th.conf`` interval, ``(estimate, low, high)``; an end the
    sample is too small for is NaN (never significant), all three NaN for an empty sample."""
    q = th.q_bound if q is None else q
    a = np.asarray(x, float).ravel()
    if a.size == 0:
        return float("nan"), float("nan"), float("nan")
    lo, hi = quantile_order_ci(a, q, conf=th.conf)
    with np.errstate(invalid="ignore"):
        est = float(np.quantile(a, q))
    if np.isnan(est) and np.isinf(a).any():  # the quantile falls among the lost (+inf) vehicles
        est = float("inf")
    return est, lo, hi


def significantly_below(a: tuple[float, float, float], b: tuple[float, float, float], material: float) -> bool:
    """``a`` significantly (disjoint intervals) and materially (by more than ``material``) below ``b``."""
    return bool(a[2] < b[1] and a[0] < (1 - material) * b[0])


def rule_boundedness(lost: Sequence[int], n: Sequence[int], th: Thresholds = DEFAULT) -> Verdict:
    """Claim 1.  ``lost[i]`` of ``n[i]`` vehicles lost in D-feasible cell ``i``.

    Pooled fraction p̂ = Σlost/Σn with the one-sided ``th.cp_conf`` Clopper–Pearson upper
    bound p_u.  Rule: *violated* if any vehicle is lost (a counterexample to "every run stays
    bounded"); *supported* if none is lost and p_u ≤ ``th.bounded_tol``; otherwise (none lost
    but too few runs to push p_u below the tolerance) *inconclusive*.
    """
    x, m = int(np.sum(lost)), int(np.sum(n))
    conf, tol = th.cp_conf, th.bounded_tol
    pu = clopper_pearson_upper(x, m, conf) if m else float("nan")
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
        f"violated if any D-feasible run is lost; supported if none is and the one-sided {conf:.4g} "
        f"Clopper–Pearson upper bound on the lost fraction is ≤ {tol:g}; else inconclusive"
    )
    return Verdict(v, rule, ev)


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
