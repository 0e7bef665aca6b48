"""Calibration figures: logged vs simulated pose, residuals over time, and the residual
histogram against the camera-noise level (one set per log)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .common import plt, save

__all__ = ["LogFigureData", "calibration_figures"]


@dataclass(frozen=True)
class LogFigureData:
    """One log: its ``name``; time ``t`` (n,) [s]; ``logged`` and ``simulated`` pose (n, 3)
    [m, m, rad] (NaN where not fitted); ``residual`` simulated minus logged (n, 3); the camera
    noise level ``sigma = (sigma_xy [m], sigma_theta [rad])`` and whether it was estimated."""

    name: str
    t: np.ndarray
    logged: np.ndarray
    simulated: np.ndarray
    residual: np.ndarray
    sigma: tuple[float, float]
    sigma_estimated: bool


def _pose(d: LogFigureData, out: Path) -> Path:
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    ax = axes[0]
    ax.plot(d.logged[:, 0], d.logged[:, 1], ".", ms=2, color="0.55", label="logged (camera)")
    ax.plot(d.simulated[:, 0], d.simulated[:, 1], "-", lw=1, color="C0", label="simulated (fitted model)")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"{d.name}: path")
    ax = axes[1]
    ax.plot(d.t, d.logged[:, 2], ".", ms=2, color="0.55", label="logged")
    ax.plot(d.t, d.simulated[:, 2], "-", lw=1, color="C1", label="simulated")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("heading theta [rad]")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"{d.name}: heading (unwrapped)")
    return save(fig, out / f"pose_{d.name}.png")


def _residuals(d: LogFigureData, out: Path) -> Path:
    fig, axes = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True)
    sx, sth = d.sigma
    axes[0].plot(d.t, 1000 * d.residual[:, 0], lw=0.6, label="x")
    axes[0].plot(d.t, 1000 * d.residual[:, 1], lw=0.6, label="y")
    for s in (-sx, sx):
        axes[0].axhline(1000 * s, color="k", ls="--", lw=0.8)
    axes[0].set_ylabel("position residual [mm]")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[1].plot(d.t, d.residual[:, 2], lw=0.6, color="C2", label="theta")
    for s in (-sth, sth):
        axes[1].axhline(s, color="k", ls="--", lw=0.8)
    axes[1].set_ylabel("heading residual [rad]")
    axes[1].set_xlabel("t [s]")
    axes[0].set_title(f"{d.name}: simulated minus logged (dashed: +-1 camera-noise sigma)")
    return save(fig, out / f"residuals_{d.name}.png")


def _histogram(d: LogFigureData, out: Path) -> Path:
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    how = "estimated" if d.sigma_estimated else "given"
    for ax, values, s, unit, label in (
        (axes[0], d.residual[:, :2].reshape(-1), d.sigma[0], "m", "position residual (x and y) [m]"),
        (axes[1], d.residual[:, 2], d.sigma[1], "rad", "heading residual [rad]"),
    ):
        v = values[np.isfinite(values)]
        if v.size == 0:
            continue
        ax.hist(v, bins=60, density=True, color="0.6", label="residuals")
        grid = np.linspace(min(v.min(), -4 * s), max(v.max(), 4 * s), 300)
        ax.plot(grid, np.exp(-0.5 * (grid / s) ** 2) / (s * np.sqrt(2 * np.pi)), "C3", label=f"N(0, sigma^2), {how}")
        for x in (-s, s):
            ax.axvline(x, color="C3", ls="--", lw=0.8)
        rms = float(np.sqrt(np.mean(v**2)))
        ax.set_title(f"RMS {rms:.3g} {unit} vs camera noise sigma {s:.3g} {unit}", fontsize=9)
        ax.set_xlabel(label)
        ax.set_ylabel("density [1/unit]")
        ax.legend(loc="upper right", fontsize=8)
    fig.suptitle(f"{d.name}: residual histogram")
    return save(fig, out / f"histogram_{d.name}.png")


def calibration_figures(logs: list[LogFigureData], out: str | Path) -> list[Path]:
    """For every log: ``pose_<name>.png``, ``residuals_<name>.png``, ``histogram_<name>.png``."""
    out = Path(out)
    written: list[Path] = []
    for d in logs:
        written += [_pose(d, out), _residuals(d, out), _histogram(d, out)]
    return written
