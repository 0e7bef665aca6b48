"""Rare-event tail figure: ``P(window-max ||e|| > B)`` against the threshold ``B``, log scale,
per cell: the subset-simulation estimate with its interval, and crude Monte Carlo where it
has at least one exceedance.

Data in, PNG out: :func:`cells_figure` draws a tail run's cells (``hovercraft_jax.analyses.tail.run.TailResult``,
read here by attribute, so this module needs nothing from the analysis layer)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from .common import plt, save

__all__ = ["TailCellData", "TailCurve", "curve_of", "cells_figure", "tail_figure"]


class _Estimate(Protocol):
    @property
    def threshold(self) -> float: ...
    @property
    def p_hat(self) -> float: ...
    @property
    def ci_low(self) -> float: ...
    @property
    def ci_high(self) -> float: ...


class _Crude(Protocol):
    @property
    def threshold(self) -> float: ...
    @property
    def vehicles(self) -> int: ...
    @property
    def p_crude(self) -> float: ...
    @property
    def ci_low(self) -> float: ...
    @property
    def ci_high(self) -> float: ...


class TailCellData(Protocol):
    """One cell of a tail run (see ``hovercraft_jax.analyses.tail.run.TailResult``): its index, swept
    values, subset estimates per threshold [m] and crude Monte Carlo per threshold (empty: none)."""

    @property
    def cell(self) -> int: ...
    @property
    def values(self) -> Mapping[str, Any]: ...
    @property
    def estimates(self) -> Sequence[_Estimate]: ...
    @property
    def crude(self) -> Sequence[_Crude]: ...


@dataclass(frozen=True)
class TailCurve:
    """One cell: label; threshold (T,) [m]; p_hat, ci_low, ci_high (T,) the subset estimate
    and interval; crude_threshold, p_crude, crude_low, crude_high (C,) crude Monte Carlo
    (empty: none) with its Clopper–Pearson interval; crude_vehicles."""

    label: str
    threshold: np.ndarray
    p_hat: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    crude_threshold: np.ndarray
    p_crude: np.ndarray
    crude_low: np.ndarray
    crude_high: np.ndarray
    crude_vehicles: int = 0


def tail_figure(curves: Sequence[TailCurve], out: str | Path, *, title: str = "") -> Path:
    """log P against B for every curve (one colour per cell); write ``out`` (PNG)."""
    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    cmap = plt.get_cmap("viridis")
    for i, c in enumerate(curves):
        col = cmap(i / max(len(curves) - 1, 1))
        ok = c.p_hat > 0
        ax.plot(c.threshold[ok], c.p_hat[ok], "-", color=col, lw=1.4, label=c.label)
        ax.plot(c.threshold[ok], c.ci_high[ok], ":", color=col, lw=0.9)  # the upper end, also where the lower is 0
        both = ok & (c.ci_low > 0)
        ax.fill_between(c.threshold, c.ci_low, c.ci_high, where=both, color=col, alpha=0.15, lw=0)
        hit = c.p_crude > 0
        if hit.any():
            x, p = c.crude_threshold[hit], c.p_crude[hit]
            err = np.vstack([p - c.crude_low[hit], c.crude_high[hit] - p])
            ax.errorbar(x, p, yerr=err, fmt="o", ms=3, color=col, mfc="white", elinewidth=0.8, capsize=2)
    if not any((c.p_hat > 0).any() or (c.p_crude > 0).any() for c in curves):
        # nothing to draw on a log axis: say so, on the axis the figure would have had
        ax.text(0.5, 0.5, "no run exceeded any threshold: p = 0 at every B", transform=ax.transAxes, ha="center")
        ax.set_ylim(1e-6, 1.0)
        b = np.concatenate([c.threshold for c in curves]) if curves else np.asarray([0.0, 1.0])
        ax.set_xlim(float(b.min()) - 0.01, float(b.max()) + 0.01)
    ax.set_yscale("log")
    ax.set_xlabel("threshold B on the window-max position error [m]")
    ax.set_ylabel("P(max ||e|| over the window > B)")
    n = max((c.crude_vehicles for c in curves), default=0)
    note = f"; circles: crude Monte Carlo ({n} vehicles) with Clopper–Pearson intervals" if n else ""
    ax.set_title(
        (title + "\n" if title else "")
        + "lines: subset simulation; dotted: its upper 95 % limit (band where the lower one is > 0)"
        + note,
        fontsize=8,
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="lower left")
    return save(fig, out)


def curve_of(cell: TailCellData) -> TailCurve:
    """The curve of one cell, labelled by its swept values (``cell I`` without any)."""
    e, c = cell.estimates, cell.crude
    return TailCurve(
        label=", ".join(f"{k} = {v}" for k, v in cell.values.items()) or f"cell {cell.cell}",
        threshold=np.asarray([x.threshold for x in e]),
        p_hat=np.asarray([x.p_hat for x in e]),
        ci_low=np.asarray([x.ci_low for x in e]),
        ci_high=np.asarray([x.ci_high for x in e]),
        crude_threshold=np.asarray([x.threshold for x in c]),
        p_crude=np.asarray([x.p_crude for x in c]),
        crude_low=np.asarray([x.ci_low for x in c]),
        crude_high=np.asarray([x.ci_high for x in c]),
        crude_vehicles=c[0].vehicles if c else 0,
    )


def cells_figure(cells: Sequence[TailCellData], out: str | Path, *, title: str = "") -> Path:
    """:func:`tail_figure` of a tail run's ``cells``: write ``out`` (PNG)."""
    return tail_figure([curve_of(c) for c in cells], out, title=title)
