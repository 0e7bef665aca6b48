"""Adaptive sample sizes: a cell adds vehicles in rounds until its p90 is pinned down.

With ``study.target_ci = W > 0`` each cell runs rounds of ``study.round_vehicles = R`` vehicles:
round ``r`` runs vehicles ``[r R, (r + 1) R)`` (the last round up to ``study.vehicles = MAX``), so
the ``n`` vehicles a cell used are its first ``n`` of the fixed per-vehicle key stream and each
one's numbers are those of a single run of them all.  After each round the cell stops when the
95 % distribution-free order-statistic interval
(:func:`~hovercraft_jax.mc.stats.quantile_order_ci`) of the 0.9 quantile of ``ult`` (window-max
``||e||`` [m]) over its non-diverged vehicles has full width ``< W`` (an end beyond the sample,
NaN, is not yet narrow), or when it has ``MAX`` vehicles.  Nothing depends on ``--chunk`` or the
device count: the rule looks only at whole rounds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..mc.stats import quantile_order_ci
from ..mc.summary import SUMMARY_CONF
from .schema import StudySettings

__all__ = [
    "QUANTILE",
    "CONFIDENCE",
    "AdaptiveRule",
    "Stopping",
    "interval_width",
    "decide",
    "stopping_point",
    "run_rounds",
    "stack_padded",
]

#: the quantile whose interval decides, and the interval's confidence: summary.csv's
#: ``ultimate_p90_ci_low``/``_high`` (:data:`~hovercraft_jax.mc.SUMMARY_CONF`)
QUANTILE = 0.9
CONFIDENCE = SUMMARY_CONF


@dataclass(frozen=True)
class AdaptiveRule:
    """The stopping rule of an adaptive sweep: ``target`` ``W`` [m] (full width of the interval),
    ``max_vehicles`` (``MAX``), ``round_vehicles`` (``R``, at most ``MAX``)."""

    target: float
    max_vehicles: int
    round_vehicles: int

    @classmethod
    def of(cls, settings: StudySettings) -> AdaptiveRule | None:
        """The rule of a study's settings (None: ``target_ci = 0``, every cell runs ``vehicles``)."""
        if not settings.target_ci > 0:
            return None
        return cls(float(settings.target_ci), int(settings.vehicles), int(settings.round_vehicles))

    def rounds(self) -> list[tuple[int, int]]:
        """``(start, vehicles)`` of every round up to ``MAX``."""
        R, M = self.round_vehicles, self.max_vehicles
        return [(s, min(R, M - s)) for s in range(0, M, R)]

    def requests(self, chunk: int) -> list[int]:
        """The vehicles each round asks the engine for at chunk size ``chunk``: its own, but a
        last round smaller than one chunk runs a whole chunk (cut after), so every round has the
        same chunk shape and nothing is compiled again."""
        return [max(n, min(int(chunk), self.round_vehicles)) for _, n in self.rounds()]

    def record(self, stops: dict[int, Stopping]) -> dict[str, Any]:
        """``meta.json``'s ``adaptive``: the rule and, per cell, the vehicles used and why it stopped."""
        return {
            "target_ci": self.target,
            "round_vehicles": self.round_vehicles,
            "max_vehicles": self.max_vehicles,
            "cells": {str(i): stops[i].as_dict() for i in sorted(stops)},
        }

    def describe(self) -> str:
        return (
            f"rounds of {self.round_vehicles} vehicles until the 95 % interval of the p90 of the window-max "
            f"||e|| is narrower than {self.target:g} m, up to {self.max_vehicles} vehicles per cell"
        )


@dataclass(frozen=True)
class Stopping:
    """Where a cell stopped: ``vehicles`` used, ``reason`` (``"interval width X < W"`` or
    ``"reached MAX"``), ``width`` [m] of the interval there (None: an end not finite)."""

    vehicles: int
    reason: str
    width: float | None

    def as_dict(self) -> dict[str, Any]:
        return {"vehicles": self.vehicles, "stopped": self.reason, "width": self.width}


def interval_width(ult: Any, diverged: Any) -> float:
    """Full width [m] of the 95 % order-statistic interval of the p90 of ``ult`` over the vehicles
    not ``diverged`` (NaN when an end is beyond the sample)."""
    ok = ~np.asarray(diverged, dtype=bool)
    lo, hi = quantile_order_ci(np.asarray(ult, dtype=float)[ok], QUANTILE, conf=CONFIDENCE)
    return hi - lo


def decide(ult: Any, diverged: Any, rule: AdaptiveRule) -> Stopping | None:
    """Whether a cell whose vehicles so far have ``ult`` and ``diverged`` stops (None: run the next
    round)."""
    n = int(np.asarray(diverged).size)
    w = interval_width(ult, diverged)
    width = float(w) if math.isfinite(w) else None
    if width is not None and width < rule.target:
        return Stopping(n, f"interval width {width:.6g} < {rule.target:g}", width)
    if n >= rule.max_vehicles:
        return Stopping(n, "reached MAX", width)
    return None


def stopping_point(arrays: dict[str, np.ndarray], rule: AdaptiveRule) -> Stopping:
    """The stop of a finished cell's arrays (the rule applied to its prefixes at the round ends):
    how a reused cell file says why it stopped."""
    n = int(np.asarray(arrays["diverged"]).size)
    for start, size in rule.rounds():
        m = min(start + size, n)
        got = decide(arrays["ult"][:m], arrays["diverged"][:m], rule)
        if got is not None or m >= n:
            return got if got is not None else Stopping(n, "reached MAX", None)
    return Stopping(n, "reached MAX", None)


def run_rounds(
    run_part: Callable[[int, int, int, int], dict[str, np.ndarray] | None], rule: AdaptiveRule, *, chunk: int
) -> tuple[dict[str, np.ndarray], Stopping] | None:
    """Run a cell in the rounds of ``rule`` until it stops.  ``run_part(start, vehicles, done,
    used)`` runs ``vehicles`` vehicles from index ``start`` (``done``: the cell's vehicles before
    this round, ``used``: how many of this round's it keeps) and returns their per-vehicle arrays
    (None: stopped between chunks, and so does this); ``chunk``: the run's chunk size (see
    :meth:`AdaptiveRule.requests`).  Returns the cell's arrays and its :class:`Stopping`."""
    parts: list[dict[str, np.ndarray]] = []
    done = 0
    for (start, n), req in zip(rule.rounds(), rule.requests(chunk), strict=True):
        res = run_part(start, req, done, n)
        if res is None:
            return None
        parts.append({k: v[:n] for k, v in res.items()})
        done += n
        got = decide(np.concatenate([p["ult"] for p in parts]), np.concatenate([p["diverged"] for p in parts]), rule)
        if got is not None:
            return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}, got
    raise AssertionError("unreachable: the last round reaches MAX")  # pragma: no cover


def _fill(dtype: np.dtype) -> Any:
    if np.issubdtype(dtype, np.floating) or np.issubdtype(dtype, np.complexfloating):
        return np.nan
    if np.issubdtype(dtype, np.bool_):
        return False
    return 0


def stack_padded(arrays: Sequence[np.ndarray]) -> np.ndarray:
    """Stack per-vehicle arrays of cells with different vehicle counts along a new first axis,
    each padded to the largest count (NaN for floats, False for bools, 0 for integers); the
    same as :func:`numpy.stack` when every count is the same."""
    n = max(a.shape[0] for a in arrays)
    if all(a.shape[0] == n for a in arrays):
        return np.stack(arrays)
    out = []
    for a in arrays:
        pad = np.full((n - a.shape[0], *a.shape[1:]), _fill(a.dtype), dtype=a.dtype)
        out.append(np.concatenate([a, pad]))
    return np.stack(out)
