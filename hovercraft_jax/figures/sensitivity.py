"""Sensitivity figures: one cell's first-order and total Sobol' indices with their intervals
(bars), and the total indices of every cell against the swept axis (a heat map: which input
dominates where).

Data in, PNG out: each function draws its data (built by
``hovercraft_jax.analyses.sensitivity.output``, read here by attribute, so this module needs
nothing from the analysis layer) into the path given."""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np

from .common import plt, save

__all__ = ["BarData", "HeatData", "bar_figure", "heat_figure"]


class BarData(Protocol):
    """One cell's indices (see ``hovercraft_jax.analyses.sensitivity.output.BarSeries``):
    ``groups`` (G,) and ``outputs`` (O,) labels, ``first``, ``total`` and their ``*_low``,
    ``*_high`` (O, G), ``confidence``, ``title``."""

    @property
    def groups(self) -> tuple[str, ...]: ...
    @property
    def outputs(self) -> tuple[str, ...]: ...
    @property
    def first(self) -> np.ndarray: ...
    @property
    def first_low(self) -> np.ndarray: ...
    @property
    def first_high(self) -> np.ndarray: ...
    @property
    def total(self) -> np.ndarray: ...
    @property
    def total_low(self) -> np.ndarray: ...
    @property
    def total_high(self) -> np.ndarray: ...
    @property
    def confidence(self) -> float: ...
    @property
    def title(self) -> str: ...


class HeatData(Protocol):
    """Every cell's total indices (see ``hovercraft_jax.analyses.sensitivity.output.HeatSeries``):
    ``x`` (C,), ``xlabel``, ``groups`` (G,), ``outputs`` (O,), ``total`` (O, G, C), ``title``."""

    @property
    def x(self) -> np.ndarray: ...
    @property
    def xlabel(self) -> str: ...
    @property
    def groups(self) -> tuple[str, ...]: ...
    @property
    def outputs(self) -> tuple[str, ...]: ...
    @property
    def total(self) -> np.ndarray: ...
    @property
    def title(self) -> str: ...


def _errors(value: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """(2, G) error-bar lengths below and above (0 where NaN)."""
    return np.nan_to_num(np.stack([value - low, high - value]), nan=0.0).clip(min=0.0)


def bar_figure(data: BarData, out: str | Path) -> Path:
    """Horizontal bars of S1 and S_T per input group, one panel per output, with their intervals."""
    n_out, n_grp = len(data.outputs), len(data.groups)
    fig, axes = plt.subplots(
        1, n_out, figsize=(3.6 * n_out + 2.4, 0.38 * n_grp + 1.6), sharey=True, squeeze=False, layout="constrained"
    )
    y = np.arange(n_grp)
    h = 0.38
    pct = f"{100 * data.confidence:g} %"
    for o, ax in enumerate(axes[0]):
        s1, st = np.asarray(data.first[o], float), np.asarray(data.total[o], float)
        err1 = _errors(s1, np.asarray(data.first_low[o]), np.asarray(data.first_high[o]))
        errt = _errors(st, np.asarray(data.total_low[o]), np.asarray(data.total_high[o]))
        ax.barh(y - h / 2, np.nan_to_num(s1), h, xerr=err1, color="tab:blue", capsize=2, label="first order S1")
        ax.barh(y + h / 2, np.nan_to_num(st), h, xerr=errt, color="tab:orange", capsize=2, label="total S_T")
        ax.axvline(0.0, color="0.3", lw=0.6)
        # a rare binary output's total index can come out above 1 (its estimator's noise): shown, not clipped
        high = float(np.nanmax(np.r_[st + errt[1], s1 + err1[1], 1.0]))
        ax.set_xlim(min(-0.05, float(np.nanmin(np.r_[s1 - err1[0], 0.0])) - 0.02), high + 0.05)
        ax.set_title(data.outputs[o], fontsize=9)
        ax.set_xlabel(f"Sobol' index (bars: {pct} bootstrap intervals)", fontsize=8)
        if np.all(np.isnan(st)):
            ax.text(0.5, 0.5, "zero variance: no indices", transform=ax.transAxes, ha="center", va="center")
        ax.grid(axis="x", alpha=0.3)
        ax.set_ylabel("input group" if o == 0 else "", fontsize=8)
    axes[0][0].set_yticks(y, data.groups, fontsize=8)
    axes[0][0].invert_yaxis()
    axes[0][-1].legend(loc="lower right", fontsize=8)
    fig.suptitle(data.title, fontsize=10)
    return save(fig, out)


def heat_figure(data: HeatData, out: str | Path) -> Path:
    """S_T of every input group (rows) in every cell (columns, the swept values), one panel per
    output, each value written in its square."""
    total = np.asarray(data.total, float)
    n_out, n_grp, n_cell = total.shape
    fig, axes = plt.subplots(
        1, n_out, figsize=(1.0 * n_cell * n_out + 3.2, 0.36 * n_grp + 1.8), squeeze=False, layout="constrained"
    )
    image = None
    for o, ax in enumerate(axes[0]):
        image = ax.imshow(total[o], vmin=0.0, vmax=1.0, cmap="viridis", aspect="auto")
        for g in range(n_grp):
            for c in range(n_cell):
                v = total[o, g, c]
                text = "-" if np.isnan(v) else f"{v:.2f}"
                ax.text(c, g, text, ha="center", va="center", fontsize=7, color="w" if not v > 0.6 else "k")
        ax.set_xticks(np.arange(n_cell), [f"{x:g}" for x in data.x], fontsize=8)
        ax.set_xlabel(data.xlabel, fontsize=8)
        ax.set_title(data.outputs[o], fontsize=9)
        ax.set_yticks(np.arange(n_grp), data.groups if o == 0 else [""] * n_grp, fontsize=8)
        ax.set_ylabel("input group" if o == 0 else "", fontsize=8)
        if np.all(np.isnan(total[o])):
            ax.text(0.5, 0.5, "zero variance in every cell:\nno indices", transform=ax.transAxes, ha="center")
    if image is not None:
        fig.colorbar(image, ax=axes[0].tolist(), label="total Sobol' index S_T", shrink=0.9)
    fig.suptitle(data.title, fontsize=10)
    return save(fig, out)
