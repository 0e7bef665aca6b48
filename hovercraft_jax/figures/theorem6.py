"""Figures of the Theorem 6 report (one PNG per claim, MODEL.md §6).

Every function takes the plain data of one claim's figure (lists and dicts of floats,
what :attr:`hovercraft_jax.analyses.theorem6.Theorem6Report.plot` holds for it) and a
path, and returns the path written.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .common import plt, save

__all__ = [
    "FIGURES",
    "theorem6_figures",
    "fig_boundedness",
    "fig_level",
    "fig_floor",
    "fig_smallness",
    "fig_tradeoff",
    "fig_dfeasibility",
    "fig_transient",
]


def _arr(x: Sequence[Any]) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in x], dtype=float)


def fig_boundedness(d: Mapping[str, Any], path: str | Path) -> Path:
    """Claim 1: window-max ‖e‖ (max and p99 over vehicles) per cell vs radius, by speed; D-feasible filled."""
    fig, ax = plt.subplots(figsize=(7, 4.2))
    sp, R, dm = _arr(d["speed"]), _arr(d["radius"]), _arr(d["d_margin"])
    for j, v in enumerate(sorted(set(sp.tolist()))):
        m = sp == v
        f = m & (dm > 0)
        ax.plot(R[m], _arr(d["max_ult"])[m], "-", color=f"C{j}", lw=0.8, alpha=0.6)
        ax.plot(R[f], _arr(d["max_ult"])[f], "o", color=f"C{j}", label=f"v={v:g} m/s max (D-feasible)")
        ax.plot(
            R[m & ~(dm > 0)],
            _arr(d["max_ult"])[m & ~(dm > 0)],
            "o",
            mfc="none",
            color=f"C{j}",
            label=f"v={v:g} m/s max (not D-feasible)",
        )
    order = np.argsort(R, kind="stable")
    ux, first = np.unique(R[order], return_index=True)
    ax.plot(ux, _arr(d["escape"])[order][first], "k:", lw=1, label="escape level r0 + R")
    ax.set_yscale("log")
    ax.set_xlabel("radius R [m]")
    ax.set_ylabel("max over vehicles of window-max ‖e‖ [m]")
    ax.set_title("Claim 1: boundedness (level 0.05)")
    ax.legend(fontsize=7, ncol=2)
    return save(fig, path)


def _level_x(levels: np.ndarray) -> tuple[np.ndarray, float]:
    pos = levels[levels > 0]
    zero_x = pos.min() / 3 if pos.size else 1e-4
    return np.where(levels > 0, levels, zero_x), zero_x


def fig_level(d: Mapping[str, Mapping[str, Any]], path: str | Path) -> Path:
    """Claim 2: p90 with bootstrap CI and isotonic fit vs level, per family (level 0 drawn at the left edge)."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    names = {"both": "noise + disturbance", "noise": "noise alone", "dist": "disturbance alone"}
    zero_x = None
    for j, (mode, e) in enumerate(d.items()):
        lv = _arr(e["levels"])
        x, zero_x = _level_x(lv)
        p, lo, hi = _arr(e["p90"]), _arr(e["ci_low"]), _arr(e["ci_high"])
        ax.errorbar(
            x * (1 + 0.04 * (j - 1)),
            p,
            yerr=[p - lo, hi - p],
            fmt="o",
            ms=3,
            capsize=2,
            color=f"C{j}",
            label=f"{names.get(mode, mode)}: p90, 95 % CI",
        )
        ax.plot(x, _arr(e["isotonic"]), "-", color=f"C{j}", lw=1, alpha=0.7)
        for pr in e.get("significant_decreases", []):
            ax.axvspan(max(pr["low_level"], zero_x), pr["high_level"], color="red", alpha=0.05)
    ax.set_xscale("log")
    ax.set_yscale("log")
    if zero_x is not None:
        ax.axvline(zero_x * 1.6, color="0.7", lw=0.8)
        ax.annotate("level 0", (zero_x, ax.get_ylim()[0]), fontsize=7, xytext=(0, 3), textcoords="offset points")
    ax.set_xlabel("level a (noise amplitude and/or disturbance)")
    ax.set_ylabel("ultimate bound p90 [m]")
    ax.set_title("Claim 2: bound vs level (lines: isotonic fit; red: significant decreases)")
    ax.legend(fontsize=7)
    return save(fig, path)


def fig_floor(ev: Mapping[str, Any], path: str | Path) -> Path:
    """Claim 3: noise-free floor vs ε per Ts, and the level sweep's approach to b(0)."""
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.2))
    eps = _arr(ev["eps"])
    for j, (t, row, lo, hi) in enumerate(
        zip(ev["Ts"], ev["floor_p90"], ev["floor_ci_low"], ev["floor_ci_high"], strict=True)
    ):
        p, lo_, hi_ = _arr(row), _arr(lo), _arr(hi)
        axs[0].errorbar(eps, p, yerr=[p - lo_, hi_ - p], fmt="o-", ms=3, capsize=2, color=f"C{j}", label=f"Ts={t:g} s")
        if "envelope" in ev:
            axs[0].plot(eps, _arr(ev["envelope"][j]), ":", color=f"C{j}", lw=1)
    axs[0].set_xscale("log")
    axs[0].set_yscale("log")
    axs[0].set_xlabel("hysteresis half-width ε [m/s]")
    axs[0].set_ylabel("noise-free ultimate bound p90 [m]")
    axs[0].set_title("floor vs ε and Ts (level 0; dotted: envelope (ε + U1·Ts)/λ)")
    axs[0].legend(fontsize=7)
    lv = _arr(ev["levels"])
    x, zero_x = _level_x(lv)
    b = _arr(ev["b"])
    ci = np.array([[np.nan if v is None else v for v in c] for c in ev["b_ci"]], dtype=float)
    axs[1].errorbar(x, b, yerr=[b - ci[:, 0], ci[:, 1] - b], fmt="o-", ms=3, capsize=2, color="C0")
    axs[1].axhline(b[0], color="k", ls=":", lw=1, label=f"b(0) = {b[0]:.3g} m")
    axs[1].set_xscale("log")
    axs[1].set_yscale("log")
    axs[1].set_xlabel("level a (noise + disturbance; leftmost point: a = 0)")
    axs[1].set_ylabel("p90 [m]")
    axs[1].set_title("approach to the floor as a → 0 (default ε, Ts)")
    axs[1].legend(fontsize=7)
    fig.suptitle("Claim 3: vanishing floor")
    return save(fig, path)


def fig_smallness(per_radius: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Claim 4: p90 (all vehicles) and converged fraction vs level per radius, with a*, the
    predicted range [c_lo, c_hi]·U1 and U1 marked."""
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.2))
    for j, e in enumerate(per_radius):
        lv = _arr(e["levels"])
        axs[0].plot(lv, _arr(e["p90"]), "o-", ms=3, color=f"C{j}", label=e["label"])
        axs[1].plot(lv, _arr(e["converged_frac"]), "o-", ms=3, color=f"C{j}", label=e["label"])
        if e["a_star"] is not None:
            for ax in axs:
                ax.axvline(e["a_star"], color=f"C{j}", ls="--", lw=1)
    if per_radius:
        e0 = per_radius[0]
        for ax in axs:
            ax.axvspan(e0["c_lo_U1"], e0["c_hi_U1"], color="0.9", zorder=0, label="predicted range of a*")
            ax.axvline(e0["U1"], color="k", ls=":", lw=1)
            ax.set_xlabel("level a (noise amplitude = disturbance)")
        axs[0].annotate("U1", (e0["U1"], 0.02), xycoords=("data", "axes fraction"), fontsize=8)
    axs[1].axhline(0.9, color="k", ls=":", lw=1)
    axs[0].set_yscale("log")
    axs[0].set_ylabel("p90 of window-max ‖e‖, all vehicles [m]")
    axs[1].set_ylabel("converged fraction (broken below 0.9)")
    axs[0].legend(fontsize=7)
    axs[0].set_title("bound (dashed: a*)")
    axs[1].set_title("converged (window-max ‖e‖ < study.converge_bound)")
    fig.suptitle("Claim 4: smallness condition")
    return save(fig, path)


def fig_tradeoff(ev: Mapping[str, Any], path: str | Path) -> Path:
    """Claim 5: bound and ROA vs k, one line per slice (λ, noise, Ts); solid: inside the committed
    domain, dashed: outside."""
    K = _arr(ev["k"])
    fig, axs = plt.subplots(1, 2, figsize=(12, 4.4))
    lams = sorted({s["lam"] for s in ev["slices"]})
    for s in ev["slices"]:
        col = f"C{lams.index(s['lam'])}"
        ls = "-" if s["in_domain"] else "--"
        mk = "o" if s["noise"] == 0 else "s"
        lab = f"λ={s['lam']:g} noise={s['noise']:g} Ts={s['Ts']:g}: {s['result']}"
        b = _arr(s["bound_p90"])
        axs[0].plot(K, b, ls=ls, marker=mk, color=col, ms=4, lw=1, label=lab)
        axs[1].plot(K, _arr(s["roa"]), ls=ls, marker=mk, color=col, ms=4, lw=1)
    axs[0].set_ylabel("bound: p90 of all vehicles from the smallest r0 [m]")
    axs[1].set_ylabel(f"ROA: largest r0 with ≥ {ev['roa_prob']:.0%} converged [m]")
    axs[1].axhline(max(ev["r0"]), color="0.6", ls=":", lw=1)
    for ax in axs:
        ax.set_xscale("log", base=2)
        ax.set_xlabel("k [s/m]")
    axs[0].set_yscale("log")
    axs[0].legend(fontsize=6, ncol=1)
    fig.suptitle(f"Claim 5: Remark 7 trade-off (solid: {ev['domain']}; circles: noise-free)")
    return save(fig, path)


def fig_dfeasibility(cells: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Claim 6: p90 vs D-feasibility margin (colour: speed; open: not D-feasible; star: figure-eight)."""
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.2))
    speeds = sorted({c["speed"] for c in cells if c["speed"] is not None})
    for j, v in enumerate(speeds):
        cs = sorted([c for c in cells if c["speed"] == v], key=lambda c: c["d_margin"])
        m = _arr([c["d_margin"] for c in cs])
        p = _arr([c["p90"] for c in cs])
        conv = _arr([c["conv"] for c in cs])
        feas = m > 0
        axs[0].plot(m, p, "-", color=f"C{j}", lw=0.8)
        axs[0].plot(m[feas], p[feas], "o", color=f"C{j}", label=f"circles v={v:g} m/s")
        axs[0].plot(m[~feas], p[~feas], "o", mfc="none", color=f"C{j}")
        axs[1].plot(m, conv, "o-", color=f"C{j}", ms=3, label=f"v={v:g} m/s")
    for c in cells:
        if c["speed"] is None:
            axs[0].plot([c["d_margin"]], [c["p90"]], "*", ms=10, color="k")
            axs[0].annotate(c["label"].replace("figure-eight ", "8: "), (c["d_margin"], c["p90"]), fontsize=6)
            axs[1].plot([c["d_margin"]], [c["conv"]], "*", ms=10, color="k")
    for ax in axs:
        ax.axvline(0, color="k", ls=":", lw=1)
        ax.set_xlabel("D-feasibility margin (eq. 10; < 0: not D-feasible)")
    axs[0].set_yscale("log")
    axs[0].set_ylabel("ultimate bound p90 [m]")
    axs[0].legend(fontsize=7)
    axs[1].set_ylabel("P(converged)")
    axs[1].legend(fontsize=7)
    fig.suptitle("Claim 6: bound and convergence vs D-feasibility margin (open: not D-feasible; ★ figure-eight)")
    return save(fig, path)


def fig_transient(cells: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Claim 7: empirical CDFs of position and orientation settling times per cell."""
    n = max(1, len(cells))
    fig, axs = plt.subplots(1, n, figsize=(3.6 * n, 3.6), squeeze=False)
    for ax, c in zip(axs[0], cells, strict=False):
        for key, lab, col in (("t_pos", "position ‖e‖", "C0"), ("t_theta", "orientation θ̃", "C3")):
            t = np.sort(np.asarray(c[key], float))
            if t.size:
                ax.step(t, np.arange(1, t.size + 1) / t.size, where="post", color=col, label=lab)
        ax.set_title(c["label"], fontsize=9)
        ax.set_xlabel("settling time [s]")
        ax.set_ylabel("fraction of vehicles settled")
        ax.set_ylim(0, 1.02)
    axs[0][0].legend(fontsize=7)
    fig.suptitle("Claim 7: settling to 1.1 × own ultimate bound")
    return save(fig, path)


#: the figure function of each claim, by claim number
FIGURES = {
    1: fig_boundedness,
    2: fig_level,
    3: fig_floor,
    4: fig_smallness,
    5: fig_tradeoff,
    6: fig_dfeasibility,
    7: fig_transient,
}


def theorem6_figures(plot: Mapping[int, Any], out: str | Path, names: Mapping[int, str]) -> list[Path]:
    """The figure of every claim in ``plot`` (its data by claim number) into ``out``, file names
    from ``names`` (by claim number)."""
    out = Path(out)
    return [FIGURES[num](data, out / names[num]) for num, data in plot.items()]
