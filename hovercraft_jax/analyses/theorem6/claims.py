"""Theorem 6 checker: the registry of the seven claims of MODEL.md §6 (one
:class:`~.claim.Claim` entry each; adding a claim adds one entry) and :func:`evaluate`,
which applies every claim to the sweeps' data and gives a typed :class:`Theorem6Report`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from .bound_claims import BOUNDEDNESS, FLOOR, LEVEL, SMALLNESS
from .claim import Claim, ClaimOutcome
from .data import SweepData
from .region_claims import DFEASIBILITY, TRADEOFF, TRANSIENT
from .rules import Verdict
from .supremum import Supremum

__all__ = ["CLAIMS", "claim_by_number", "ClaimResult", "Theorem6Report", "evaluate"]

#: the registry, in report order
CLAIMS: tuple[Claim, ...] = (BOUNDEDNESS, LEVEL, FLOOR, SMALLNESS, TRADEOFF, DFEASIBILITY, TRANSIENT)

if len({c.number for c in CLAIMS}) != len(CLAIMS) or len({c.figure for c in CLAIMS}) != len(CLAIMS):
    raise RuntimeError("theorem6 registry: claim numbers and figure names must be unique")


def claim_by_number(number: int) -> Claim:
    """The registry entry of claim ``number``."""
    for c in CLAIMS:
        if c.number == number:
            return c
    raise KeyError(f"no claim {number}")


@dataclass(frozen=True)
class ClaimResult:
    """One evaluated claim: the registry entry, its outcome and its note ('' for none)."""

    claim: Claim
    outcome: ClaimOutcome
    note: str

    @property
    def verdict(self) -> Verdict:
        """The claim's verdict (with its rule and evidence)."""
        return self.outcome.verdict

    def to_dict(self) -> dict[str, Any]:
        """The claim's entry of ``theorem6.json``."""
        v = self.outcome.verdict
        return {
            "claim": self.claim.statement,
            "title": self.claim.title,
            "method": self.outcome.method,
            "conditions": self.outcome.conditions,
            "evidence": v.evidence,
            "verdict": v.verdict,
            "rule": v.rule,
            "key": self.outcome.key,
        }


@dataclass(frozen=True)
class Theorem6Report:
    """The evaluated claims (registry order), the run's metadata (``meta``: timings [s],
    sizes, provenance) and the section on the bound's supremum and tail (``None``: not given)."""

    results: tuple[ClaimResult, ...]
    meta: dict[str, Any] = field(default_factory=dict)
    supremum: Supremum | None = None

    @property
    def plot(self) -> dict[int, Any]:
        """The plain data of each claim's figure, by claim number."""
        return {r.claim.number: r.outcome.plot for r in self.results}

    @property
    def notes(self) -> dict[str, str]:
        """The note of each claim, by claim number (as a string)."""
        return {str(r.claim.number): r.note for r in self.results}

    def result(self, number: int) -> ClaimResult:
        """The result of claim ``number``."""
        for r in self.results:
            if r.claim.number == number:
                return r
        raise KeyError(f"no claim {number}")

    def with_meta(self, **meta: Any) -> Theorem6Report:
        """A copy with ``meta`` merged into the metadata."""
        return replace(self, meta=self.meta | meta)

    def to_dict(self) -> dict[str, Any]:
        """The content of ``theorem6.json`` (before JSON cleaning): ``claims``, ``notes``, ``meta``."""
        out = {
            "claims": {str(r.claim.number): r.to_dict() for r in self.results},
            "notes": self.notes,
            "meta": self.meta,
        }
        if self.supremum is not None:
            out["supremum"] = self.supremum.to_dict()
        return out


def evaluate(data: Mapping[str, SweepData], claims: tuple[Claim, ...] = CLAIMS) -> Theorem6Report:
    """Apply every claim of ``claims`` to the sweeps (by sub-study name); ``meta`` is left empty."""
    results = []
    for c in claims:
        outcome = c.evaluate(data)
        results.append(ClaimResult(claim=c, outcome=outcome, note=c.note(outcome.verdict.evidence)))
    return Theorem6Report(results=tuple(results))
