"""Figures (matplotlib, Agg backend).  Every function takes NumPy data and a path,
writes one PNG, and returns the path."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..util.io import atomic_write_with  # noqa: E402

__all__ = ["save", "single_run_figures"]


def save(fig: Any, path: str | Path) -> Path:
    """Save ``fig`` atomically as PNG and close it."""
    path = Path(path)
    atomic_write_with(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120, bbox_inches="tight"))
    plt.close(fig)
    return path


def single_run_figures(run: Mapping[str, np.ndarray], out: str | Path, title: str = "") -> list[Path]:
    """The paper's Figs. 5-8 and 18 for one run.

    ``run`` holds 1-D arrays ``t, x, y, theta, vx, vy, omega, x_ref, y_ref,
    theta_d, Fs, Fp`` (the trajectory CSV's columns) and ``vx_ref, vy_ref``.
    """
    out = Path(out)
    t = run["t"]
    paths: list[Path] = []

    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    ax.plot(run["x_ref"], run["y_ref"], "k--", lw=1.2, label="reference")
    ax.plot(run["x"], run["y"], "C0", lw=1.0, label="vehicle")
    ax.plot(run["x"][:1], run["y"][:1], "C0o", label="start")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"Path vs reference (Fig. 5) {title}".strip())
    ax.legend(loc="upper right", fontsize=8)
    paths.append(save(fig, out / "path.png"))

    fig, axs = plt.subplots(3, 1, figsize=(7, 6.5), sharex=True)
    for ax, c in zip(axs[:2], ("x", "y")):
        ax.plot(t, run[f"{c}_ref"], "k--", lw=1.0, label=f"{c}_ref")
        ax.plot(t, run[c], "C0", lw=1.0, label=c)
        ax.set_ylabel(f"{c} [m]")
        ax.legend(loc="upper right", fontsize=8)
    err = np.hypot(run["x"] - run["x_ref"], run["y"] - run["y_ref"])
    axs[2].semilogy(t, np.maximum(err, 1e-6), "C3", lw=1.0)
    axs[2].set_ylabel("||e|| [m]")
    axs[2].set_xlabel("t [s]")
    axs[0].set_title(f"Position vs time (Fig. 6) {title}".strip())
    paths.append(save(fig, out / "position.png"))

    fig, axs = plt.subplots(3, 1, figsize=(7, 6.5), sharex=True)
    for ax, c, ref in zip(axs, ("vx", "vy", "omega"), ("vx_ref", "vy_ref", None)):
        if ref is not None and ref in run:
            ax.plot(t, run[ref], "k--", lw=1.0, label=ref)
        ax.plot(t, run[c], "C0", lw=0.8, label=c)
        ax.set_ylabel(f"{c} [{'rad/s' if c == 'omega' else 'm/s'}]")
        ax.legend(loc="upper right", fontsize=8)
    axs[-1].set_xlabel("t [s]")
    axs[0].set_title(f"Velocities (Fig. 7) {title}".strip())
    paths.append(save(fig, out / "velocities.png"))

    fig, ax = plt.subplots(figsize=(7, 3.5))
    theta = run["theta"]
    # theta_d shown on theta's branch: theta - wrap(theta - theta_d)
    th_err = np.angle(np.exp(1j * (theta - run["theta_d"])))
    ax.plot(t, theta - th_err, "k--", lw=1.0, label="theta_d")
    ax.plot(t, theta, "C0", lw=1.0, label="theta")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("[rad]")
    ax.set_title(f"Orientation vs its reference (Fig. 8) {title}".strip())
    ax.legend(loc="upper left", fontsize=8)
    paths.append(save(fig, out / "orientation.png"))

    fig, axs = plt.subplots(2, 1, figsize=(7, 4), sharex=True)
    for ax, c, name in zip(axs, ("Fs", "Fp"), ("starboard", "port")):
        ax.step(t, run[c], where="post", lw=0.8)
        ax.set_ylabel(f"{c} [N]")
        ax.set_title(f"{name} fan", fontsize=9)
    axs[-1].set_xlabel("t [s]")
    fig.suptitle(f"Fan commands (Fig. 18) {title}".strip())
    paths.append(save(fig, out / "fans.png"))
    return paths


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
                for xi, yi, di in zip(np.asarray(x)[hit], np.asarray(ymark)[hit], d[hit]):
                    ax.annotate(
                        f"{100 * di:.0f}% div",
                        (xi, yi),
                        textcoords="offset points",
                        xytext=(3, 5),
                        fontsize=7,
                        color="red",
                    )
    for j, (label, xb) in enumerate((breakdown or {}).items()):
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
        for j, (label, mg) in enumerate(margin.items()):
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
    for ax, (label, (X, pref)) in zip(axs.flat, paths.items()):
        ax.plot(pref[:, 0], pref[:, 1], "k--", lw=1.0)
        for v in range(X.shape[0]):
            ax.plot(X[v, :, 0], X[v, :, 1], lw=0.7)
        ax.set_aspect("equal")
        ax.set_title(label, fontsize=9)
    for ax in list(axs.flat)[n:]:
        ax.axis("off")
    fig.suptitle(title)
    return save(fig, out)
