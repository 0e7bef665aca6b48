"""Worst-case search figures: the search over generations and the worst traces."""

from __future__ import annotations

import csv
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .common import plt, save

__all__ = [
    "WorstCasePanel",
    "MethodsPanel",
    "methods_figure",
    "worstcase_figures",
    "worstcase_replot",
    "methods_panels",
]


@dataclass(frozen=True)
class WorstCasePanel:
    """One cell's data for the figures.

    label: the cell's swept values; generation, best, gen_max, gen_p50: the search by
    generation (best so far, population max and median) [m]; mc: the random Monte Carlo's
    ``p50``, ``p99``, ``max`` [m]; fixed_max: max of the random constant draws with fixed
    noise [m] (NaN: none); t [s], e [m], delta (samples, 3): the worst trace; t0, e0: the
    fixed vehicle's own random draw.
    """

    label: str
    generation: np.ndarray
    best: np.ndarray
    gen_max: np.ndarray
    gen_p50: np.ndarray
    mc: Mapping[str, float]
    fixed_max: float
    t: np.ndarray
    e: np.ndarray
    delta: np.ndarray
    t0: np.ndarray
    e0: np.ndarray


def worstcase_figures(panels: Sequence[WorstCasePanel], out: str | Path, *, name: str, transient: float) -> list[Path]:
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


@dataclass(frozen=True)
class MethodsPanel:
    """One cell's method comparison for :func:`methods_figure`.

    label: the cell's swept values; curves: method -> list of (sims, best so far [m]) arrays,
    one pair per seed; first: (method, requirement) -> budgets to the first violation of the
    seeds (NaN: none); mc_max, bias_best [m]: the random Monte Carlo max and the best
    constant-bias adversary; b: requirement name -> level [m].
    """

    label: str
    curves: Mapping[str, Sequence[tuple[np.ndarray, np.ndarray]]]
    first: Mapping[tuple[str, str], np.ndarray]
    mc_max: float
    bias_best: float
    b: Mapping[str, float]


def methods_figure(panels: Sequence[MethodsPanel], out: str | Path, *, name: str) -> Path:
    """``NAME_methods.png``: per cell, each method's best so far against the simulation
    budget (one line per seed) beside the random Monte Carlo max, the requirement ``b_mc``
    and the best constant-bias adversary (``b_bias``); below, the fraction of the seeds that
    falsified each requirement within the budget."""
    n = len(panels)
    fig, axs = plt.subplots(2, n, figsize=(4.6 * n, 6.4), squeeze=False, sharex="col")
    fig.subplots_adjust(wspace=0.35, hspace=0.12)
    colours = {"random": "C0", "cem": "C1", "grad_cem": "C3"}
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


def methods_panels(folder: str | Path, rows: Sequence[Mapping[str, str]], labels: Sequence[str]) -> list[MethodsPanel]:
    """The :class:`MethodsPanel` of each row of a folder's worstcase.csv (with its curves.csv
    and runs.csv)."""
    folder = Path(folder)
    with open(folder / "curves.csv", newline="") as f:
        curves = list(csv.DictReader(f))
    with open(folder / "runs.csv", newline="") as f:
        runs = list(csv.DictReader(f))
    panels = []
    for r, label in zip(rows, labels, strict=True):
        c = r["cell"]
        methods = list(dict.fromkeys(row["method"] for row in runs if row["cell"] == c))
        cv: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
        first: dict[tuple[str, str], np.ndarray] = {}
        for m in methods:
            seeds = list(dict.fromkeys(row["seed"] for row in runs if row["cell"] == c and row["method"] == m))
            cv[m] = []
            for sd in seeds:
                pts = [row for row in curves if row["cell"] == c and row["method"] == m and row["seed"] == sd]
                cv[m].append((np.asarray([float(p["sims"]) for p in pts]), np.asarray([float(p["best"]) for p in pts])))
            for req in ("b_mc", "b_bias"):
                mine = [row for row in runs if row["cell"] == c and row["method"] == m]
                first[(m, req)] = np.asarray([float(row[f"first_violation_{req}"]) for row in mine])
        panels.append(
            MethodsPanel(
                label=label,
                curves=cv,
                first=first,
                mc_max=float(r["mc_max"]),
                bias_best=float(r["bias_best"]),
                b={"b_mc": float(r["b_mc"]), "b_bias": float(r["b_bias"])},
            )
        )
    return panels


def worstcase_replot(folder: str | Path) -> list[Path]:
    """Redraw the figures of a ``worst-case`` output folder from its worstcase.csv,
    history.csv, worst_cellNNN.npz and study.toml (the swept names are its ``[sweep]`` keys)."""
    folder = Path(folder)
    cfg = tomllib.loads((folder / "study.toml").read_text())
    with open(folder / "worstcase.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    with open(folder / "history.csv", newline="") as f:
        hist = list(csv.DictReader(f))
    swept = list(cfg.get("sweep", {}))
    panels = []
    for r in rows:
        i = int(r["cell"])
        with np.load(folder / f"worst_cell{i:03d}.npz") as z:
            t, e, d, e0 = z["t"], z["e"], z["delta"], z["e_random_vehicle"]
        h = [row for row in hist if int(row["cell"]) == i]
        panels.append(
            WorstCasePanel(
                label=", ".join(f"{k} = {r[k]}" for k in swept if k in r) or f"cell {i}",
                generation=np.asarray([float(row["generation"]) for row in h]),
                best=np.asarray([float(row["best"]) for row in h]),
                gen_max=np.asarray([float(row["gen_max"]) for row in h]),
                gen_p50=np.asarray([float(row["gen_p50"]) for row in h]),
                mc={q: float(r[f"mc_{q}"]) for q in ("p50", "p99", "max")},
                fixed_max=float(r["fixed_random_max"]),
                t=t,
                e=e,
                delta=d,
                t0=t,
                e0=e0,
            )
        )
    name = cfg["study"]["name"]
    paths = worstcase_figures(panels, folder, name=name, transient=float(cfg["study"]["transient"]))
    if (folder / "curves.csv").is_file():
        paths.append(methods_figure(methods_panels(folder, rows, [p.label for p in panels]), folder, name=name))
    return paths
