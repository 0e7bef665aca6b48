"""Worst-case search figures: the search over generations and the worst traces."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .common import plt, save

__all__ = [
    "worstcase_figures",
    "worstcase_replot",
]


def worstcase_figures(
    per_cell: Mapping[int, Mapping[str, Any]], out: str | Path, *, name: str, transient: float
) -> list[Path]:
    """``NAME_generations.png``: best-so-far ultimate error of the search against the
    generation, with the population's median and max, beside the cell's random Monte
    Carlo p50/p99/max and the fixed-noise random max; ``NAME_traces.png``: the worst
    disturbance found and its ||e(t)||, against the fixed vehicle's own random draw."""
    out = Path(out)
    n = len(per_cell)
    fig, axs = plt.subplots(1, n, figsize=(4.6 * n, 3.9), squeeze=False, sharey=False)
    fig.subplots_adjust(wspace=0.35)
    for ax, (i, d) in zip(axs[0], per_cell.items()):
        h = d["history"]
        g = np.asarray([r["generation"] for r in h])
        ax.plot(g, [r["best"] for r in h], "C3-o", ms=3, label="worst found (best so far)")
        ax.plot(g, [r["gen_max"] for r in h], "C3:", lw=0.8, label="population max")
        ax.plot(g, [r["gen_p50"] for r in h], "C1-", lw=0.8, label="population p50")
        for q, ls in (("p50", "-"), ("p99", "--"), ("max", "-.")):
            ax.axhline(d["mc"][q], color="C0", ls=ls, lw=1.0, label=f"random MC {q}")
        if np.isfinite(d["fixed"]["max"]):
            ax.axhline(d["fixed"]["max"], color="C2", ls=":", lw=1.2, label="random const., fixed noise: max")
        ax.set_xlabel("generation")
        ax.set_ylabel("ultimate error [m]")
        ax.set_title(d["label"], fontsize=9)
        ax.grid(alpha=0.3)
    axs[0][0].legend(fontsize=6.5, loc="lower right")
    fig.suptitle(f"{name}: worst-case search (CEM) vs random sampling")
    paths = [save(fig, out / f"{name}_generations.png")]

    fig, axs = plt.subplots(2, n, figsize=(4.6 * n, 5.6), squeeze=False, sharex=True)
    fig.subplots_adjust(wspace=0.35)
    for j, (i, d) in enumerate(per_cell.items()):
        tr, tr0 = d["trace"], d["trace0"]
        for c, lab in enumerate(("dx", "dy", "dtheta")):
            axs[0][j].plot(tr["t"], tr["delta"][:, c], lw=0.8, label=lab)
        axs[0][j].set_title(f"worst disturbance, {d['label']}", fontsize=8)
        axs[0][j].set_ylabel("delta [m/s², rad/s²]")
        axs[1][j].plot(tr0["t"], tr0["e"], "C0", lw=0.7, label="own random draw")
        axs[1][j].plot(tr["t"], tr["e"], "C3", lw=0.7, label="worst found")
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
    history.csv, worst_cellNNN.npz and study.toml."""
    import csv
    import tomllib

    folder = Path(folder)
    cfg = tomllib.loads((folder / "study.toml").read_text())
    with open(folder / "worstcase.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    with open(folder / "history.csv", newline="") as f:
        hist = list(csv.DictReader(f))
    fixed_cols = {
        "cell",
        "worst_found",
        "worst_trace_max",
        "mc_vehicles",
        "mc_diverged",
        "mc_p50",
        "mc_p99",
        "mc_max",
        "fixed_random_n",
        "fixed_random_p50",
        "fixed_random_p99",
        "fixed_random_max",
        "ratio_mc_max",
        "ratio_fixed_max",
        "evals",
        "wall_s",
    }
    per_cell = {}
    for r in rows:
        i = int(r["cell"])
        with np.load(folder / f"worst_cell{i:03d}.npz") as z:
            t, e, d, e0, d0 = z["t"], z["e"], z["delta"], z["e_random_vehicle"], z["delta_random_vehicle"]
        per_cell[i] = {
            "history": [
                {k: float(h[k]) for k in ("generation", "best", "gen_max", "gen_p50")}
                for h in hist
                if int(h["cell"]) == i
            ],
            "mc": {q: float(r[f"mc_{q}"]) for q in ("p50", "p99", "max")},
            "fixed": {q: float(r[f"fixed_random_{q}"]) for q in ("p50", "p99", "max")},
            "trace": {"t": t, "e": e, "delta": d},
            "trace0": {"t": t, "e": e0, "delta": d0},
            "label": ", ".join(f"{k} = {v}" for k, v in r.items() if k not in fixed_cols) or f"cell {i}",
        }
    return worstcase_figures(per_cell, folder, name=cfg["study"]["name"], transient=float(cfg["study"]["transient"]))
