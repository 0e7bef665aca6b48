"""Gain-tuning figures: the search over generations, default vs tuned bound per cell with
confidence intervals, and the Remark 7 front (bound vs start-disk radius).

Data in, PNG out: each function draws its data (built by ``hovercraft_jax.analyses.tune.output``,
read here by attribute, so this module needs nothing from the analysis layer) into the path given."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Protocol

import numpy as np

from .common import plt, save

__all__ = ["SearchData", "ValidationData", "ParetoData", "search_figure", "validation_figure", "pareto_figure"]


class SearchData(Protocol):
    """The search (see ``hovercraft_jax.analyses.tune.output.SearchSeries``): per candidate its
    ``generation``, worst-cell ``objective`` and ``feasible`` (N,); ``best`` feasible so far per
    generation (G,); the nominal gains' ``default`` score and ``default_feasible``; ``ylabel``."""

    @property
    def generation(self) -> np.ndarray: ...
    @property
    def objective(self) -> np.ndarray: ...
    @property
    def feasible(self) -> np.ndarray: ...
    @property
    def best(self) -> np.ndarray: ...
    @property
    def default(self) -> float: ...
    @property
    def default_feasible(self) -> bool: ...
    @property
    def ylabel(self) -> str: ...


class ValidationData(Protocol):
    """Fresh-draw validation per cell (see ``hovercraft_jax.analyses.tune.output.ValidationSeries``):
    ``x`` (C,) and ``xlabel``; ``value``, ``low``, ``high``, ``converged``: gain set (``"default"``,
    ``"tuned"``) -> (C,); ``ylabel``."""

    @property
    def x(self) -> np.ndarray: ...
    @property
    def xlabel(self) -> str: ...
    @property
    def value(self) -> Mapping[str, np.ndarray]: ...
    @property
    def low(self) -> Mapping[str, np.ndarray]: ...
    @property
    def high(self) -> Mapping[str, np.ndarray]: ...
    @property
    def converged(self) -> Mapping[str, np.ndarray]: ...
    @property
    def ylabel(self) -> str: ...


class ParetoData(Protocol):
    """The front (see ``hovercraft_jax.analyses.tune.output.ParetoSeries``): radii ``r0`` (K,) [m];
    ``value``, ``low``, ``high``, ``feasible``: gain set (``"tuned"``, ``"default"``) -> (K,); the
    tuned ``gains`` (name -> (K,)), the ``nominal`` gains (name -> value); ``ylabel``."""

    @property
    def r0(self) -> np.ndarray: ...
    @property
    def value(self) -> Mapping[str, np.ndarray]: ...
    @property
    def low(self) -> Mapping[str, np.ndarray]: ...
    @property
    def high(self) -> Mapping[str, np.ndarray]: ...
    @property
    def feasible(self) -> Mapping[str, np.ndarray]: ...
    @property
    def gains(self) -> Mapping[str, np.ndarray]: ...
    @property
    def nominal(self) -> Mapping[str, float]: ...
    @property
    def ylabel(self) -> str: ...


def _err(value: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    v = np.asarray(value, float)
    lo = np.where(np.isfinite(low), v - np.asarray(low, float), 0.0)
    hi = np.where(np.isfinite(high), np.asarray(high, float) - v, 0.0)
    return np.maximum(np.stack([lo, hi]), 0.0)


def search_figure(search: SearchData, out: str | Path, *, name: str) -> Path:
    """Every candidate's worst-cell objective against its generation (feasible dots, infeasible
    crosses at the top), the best feasible so far and the nominal gains' score; titled after
    study ``name``; write ``out`` (PNG)."""
    fig, ax = plt.subplots(figsize=(6.8, 4.2))
    ok = np.asarray(search.feasible, bool)
    obj = np.asarray(search.objective, float)
    ax.plot(search.generation[ok], obj[ok], "o", color="C0", ms=3, alpha=0.6, label="candidate (feasible)")
    finite = obj[ok & np.isfinite(obj)]
    top = float(np.nanmax(finite)) * 1.1 if finite.size else 1.0
    if np.any(~ok):
        ax.plot(search.generation[~ok], np.full(int((~ok).sum()), top), "x", color="C3", ms=4, label="infeasible")
    ax.plot(np.arange(len(search.best)), search.best, "-", color="C2", lw=2, label="best feasible so far")
    if np.isfinite(search.default):
        tag = "" if search.default_feasible else " (infeasible)"
        ax.axhline(search.default, color="0.4", ls="--", lw=1, label=f"nominal gains{tag}")
    ax.set_xlabel("generation")
    ax.set_ylabel(search.ylabel)
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax.set_title(f"{name}: CMA-ES over log-gains (search draws)", fontsize=10)
    return save(fig, out)


def validation_figure(validation: ValidationData, out: str | Path, *, name: str) -> Path:
    """Default vs tuned objective per cell on fresh draws with 95 % CIs, and the converged
    fractions; titled after study ``name``; write ``out`` (PNG)."""
    fig, (ax, axc) = plt.subplots(2, 1, figsize=(6.8, 5.6), sharex=True, gridspec_kw={"height_ratios": [3, 1.2]})
    x = np.asarray(validation.x, float)
    for j, which in enumerate(("default", "tuned")):
        v = np.asarray(validation.value[which], float)
        ax.errorbar(
            x,
            v,
            yerr=_err(v, validation.low[which], validation.high[which]),
            fmt="-o",
            color=f"C{j}",
            ms=4,
            capsize=3,
            label=f"{which} gains",
        )
        axc.plot(x, validation.converged[which], "-o", color=f"C{j}", ms=3)
    ax.set_ylabel(validation.ylabel)
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(f"{name}: default vs tuned gains on fresh draws (95 % CI)", fontsize=10)
    axc.set_ylabel("converged")
    axc.set_xlabel(validation.xlabel)
    axc.grid(alpha=0.3)
    return save(fig, out)


def pareto_figure(data: ParetoData, out: str | Path, *, name: str) -> Path:
    """The smallest validated objective reachable with >= min_converged convergence from starts in
    a disk of radius r0 (tuned per r0; open markers: the constraint fails on fresh draws) beside
    the nominal gains, and the tuned gains relative to nominal; titled after study ``name``;
    write ``out`` (PNG)."""
    fig, (ax, axg) = plt.subplots(1, 2, figsize=(11, 4.2))
    r0 = np.asarray(data.r0, float)
    for j, which in enumerate(("tuned", "default")):
        v = np.asarray(data.value[which], float)
        feas = np.asarray(data.feasible[which], bool)
        ax.errorbar(r0, v, yerr=_err(v, data.low[which], data.high[which]), fmt="-", color=f"C{j}", capsize=3)
        label = "tuned per r0" if which == "tuned" else "nominal gains"
        ax.plot(r0[feas], v[feas], "o", color=f"C{j}", ms=6, label=f"{label} (converged)")
        if np.any(~feas):
            ax.plot(r0[~feas], v[~feas], "o", mfc="none", color=f"C{j}", ms=7, label=f"{label} (constraint fails)")
    ax.set_xlabel("start-disk radius r0 [m]")
    ax.set_ylabel(data.ylabel)
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax.set_title("Remark 7: bound vs region of attraction (validated, 95 % CI)", fontsize=10)
    for j, (g, vals) in enumerate(data.gains.items()):
        axg.plot(r0, np.asarray(vals, float) / (data.nominal[g] or 1.0), "-o", color=f"C{j}", ms=4, label=g)
    axg.axhline(1.0, color="0.5", lw=0.8)
    axg.set_yscale("log")
    axg.set_xlabel("start-disk radius r0 [m]")
    axg.set_ylabel("tuned / nominal gain")
    axg.grid(alpha=0.3, which="both")
    axg.legend(fontsize=7)
    fig.suptitle(f"{name}: Pareto front over the start offset", fontsize=11)
    return save(fig, out)
