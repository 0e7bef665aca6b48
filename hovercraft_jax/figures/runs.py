"""The single-run figures: the paper's Figs. 5-8 and 18 of one vehicle's trajectory."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .common import plt, save

__all__ = ["single_run_figures"]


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
    for ax, c in zip(axs[:2], ("x", "y"), strict=True):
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
    for ax, c, ref in zip(axs, ("vx", "vy", "omega"), ("vx_ref", "vy_ref", None), strict=True):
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
    for ax, c, name in zip(axs, ("Fs", "Fp"), ("starboard", "port"), strict=True):
        ax.step(t, run[c], where="post", lw=0.8)
        ax.set_ylabel(f"{c} [N]")
        ax.set_title(f"{name} fan", fontsize=9)
    axs[-1].set_xlabel("t [s]")
    fig.suptitle(f"Fan commands (Fig. 18) {title}".strip())
    paths.append(save(fig, out / "fans.png"))
    return paths
