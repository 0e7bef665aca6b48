"""Gain-tuning figures: the search over generations, default vs tuned bound per cell with
confidence intervals, and the Remark 7 front (bound vs start-disk radius)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .common import plt, save

__all__ = ["SearchData", "ValidationData", "ParetoData", "tune_figures", "pareto_figure"]


@dataclass(frozen=True)
class SearchData:
    """The search: per candidate its ``generation`` (N,), worst-cell ``objective`` (N,) and
    ``feasible`` (N,); per generation the best feasible value so far ``best`` (G,) (NaN
    before the first feasible one); ``default``: the nominal gains' worst-cell objective on the
    search draws and ``default_feasible`` whether they meet the constraint; ``ylabel``."""

    generation: np.ndarray
    objective: np.ndarray
    feasible: np.ndarray
    best: np.ndarray
    default: float
    default_feasible: bool
    ylabel: str


@dataclass(frozen=True)
class ValidationData:
    """Fresh-draw validation per cell: ``x`` (C,) (a swept value or the cell index) and its
    ``xlabel``; ``value``, ``low``, ``high``: gain set (``"default"``, ``"tuned"``) -> (C,)
    objective and CI; ``converged``: gain set -> (C,) converged fraction; ``ylabel``."""

    x: np.ndarray
    xlabel: str
    value: Mapping[str, np.ndarray]
    low: Mapping[str, np.ndarray]
    high: Mapping[str, np.ndarray]
    converged: Mapping[str, np.ndarray]
    ylabel: str


@dataclass(frozen=True)
class ParetoData:
    """The front: start-disk radii ``r0`` (K,) [m]; per gain set (``"tuned"``, ``"default"``)
    the validated worst-cell ``value``, ``low``, ``high`` (K,) and ``feasible`` (K,); the tuned
    ``gains`` (name -> (K,)) and the ``nominal`` gains (name -> value); ``ylabel``."""

    r0: np.ndarray
    value: Mapping[str, np.ndarray]
    low: Mapping[str, np.ndarray]
    high: Mapping[str, np.ndarray]
    feasible: Mapping[str, np.ndarray]
    gains: Mapping[str, np.ndarray]
    nominal: Mapping[str, float]
    ylabel: str


def _err(value: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    v = np.asarray(value, float)
    lo = np.where(np.isfinite(low), v - np.asarray(low, float), 0.0)
    hi = np.where(np.isfinite(high), np.asarray(high, float) - v, 0.0)
    return np.maximum(np.stack([lo, hi]), 0.0)


def tune_figures(search: SearchData, validation: ValidationData, out: str | Path, *, name: str) -> list[Path]:
    """``NAME_tune_search.png``: every candidate's worst-cell objective against its generation
    (feasible dots, infeasible crosses at the top), the best feasible so far and the nominal
    gains' score; ``NAME_tune_validation.png``: default vs tuned objective per cell on fresh
    draws with 95 % CIs, and the converged fractions."""
    out = Path(out)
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
    paths = [save(fig, out / f"{name}_tune_search.png")]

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
    paths.append(save(fig, out / f"{name}_tune_validation.png"))
    return paths


def pareto_figure(data: ParetoData, out: str | Path, *, name: str) -> Path:
    """``pareto.png``: the smallest validated objective reachable with >= min_converged
    convergence from starts in a disk of radius r0 (tuned per r0; open markers: the constraint
    fails on fresh draws) beside the nominal gains, and the tuned gains relative to nominal."""
    out = Path(out)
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
    return save(fig, out / "pareto.png")
