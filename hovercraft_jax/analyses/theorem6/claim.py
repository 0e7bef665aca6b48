"""Theorem 6 checker: what one claim is (:class:`Claim`, an entry of the registry) and
what evaluating it gives (:class:`ClaimOutcome`)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from .definitions import Thresholds
from .sweeps import SweepData
from .verdict import Verdict

__all__ = ["Claim", "ClaimOutcome"]


@dataclass(frozen=True)
class ClaimOutcome:
    """The result of evaluating one claim on the sweeps: the :class:`Verdict` (with its
    evidence), the method and conditions (words / JSON-ready dict), the one-line key
    number and the plain data its figure is drawn from."""

    verdict: Verdict
    method: str
    conditions: dict[str, Any]
    key: str
    plot: Any


@dataclass(frozen=True)
class Claim:
    """One claim of MODEL.md §6: its number, title and statement; ``evaluate`` (the sweeps
    by sub-study name and the :class:`~.definitions.Thresholds` -> :class:`ClaimOutcome`), ``note``
    (the outcome's evidence -> a caveat,
    '' for none), ``evidence_md`` (the JSON-cleaned evidence -> Markdown lines) and the file
    name of its figure."""

    number: int
    title: str
    statement: str
    evaluate: Callable[[Mapping[str, SweepData], Thresholds], ClaimOutcome]
    note: Callable[[dict[str, Any]], str]
    evidence_md: Callable[[dict[str, Any]], list[str]]
    figure: str
