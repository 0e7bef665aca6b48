"""The figures' common ground (matplotlib): :func:`save` (atomic PNG at 120 dpi, tight box),
:func:`use_agg` and the sweep plots.  Every function takes NumPy data and a path, writes one
PNG, and returns the path.

Importing this module leaves matplotlib's backend alone (a notebook keeps its own); the
command line calls :func:`use_agg` before it draws."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from ..util.io import atomic_write_with

__all__ = ["plt", "use_agg", "save", "ultimate_vs_axis", "error_bands", "sample_paths"]


def use_agg() -> None:
    """Draw off-screen with the Agg backend (the command line's choice, made before drawing)."""
    plt.switch_backend("Agg")


def save(fig: Any, path: str | Path) -> Path:
    """Save ``fig`` atomically as PNG and close it."""
    path = Path(path)
    atomic_write_with(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120, bbox_inches="tight"))
    plt.close(fig)
    return path


def ultimate_vs_axis(
    x: np.ndarray,
    series: Mapping[str, Mapping[str, np.ndarray]],
    out: str | Path,
    *,
    xlabel: str,
    margin: Mapping[str, np.ndarray] | None = None,
    diverged: Mapping[str, np.ndarray] | None = None,
    log_x: bool = False,
    log_y: bool = False,
    title: str = "",
    breakdown: Mapping[str, float] | None = None,
) -> Path:
    """Ultimate-bound quantiles (p50 solid, p90 dashed, max dotted) against a swept value.

    ``series``: label -> {"p50", "p90", "max"} arrays over ``x`` (one family per
    value of the other axes); ``margin``: label -> D-feasibility margin, drawn on a
    second axis; ``diverged``: label -> diverged fraction, cells with any divergence
    are marked with a red cross and annotated; ``breakdown``: label -> x value of the
    breakdown, drawn as a vertical dotted line.
    """
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    for j, (label, q) in enumerate(series.items()):
        c = f"C{j}"
        ax.plot(x, q["p50"], "-o", color=c, ms=3, label=f"p50 {label}".strip())
        ax.plot(x, q["p90"], "--", color=c, label=f"p90 {label}".strip())
        ax.plot(x, q["max"], ":", color=c, label=f"max {label}".strip())
        if diverged is not None:
            d = np.asarray(diverged[label])
            hit = d > 0
            if np.any(hit):
                ymark = np.where(
                    np.isfinite(q["max"]), q["max"], np.nanmax(q["max"]) if np.any(np.isfinite(q["max"])) else 1.0
                )
                ax.plot(np.asarray(x)[hit], np.asarray(ymark)[hit], "x", color="red", ms=9, mew=2)
                for xi, yi, di in zip(np.asarray(x)[hit], np.asarray(ymark)[hit], d[hit], strict=True):
                    ax.annotate(
                        f"{100 * di:.0f}% div",
                        (xi, yi),
                        textcoords="offset points",
                        xytext=(3, 5),
                        fontsize=7,
                        color="red",
                    )
    for label, xb in (breakdown or {}).items():
        if np.isfinite(xb):
            ax.axvline(
                xb, color=f"C{list(series).index(label)}", ls="-.", lw=1.0, label=f"breakdown {label}: {xb:g}".strip()
            )
    if log_x:
        ax.set_xscale("log")
    if log_y:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("ultimate error bound ||e|| [m]")
    ax.grid(alpha=0.3)
    if margin is not None:
        ax2 = ax.twinx()
        for j, mg in enumerate(margin.values()):
            ax2.plot(x, mg, "-", color="0.5", lw=1.0, alpha=0.8, label="D-feasibility margin" if j == 0 else None)
        ax2.axhline(0.0, color="0.5", lw=0.6, ls="-.")
        ax2.set_ylabel("D-feasibility margin (grey)")
        ax2.legend(loc="lower right", fontsize=7)
    # outside the axes, so no curve is hidden
    ax.legend(loc="upper left", bbox_to_anchor=(1.13 if margin is not None else 1.01, 1.0), fontsize=7)
    ax.set_title(title)
    return save(fig, out)


def error_bands(
    t: np.ndarray, traces: Mapping[str, np.ndarray], out: str | Path, *, title: str = "", log_y: bool = True
) -> Path:
    """Median and 90 % band (5th-95th percentile) of ||e(t)|| across vehicles (Fig. 10).

    ``traces``: label -> (vehicles, samples) array (NaN after a divergence)."""
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for j, (label, tr) in enumerate(traces.items()):
        lo, med, hi = np.nanpercentile(tr, [5, 50, 95], axis=0)
        ax.fill_between(t, lo, hi, color=f"C{j}", alpha=0.25)
        ax.plot(t, med, color=f"C{j}", lw=1.2, label=f"{label} (median, 90 % band)")
    if log_y:
        ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("||e(t)|| [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    return save(fig, out)


def sample_paths(paths: Mapping[str, tuple[np.ndarray, np.ndarray]], out: str | Path, *, title: str = "") -> Path:
    """Vehicle paths beside their reference (Fig. 9).  ``paths``: label -> (X (n, samples, 2), p_ref (samples, 2))."""
    n = len(paths)
    cols = min(n, 4)
    rows = int(np.ceil(n / cols))
    fig, axs = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.6 * rows), squeeze=False)
    for ax, (label, (X, pref)) in zip(axs.flat, paths.items(), strict=False):
        ax.plot(pref[:, 0], pref[:, 1], "k--", lw=1.0)
        for v in range(X.shape[0]):
            ax.plot(X[v, :, 0], X[v, :, 1], lw=0.7)
        ax.set_aspect("equal")
        ax.set_title(label, fontsize=9)
    for ax in list(axs.flat)[n:]:
        ax.axis("off")
    fig.suptitle(title)
    return save(fig, out)
