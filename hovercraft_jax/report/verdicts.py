"""The verdicts a run folder states, with their rules and sensitivity labels, read from the
files the run wrote: the Theorem 6 claims (``theorem6.json``), a calibration's quality
(``calibration.json``), a replay's typicality (``replay.json``), a tuning's validation
(``validation.csv``: feasible or not per gains and cell) and a certificate's check
(``certify.json``: certified or not per cell and level).  A kind that judges nothing states
no verdict, and the report says so."""

from __future__ import annotations

import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..study.run_folder import Run
from .tables import number_text

__all__ = ["VerdictRow", "verdicts", "NO_VERDICT"]

#: what the verdict table says of a kind that judges nothing
NO_VERDICT = {
    "sweep": "a sweep estimates (the summary table below) and states no verdict",
    "worst-case": "a worst-case search reports the worst error it found (tables below) and states no verdict",
    "tail": "a tail estimate reports probabilities with intervals (tables below) and states no verdict",
    "simulate": "a single simulation states no verdict",
    "bench": "a benchmark measures rates (tables below) and states no verdict",
    "sensitivity": "a sensitivity analysis reports indices with intervals (tables below) and states no verdict",
}


@dataclass(frozen=True)
class VerdictRow:
    """One verdict: ``name`` (what is judged), ``verdict`` (its label), ``key`` (the number it
    rests on, or empty), ``rule`` (how the label follows from the evidence), ``sensitivity``
    (``robust``/``fragile (variants)`` or empty) and ``variants`` (variant: label, why)."""

    name: str
    verdict: str
    key: str
    rule: str
    sensitivity: str = ""
    variants: tuple[str, ...] = ()


def _theorem6(run: Run) -> list[VerdictRow]:
    claims = run.json("theorem6.json").get("claims", {})
    out = []
    for num, c in claims.items():
        sens = c.get("sensitivity") or []
        fragile = c.get("fragile") or []
        label = f"fragile ({', '.join(fragile)})" if fragile else (f"robust ({len(sens)} variants)" if sens else "")
        out.append(
            VerdictRow(
                name=f"{num}. {c.get('title', '')}",
                verdict=str(c.get("label", "")),
                key=str(c.get("key", "")),
                rule=str(c.get("rule", "")),
                sensitivity=label,
                variants=tuple(f"{s.get('variant')}: {s.get('label')} ({s.get('why')})" for s in sens),
            )
        )
    return out


def _calibrate(run: Run) -> list[VerdictRow]:
    q = run.json("calibration.json").get("quality", {})
    reasons = "; ".join(str(r) for r in q.get("reasons") or ())
    return [VerdictRow(name="fit quality", verdict=str(q.get("verdict", "")), key=reasons, rule=str(q.get("rule", "")))]


def _replay(run: Run) -> list[VerdictRow]:
    v = run.json("replay.json").get("verdict", {})
    shown = ("error_percentile", "switching_percentile", "inside_fraction")
    key = ", ".join(f"{k} = {v[k]:.4g}" for k in shown if k in v)
    label = "typical" if v.get("typical") else "atypical"
    return [
        VerdictRow(name="the flown log against the model's runs", verdict=label, key=key, rule=str(v.get("rule", "")))
    ]


def _tune(run: Run) -> list[VerdictRow]:
    if "validation.csv" not in run.files:
        return []
    text = run.study_text()
    least = tomllib.loads(text).get("tune", {}).get("min_converged") if text is not None else None
    rule = (
        f"feasible iff, on fresh seeds, the converged fraction is at least [tune] min_converged"
        f"{f' = {least:g}' if isinstance(least, (int, float)) else ''} and the objective is finite"
    )
    out = []
    for r in run.table("validation.csv"):
        cell = ", ".join(f"{k} = {r[k]}" for k in r if k.startswith("reference.") or k.startswith("vehicle."))
        low, high = number_text(r.get("ci_low", "")), number_text(r.get("ci_high", ""))
        key = f"{r.get('objective', '')} = {number_text(r.get('value', ''))} [{low}, {high}]"
        key += f"; converged {number_text(r.get('converged', ''))}"
        out.append(
            VerdictRow(
                name=f"{r.get('gains', '')} gains, cell {r.get('cell', '')} ({cell})",
                verdict="feasible" if r.get("feasible") == "True" else "not feasible",
                key=key,
                rule=rule,
            )
        )
    return out


def _certify(run: Run) -> list[VerdictRow]:
    if "certify.json" not in run.files:
        return []
    rule = (
        "certified iff every cell of the set maps into the set, under the exact flow and the RK4 map, "
        "for every command the law may give from it (branch and bound to the run's depth); "
        "not certified: a cell still fails (the table below and failing_cells.csv)"
    )
    out = []
    for cell in run.json("certify.json").get("cells", []):
        for lv in cell.get("levels", []):
            if lv.get("certified"):
                key = f"U = {number_text(lv.get('U'))} m"
            else:
                left = lv.get("failing_exits")
                key = f"{lv.get('failing_cells')} failing cells ({left} left by simulated trajectories)"
            out.append(
                VerdictRow(
                    name=f"{cell.get('label', '')}, noise and disturbance level {number_text(lv.get('level'))}",
                    verdict="certified" if lv.get("certified") else "not certified",
                    key=key,
                    rule=rule,
                )
            )
    return out


_READERS: dict[str, Callable[[Run], list[VerdictRow]]] = {
    "certify": _certify,
    "theorem6": _theorem6,
    "calibrate": _calibrate,
    "replay": _replay,
    "tune": _tune,
}


def verdicts(run: Run) -> tuple[list[VerdictRow], str]:
    """The verdicts ``run`` states, and the sentence shown instead where it states none."""
    reader: Callable[[Run], list[VerdictRow]] | None = _READERS.get(run.kind)
    found: list[Any] = reader(run) if reader is not None else []
    return found, "" if found else NO_VERDICT.get(run.kind, f"this {run.kind} run states no verdict")
