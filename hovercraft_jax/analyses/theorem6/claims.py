"""Theorem 6 checker: the registry of the seven claims of MODEL.md §6, assembled from the
claims' modules (``claim1_boundedness`` ... ``claim7_transient``: each gives one
:class:`~.claim.Claim` entry and its sensitivity variants; adding a claim adds one module and
one line here) and :func:`evaluate_theorem6`, which applies every claim to the sweeps' data
and gives a typed :class:`Theorem6Report`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from .claim import Claim, ClaimOutcome
from .claim1_boundedness import BOUNDEDNESS, BOUNDEDNESS_VARIANTS
from .claim2_level import LEVEL, LEVEL_VARIANTS
from .claim3_floor import FLOOR, FLOOR_VARIANTS
from .claim4_smallness import SMALLNESS, SMALLNESS_VARIANTS
from .claim5_tradeoff import TRADEOFF, TRADEOFF_VARIANTS
from .claim6_dfeasibility import DFEASIBILITY, DFEASIBILITY_VARIANTS
from .claim7_transient import TRANSIENT, TRANSIENT_VARIANTS
from .definitions import DEFAULT, Thresholds, Variant
from .supremum import Supremum
from .sweeps import SweepData
from .verdict import Verdict

__all__ = [
    "CLAIMS",
    "VARIANTS",
    "claim_by_number",
    "Sensitivity",
    "ClaimResult",
    "Theorem6Report",
    "evaluate_theorem6",
    "evaluate_claim",
]

#: each claim with its sensitivity variants, in report order
_ENTRIES: tuple[tuple[Claim, tuple[Variant, ...]], ...] = (
    (BOUNDEDNESS, BOUNDEDNESS_VARIANTS),
    (LEVEL, LEVEL_VARIANTS),
    (FLOOR, FLOOR_VARIANTS),
    (SMALLNESS, SMALLNESS_VARIANTS),
    (TRADEOFF, TRADEOFF_VARIANTS),
    (DFEASIBILITY, DFEASIBILITY_VARIANTS),
    (TRANSIENT, TRANSIENT_VARIANTS),
)

#: the registry, in report order
CLAIMS: tuple[Claim, ...] = tuple(c for c, _ in _ENTRIES)

#: the sensitivity variants of each claim by its number (at least 3 each): a claim whose verdict
#: changes under one of them is labelled *fragile* with the variant that flips it
VARIANTS: dict[int, tuple[Variant, ...]] = {c.number: v for c, v in _ENTRIES}

if len({c.number for c in CLAIMS}) != len(CLAIMS) or len({c.figure for c in CLAIMS}) != len(CLAIMS):
    raise RuntimeError("theorem6 registry: claim numbers and figure names must be unique")


def claim_by_number(number: int) -> Claim:
    """The registry entry of claim ``number``."""
    for c in CLAIMS:
        if c.number == number:
            return c
    raise KeyError(f"no claim {number}")


@dataclass(frozen=True)
class Sensitivity:
    """A claim's verdict under one sensitivity variant (:data:`VARIANTS`): its name,
    what it changes, the verdict and its label (with the domain, :attr:`~.verdict.Verdict.label`)."""

    variant: str
    why: str
    verdict: str
    label: str

    def to_dict(self) -> dict[str, str]:
        """``{variant, verdict, label, why}`` (the entry of ``theorem6.json``'s ``sensitivity`` list)."""
        return {"variant": self.variant, "verdict": self.verdict, "label": self.label, "why": self.why}


@dataclass(frozen=True)
class ClaimResult:
    """One evaluated claim: the registry entry, its outcome, its note ('' for none), its
    verdicts under the sensitivity variants and, for the sequential ``--quick``, how it was
    decided (``sequential``: look, vehicle-runs, why it stopped; None for a full run)."""

    claim: Claim
    outcome: ClaimOutcome
    note: str
    sensitivity: tuple[Sensitivity, ...] = ()
    sequential: dict[str, Any] | None = None

    @property
    def fragile(self) -> tuple[str, ...]:
        """The variants whose verdict (supported, violated, inconclusive) differs from the claim's
        (empty: robust); a variant that only moves a conditional verdict's domain does not count."""
        return tuple(s.variant for s in self.sensitivity if s.verdict != self.outcome.verdict.verdict)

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
            "domain": v.domain or None,
            "label": v.label,
            "rule": v.rule,
            "key": self.outcome.key,
            "sensitivity": [s.to_dict() for s in self.sensitivity],
            "fragile": list(self.fragile),
            **({"sequential": self.sequential} if self.sequential is not None else {}),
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


def _sensitivity(name: str, why: str, v: Verdict) -> Sensitivity:
    return Sensitivity(variant=name, why=why, verdict=v.verdict, label=v.label)


def evaluate_claim(
    claim: Claim,
    data: Mapping[str, SweepData],
    *,
    base: Thresholds = DEFAULT,
    spend: float = 1.0,
    sensitivity: bool = True,
) -> ClaimResult:
    """Evaluate ``claim`` at the thresholds ``base.spent(spend)`` and, with ``sensitivity``, under each
    of its :data:`VARIANTS` (``base`` with the variant's changes, spent alike)."""
    outcome = claim.evaluate(data, base.spent(spend))
    sens = ()
    if sensitivity:
        sens = tuple(
            _sensitivity(v.name, v.why, claim.evaluate(data, base.replace(**v.changes).spent(spend)).verdict)
            for v in VARIANTS.get(claim.number, ())
        )
    return ClaimResult(claim=claim, outcome=outcome, note=claim.note(outcome.verdict.evidence), sensitivity=sens)


def evaluate_theorem6(
    data: Mapping[str, SweepData],
    claims: tuple[Claim, ...] = CLAIMS,
    *,
    base: Thresholds = DEFAULT,
    sensitivity: bool = True,
) -> Theorem6Report:
    """Apply every claim of ``claims`` to the sweeps (by sub-study name) at the pre-registered
    thresholds ``base``, with the sensitivity variants; ``meta`` is left empty."""
    return Theorem6Report(results=tuple(evaluate_claim(c, data, base=base, sensitivity=sensitivity) for c in claims))
