"""Worst-case search figures: the search over generations, the worst traces and the method
comparison.

Data in, PNG out: the figures draw a worst-case run folder's figure data (built by
:func:`hovercraft_jax.analyses.worstcase.run_figure_data.worstcase_figure_data`; read here by attribute, so this
module needs nothing from the analysis layer) and open no file.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Protocol

import numpy as np

from .common import plt, save

__all__ = ["SearchPanel", "MethodsPanel", "WorstCaseFigures", "worstcase_figures", "search_figures", "methods_figure"]


class SearchPanel(Protocol):
    """One cell's search (see ``hovercraft_jax.analyses.worstcase.run_figure_data.SearchPanelData``):
    the search by generation [m], the random Monte Carlo's p50/p99/max [m], the fixed-noise random
    max [m] (NaN: none), the worst trace (t [s], e [m], delta (samples, 3)) and the fixed vehicle's
    own random draw (t0 [s], e0 [m])."""

    @property
    def label(self) -> str: ...
    @property
    def generation(self) -> np.ndarray: ...
    @property
    def best(self) -> np.ndarray: ...
    @property
    def gen_max(self) -> np.ndarray: ...
    @property
    def gen_p50(self) -> np.ndarray: ...
    @property
    def mc(self) -> Mapping[str, float]: ...
    @property
    def fixed_max(self) -> float: ...
    @property
    def t(self) -> np.ndarray: ...
    @property
    def e(self) -> np.ndarray: ...
    @property
    def delta(self) -> np.ndarray: ...
    @property
    def t0(self) -> np.ndarray: ...
    @property
    def e0(self) -> np.ndarray: ...


class MethodsPanel(Protocol):
    """One cell's method comparison (see ``hovercraft_jax.analyses.worstcase.run_figure_data.MethodsPanelData``):
    curves: method -> one (simulations, best so far [m]) pair per seed; first: (method, requirement)
    -> simulations to the first violation of the seeds (NaN: none); mc_max, bias_best [m]; b:
    requirement -> level [m]."""

    @property
    def label(self) -> str: ...
    @property
    def curves(self) -> Mapping[str, Sequence[tuple[np.ndarray, np.ndarray]]]: ...
    @property
    def first(self) -> Mapping[tuple[str, str], np.ndarray]: ...
    @property
    def mc_max(self) -> float: ...
    @property
    def bias_best(self) -> float: ...
    @property
    def b(self) -> Mapping[str, float]: ...


class WorstCaseFigures(Protocol):
    """A worst-case run's figure data (see
    ``hovercraft_jax.analyses.worstcase.run_figure_data.WorstCaseFigureData``)."""

    @property
    def name(self) -> str: ...
    @property
    def transient(self) -> float: ...
    @property
    def panels(self) -> Sequence[SearchPanel]: ...
    @property
    def methods(self) -> Sequence[MethodsPanel]: ...


def worstcase_figures(data: WorstCaseFigures, out: str | Path) -> list[Path]:
    """Write the figures of ``data`` into folder ``out``: :func:`search_figures`, and with a method
    comparison :func:`methods_figure`; returns their paths."""
    paths = search_figures(data.panels, out, name=data.name, transient=data.transient)
    if data.methods:
        paths.append(methods_figure(data.methods, out, name=data.name))
    return paths


def search_figures(panels: Sequence[SearchPanel], out: str | Path, *, name: str, transient: float) -> list[Path]:
    """``NAME_generations.png``: best-so-far ultimate error of the search against the
    generation, with the population's median and max, beside the cell's random Monte
    Carlo p50/p99/max and the fixed-noise random max; ``NAME_traces.png``: the worst
    disturbance found and its ||e(t)||, against the fixed vehicle's own random draw
    (``transient`` [s] marked)."""
    out = Path(out)
    n = len(panels)
    fig, axs = plt.subplots(1, n, figsize=(4.6 * n, 3.9), squeeze=False, sharey=False)
    fig.subplots_adjust(wspace=0.35)
    for ax, d in zip(axs[0], panels, strict=True):
        ax.plot(d.generation, d.best, "C3-o", ms=3, label="worst found (best so far)")
        ax.plot(d.generation, d.gen_max, "C3:", lw=0.8, label="population max")
        ax.plot(d.generation, d.gen_p50, "C1-", lw=0.8, label="population p50")
        for q, ls in (("p50", "-"), ("p99", "--"), ("max", "-.")):
            ax.axhline(d.mc[q], color="C0", ls=ls, lw=1.0, label=f"random MC {q}")
        if np.isfinite(d.fixed_max):
            ax.axhline(d.fixed_max, color="C2", ls=":", lw=1.2, label="random const., fixed noise: max")
        ax.set_xlabel("generation")
        ax.set_ylabel("ultimate error [m]")
        ax.set_title(d.label, fontsize=9)
        ax.grid(alpha=0.3)
    axs[0][0].legend(fontsize=6.5, loc="lower right")
    fig.suptitle(f"{name}: worst-case search (CEM) vs random sampling")
    paths = [save(fig, out / f"{name}_generations.png")]

    fig, axs = plt.subplots(2, n, figsize=(4.6 * n, 5.6), squeeze=False, sharex=True)
    fig.subplots_adjust(wspace=0.35)
    for j, d in enumerate(panels):
        for c, lab in enumerate(("dx", "dy", "dtheta")):
            axs[0][j].plot(d.t, d.delta[:, c], lw=0.8, label=lab)
        axs[0][j].set_title(f"worst disturbance, {d.label}", fontsize=8)
        axs[0][j].set_ylabel("delta [m/s², rad/s²]")
        axs[1][j].plot(d.t0, d.e0, "C0", lw=0.7, label="own random draw")
        axs[1][j].plot(d.t, d.e, "C3", lw=0.7, label="worst found")
        axs[1][j].axvline(transient, color="0.5", lw=0.6, ls="--")
        axs[1][j].set_yscale("log")
        axs[1][j].set_ylabel("||e(t)|| [m]")
        axs[1][j].set_xlabel("t [s]")
    axs[0][0].legend(fontsize=7)
    axs[1][0].legend(fontsize=7)
    paths.append(save(fig, out / f"{name}_traces.png"))
    return paths


def methods_figure(panels: Sequence[MethodsPanel], out: str | Path, *, name: str) -> Path:
    """``NAME_methods.png``: per cell, each method's best so far against the simulation
    budget (one line per seed) beside the random Monte Carlo max, the requirement ``b_mc``
    and the best constant-bias adversary (``b_bias``); below, the fraction of the seeds that
    falsified each requirement within the budget."""
    n = len(panels)
    fig, axs = plt.subplots(2, n, figsize=(4.6 * n, 6.4), squeeze=False, sharex="col")
    fig.subplots_adjust(wspace=0.35, hspace=0.12)
    colours = {"random": "C0", "cem": "C1", "grad_cem": "C3", "rollout": "C4"}
    for j, d in enumerate(panels):
        ax = axs[0][j]
        for m, runs in d.curves.items():
            for k, (x, y) in enumerate(runs):
                ax.step(x, y, where="post", color=colours.get(m, "k"), lw=0.8, alpha=0.7, label=m if k == 0 else None)
        ax.axhline(d.mc_max, color="0.3", ls="-.", lw=1.0, label="random MC max (1000 vehicles)")
        ax.axhline(d.b["b_mc"], color="0.3", ls="--", lw=1.0, label="b_mc = 1.5 x MC max")
        if np.isfinite(d.bias_best):
            ax.axhline(d.bias_best, color="C2", ls=":", lw=1.4, label="best constant bias (b_bias)")
        ax.set_ylabel("worst window-max error found [m]")
        ax.set_title(d.label, fontsize=9)
        ax.grid(alpha=0.3)
        ax2 = axs[1][j]
        budget = max((int(x[-1]) for runs in d.curves.values() for x, _ in runs), default=1)
        grid = np.linspace(0, budget, 200)
        for (m, req), first in d.first.items():
            frac = [(np.nan_to_num(first, nan=np.inf) <= g).mean() for g in grid]
            ax2.plot(
                grid, frac, color=colours.get(m, "k"), ls="-" if req == "b_bias" else "--", lw=1.0, label=f"{m}, {req}"
            )
        ax2.set_ylim(-0.03, 1.03)
        ax2.set_xlabel("budget spent [true-loop simulations]")
        ax2.set_ylabel("fraction of seeds falsified")
        ax2.grid(alpha=0.3)
    axs[0][0].legend(fontsize=6.5, loc="lower right")
    axs[1][0].legend(fontsize=6.5, loc="lower right")
    fig.suptitle(f"{name}: falsification by method at equal budgets (noise and disturbance searched)")
    return save(fig, Path(out) / f"{name}_methods.png")
