"""The study comparison figure: the ultimate bound of several sweeps (one family each)
against a swept value (matplotlib).  Data in (see
:func:`hovercraft_jax.analyses.general.compare_series`), PNG out."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .common import plain_ticks, plt, save

__all__ = ["bound_vs_axis_by_family", "compare_figure"]


def bound_vs_axis_by_family(
    x: np.ndarray,
    series: Mapping[str, Mapping[str, np.ndarray]],
    out: str | Path,
    *,
    xlabel: str,
    title: str = "",
    log_y: bool = False,
    log_x: bool = False,
) -> Path:
    """Ultimate bound p50 (solid, band p50-max shaded) against ``x`` for several families
    (a family's own ``"x"`` entry, if any, replaces ``x``)."""
    fig, ax = plt.subplots(figsize=(7.0, 4.5), layout="constrained")
    for j, (label, q) in enumerate(series.items()):
        xq = q.get("x", x)
        ax.plot(xq, q["p50"], "-o", color=f"C{j}", ms=3, lw=1.6, label=f"{label}: p50 (band to max)")
        ax.fill_between(xq, q["p50"], q["max"], color=f"C{j}", alpha=0.1, lw=0)
        ax.plot(xq, q["max"], ":", color=f"C{j}", lw=0.8)
        if "p90" in q:
            ax.plot(xq, q["p90"], "--", color=f"C{j}", lw=1.0, label=f"{label}: p90")
    if log_y:
        ax.set_yscale("log")
        plain_ticks(ax, "y")
    if log_x:
        ax.set_xscale("log")
        plain_ticks(ax, "x")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("ultimate error bound [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    return save(fig, out)


def compare_figure(
    series: Mapping[str, Mapping[str, np.ndarray]],
    out: str | Path,
    *,
    xlabel: str,
    title: str = "",
    log_y: bool = False,
) -> Path:
    """Ultimate bound [m] of several sweep folders against their swept value: ``series``:
    label -> {"x", "p50", "p90", "max"} arrays (one family per folder, in drawing order)."""
    xs = None
    for q in series.values():
        xs = q["x"]
    return bound_vs_axis_by_family(xs, series, out, xlabel=xlabel, title=title, log_y=log_y)
