"""The ``replay`` figures: a logged run over the bands of the simulated runs from its start."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .common import plt, save

__all__ = ["replay_error", "replay_switching"]


def _bands(ax: Any, x: np.ndarray, bands: np.ndarray, step: bool) -> None:
    """Shade the 5-95 % and 25-75 % bands of ``bands`` (5, n) and draw their median."""
    kw = {"step": "post"} if step else {}
    ax.fill_between(x, bands[0], bands[4], color="C0", alpha=0.18, lw=0, label="simulated 5-95 %", **kw)
    ax.fill_between(x, bands[1], bands[3], color="C0", alpha=0.3, lw=0, label="simulated 25-75 %", **kw)
    if step:
        ax.step(x, bands[2], where="post", color="C0", lw=1.2, label="simulated median")
    else:
        ax.plot(x, bands[2], color="C0", lw=1.2, label="simulated median")


def replay_error(
    t: np.ndarray,
    bands: np.ndarray,
    log_error: np.ndarray,
    out: str | Path,
    *,
    transient: float,
    title: str = "",
) -> Path:
    """The logged ||e(t)|| [m] over the simulated runs' 5/25/50/75/95 % quantiles ``bands``
    (5, n) per sample ``t`` (n,) [s]; the judged window starts at ``transient`` [s]."""
    fig, ax = plt.subplots(figsize=(8, 4.2))
    _bands(ax, t, bands, step=False)
    ax.plot(t, log_error, color="C3", lw=1.0, label="log")
    ax.axvspan(float(t[0]), transient, color="0.6", alpha=0.15, lw=0, label="transient (not judged)")
    ax.set_xlabel("t since the replayed row [s]")
    ax.set_ylabel("position error ||e(t)|| [m]")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(title, fontsize=10)
    return save(fig, out)


def replay_switching(
    window_t: np.ndarray,
    rate_bands: np.ndarray,
    log_rates: np.ndarray,
    out: str | Path,
    *,
    window: float,
    transient: float,
    title: str = "",
) -> Path:
    """The log's fan-command changes per second [1/s] in windows of ``window`` [s] starting at
    ``window_t`` (W,) [s], over the simulated runs' quantiles ``rate_bands`` (5, W)."""
    x = np.append(window_t, window_t[-1] + window)
    pad = lambda a: np.append(a, a[..., -1:], axis=-1)  # noqa: E731  (the last step's right edge)
    fig, ax = plt.subplots(figsize=(8, 3.8))
    _bands(ax, x, pad(rate_bands), step=True)
    ax.step(x, pad(log_rates), where="post", color="C3", lw=1.2, label="log")
    ax.axvspan(float(x[0]), transient, color="0.6", alpha=0.15, lw=0, label="transient (not judged)")
    ax.set_xlabel("t since the replayed row [s]")
    ax.set_ylabel(f"fan-command changes per second [1/s]\n(both fans, {window:g} s windows)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(title, fontsize=10)
    return save(fig, out)
