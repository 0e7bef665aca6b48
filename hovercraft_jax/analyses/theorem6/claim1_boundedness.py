"""Theorem 6 claim 1, boundedness: every D-feasible run stays bounded (MODEL.md §6.1, eq. 39).

The rule (:func:`rule_boundedness`, pure: counts in, :class:`~.verdict.Verdict` out), its
sensitivity variants (:data:`BOUNDEDNESS_VARIANTS`) and its registry entry
:data:`BOUNDEDNESS` (evaluation on the radius × speed sweep, note, evidence table, figure)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ...mc.stats import clopper_pearson_lower, clopper_pearson_upper, zero_failure_certificate
from .claim import Claim, ClaimOutcome
from .definitions import DEFAULT, Thresholds, Variant
from .sweeps import SweepData
from .text import fmt, table
from .verdict import Verdict, json_float

__all__ = ["rule_boundedness", "BOUNDEDNESS_VARIANTS", "BOUNDEDNESS"]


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


#: the sensitivity variants of claim 1 (:data:`~.claims.VARIANTS`)
BOUNDEDNESS_VARIANTS: tuple[Variant, ...] = (
    Variant("cp_conf=0.95", {"cp_conf": 0.95}, "a lower confidence for the bound"),
    Variant("bounded_tol=1e-4", {"bounded_tol": 1e-4}, "a ten times smaller tolerated lost fraction"),
    Variant("escape_size=0.5", {"escape_size": 0.5}, "lost already at init.offset + R/2"),
)


def _evaluate_boundedness(data: Mapping[str, SweepData], th: Thresholds) -> ClaimOutcome:
    rs = data["radius_speed"]
    feas = [i for i in range(len(rs.cfgs)) if rs.d_margin[i] > 0]
    lost = [int(rs.lost(i, th).sum()) for i in feas]
    n = [int(rs.ult(i).size) for i in feas]
    per_cell = [
        {
            "radius": rs.cfgs[i].reference.radius,
            "speed": rs.cfgs[i].reference.speed,
            "d_margin": json_float(rs.d_margin[i]),
            "lost": lost[k],
            "n": n[k],
            "max_ult": json_float(rs.ult(i).max()),
            "escape_level": rs.escape_level(i, th),
        }
        for k, i in enumerate(feas)
    ]
    lower_cp = json_float(clopper_pearson_lower(sum(lost), max(sum(n), 1), th.cp_conf)) if sum(n) else None
    cert = zero_failure_certificate(sum(n), 0.95) if sum(n) and not sum(lost) else None
    r1 = rule_boundedness(lost, n, th).with_evidence(
        per_cell=per_cell,
        lower_cp=lower_cp,
        certificate=None if cert is None else dataclasses.asdict(cert) | {"text": cert.text("lost")},
    )
    cells = range(len(rs.cfgs))
    plot = {
        "speed": [rs.cfgs[i].reference.speed for i in cells],
        "radius": [rs.cfgs[i].reference.radius for i in cells],
        "d_margin": rs.d_margin.tolist(),
        "max_ult": [float(rs.ult(i).max()) for i in cells],
        "p99": [float(np.quantile(rs.ult(i), 0.99)) for i in cells],
        "escape": [rs.escape_level(i, th) for i in cells],
        "lost": [int(rs.lost(i, th).sum()) for i in cells],
    }
    return ClaimOutcome(
        verdict=r1,
        method="Pool every D-feasible cell (margin > 0) of the radius × speed sweep at level 0.05; count lost "
        f"vehicles (diverged, or window-max ‖e‖ ≥ init.offset + {th.escape_size:g} × radius); one-sided "
        f"{th.cp_conf:.4g} Clopper–Pearson upper bound on the lost fraction; where none is lost, the zero-failure "
        "certificate at 95 % and the runs the next decade would need.",
        conditions=rs.conditions() | {"d_feasible_cells": len(feas)},
        key=f"{sum(lost)} lost of {sum(n)} runs; {th.cp_conf:.4g} upper bound {fmt(r1.evidence['cp_upper'])}"
        + (f"; {cert.text('lost')}" if cert is not None else ""),
        plot=plot,
    )


def _note_boundedness(ev: dict[str, Any]) -> str:
    return (
        f"Tested at the paper's level 0.05 with starts within 0.5 m and default gains only; the bound "
        f"{fmt(ev['cp_upper'])} is on the lost fraction of these conditions, not of all gains or starts "
        "(claim 5 shows far starts with large gains getting stuck)."
        + (f" Zero-failure certificate: {ev['certificate']['text']}." if ev.get("certificate") else "")
    )


def _md_boundedness(ev: dict[str, Any]) -> list[str]:
    return [
        f"{ev['lost']} lost of {ev['runs']} runs in {ev['cells']} D-feasible cells; observed fraction "
        f"{fmt(ev['fraction'])}; one-sided {ev['cp_conf']:.0%} Clopper–Pearson upper bound "
        f"**{ev['cp_upper']:.3g}** (tolerance {ev['tolerance']:g}).",
        "",
        *table(
            ["v [m/s]", "R [m]", "D-margin", "lost / n", "max ‖e‖ window [m]", "escape level [m]"],
            [
                [c["speed"], c["radius"], c["d_margin"], f"{c['lost']} / {c['n']}", c["max_ult"], c["escape_level"]]
                for c in ev["per_cell"]
            ],
        ),
    ]


BOUNDEDNESS = Claim(
    number=1,
    title="Boundedness",
    statement="Every run on a D-feasible reference with bounded initial error and small noise and "
    "disturbance stays bounded: no vehicle diverges or escapes (MODEL.md §6.1, eq. 39).",
    evaluate=_evaluate_boundedness,
    note=_note_boundedness,
    evidence_md=_md_boundedness,
    figure="theorem6_c1_boundedness.png",
)
