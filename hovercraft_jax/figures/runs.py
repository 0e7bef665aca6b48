"""The single-run figures: the paper's Figs. 5-8 and 18 of one vehicle's trajectory."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .common import plt, save

__all__ = ["single_run_figures"]


def single_run_figures(
    run: Mapping[str, np.ndarray], out: str | Path, title: str = "", *, zoom: float = 4.0
) -> list[Path]:
    """The paper's Figs. 5-8 and 18 for one run.

    ``run`` holds 1-D arrays ``t [s], x, y [m], theta [rad], vx, vy [m/s], omega [rad/s],
    x_ref, y_ref [m], theta_d [rad], Fs, Fp [N]`` (the trajectory CSV's columns) and
    ``vx_ref, vy_ref [m/s]``.  ``fans.png`` shows the whole run beside its last ``zoom``
    seconds (the switching is unreadable at the scale of the whole run).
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
    ax.set_ylabel("θ, θ_d [rad]")
    ax.set_title(f"Orientation vs its reference (Fig. 8) {title}".strip())
    ax.legend(loc="upper left", fontsize=8)
    paths.append(save(fig, out / "orientation.png"))

    fig, axs = plt.subplots(
        2, 2, figsize=(10, 4.4), sharex="col", sharey=True, gridspec_kw={"width_ratios": [2, 1], "wspace": 0.08}
    )
    t0 = max(float(t[0]), float(t[-1]) - zoom)
    window = t >= t0
    for row, (c, name) in enumerate((("Fs", "starboard"), ("Fp", "port"))):
        for col, keep in enumerate((slice(None), window)):
            ax = axs[row, col]
            ax.step(t[keep], run[c][keep], where="post", lw=0.8)
            ax.grid(alpha=0.3)
            ax.set_ylabel(f"{c} [N]")
            head = f"{name} fan" if col == 0 else f"{name} fan, last {float(t[-1]) - t0:g} s"
            ax.set_title(head, fontsize=9)
        axs[row, 0].axvspan(t0, float(t[-1]), color="C1", alpha=0.12, lw=0)
    for ax in axs[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(f"Fan commands (Fig. 18) {title}".strip())
    paths.append(save(fig, out / "fans.png"))
    return paths
