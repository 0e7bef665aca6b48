"""Theorem 6 checker: what every claim's rule builds its verdict with — the :class:`Verdict` it
returns, :func:`combine_verdicts` of sub-verdicts, the bound of a sample with its interval
(:func:`bound_ci`), the significance test (:func:`significantly_below`) and
:func:`json_float` for the evidence.  The rules themselves are in their claims' modules
(``claim1_boundedness`` ... ``claim7_transient``).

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

from ...mc.stats import quantile_order_ci
from .definitions import DEFAULT, VERDICTS, Thresholds

__all__ = [
    "Verdict",
    "combine_verdicts",
    "json_float",
    "bound_ci",
    "significantly_below",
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
