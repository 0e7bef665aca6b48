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
    "worstcase_figures",
    "worstcase_replot",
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
    return worstcase_figures(panels, folder, name=cfg["study"]["name"], transient=float(cfg["study"]["transient"]))
