"""The certified ultimate bound's figure (``certify.png``): one row per level run of each cell, with
the final set projected onto its first two chart coordinates (``sigma_x, sigma_y`` or ``s1, s2``:
rotations of ``s``, so the circles ``||s|| = lambda U`` and ``||s|| = lambda x`` the simulated bound
are drawn there) and onto its last two (``psi, omega`` or ``theta_err, omega``), its failing cells
in red, and a panel comparing the lower bounds (the random Monte Carlo maximum, the per-sample
adversary's worst), the largest simulated ``||s|| / lambda`` and ``U`` where the check closed.

Data in, PNG out: :func:`certify_figure` reads a certify run's cells (``hovercraft_jax.analyses.
certify.run.CellCertificate``) by attribute, so this module needs nothing from the analysis layer.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.patches import Circle, Patch

from .common import plt, save

__all__ = ["CertifyLevelData", "CertifyCellData", "AXIS_LABELS", "certify_figure"]

#: the chart coordinates' labels (with units) per chart name
AXIS_LABELS = {
    "state": (r"$\sigma_x$ [m/s]", r"$\sigma_y$ [m/s]", r"$\psi$ [rad]", r"$\omega$ [rad/s]"),
    "law": (r"$s_1$ [m/s]", r"$s_2$ [m/s]", r"$\theta_{err}$ [rad]", r"$\omega$ [rad/s]"),
}
_SET = ListedColormap(["#4c72b0"])
_FAIL = ListedColormap(["#d62728"])
_MARKERS = (
    ("random Monte Carlo max", "#4c72b0"),
    ("adversary's worst", "#dd8452"),
    (r"simulated max $\|s\|/\lambda$", "#55a868"),
    (r"$U = \sup \|s\|/\lambda$", "#222222"),
)


class _Grid(Protocol):
    @property
    def lo(self) -> Sequence[float]: ...
    @property
    def step(self) -> Sequence[float]: ...
    @property
    def shape(self) -> Sequence[int]: ...


class _Named(Protocol):
    @property
    def name(self) -> str: ...


class _Failing(Protocol):
    @property
    def cell(self) -> Sequence[int]: ...


class _Result(Protocol):
    @property
    def certified(self) -> bool: ...
    @property
    def grid(self) -> _Grid: ...
    @property
    def chart(self) -> _Named: ...
    @property
    def occupied(self) -> np.ndarray: ...
    @property
    def U(self) -> float: ...
    @property
    def failing(self) -> Sequence[_Failing]: ...
    @property
    def reason(self) -> str: ...


class _Reduced(Protocol):
    @property
    def beta(self) -> float: ...


class CertifyLevelData(Protocol):
    """One level's check (``hovercraft_jax.analyses.certify.run.LevelResult``): the level, the reduced
    cell (its ``beta`` = lambda [1/s]), the invariance result, the simulated ``max ||s|| / lambda`` [m]
    and the random Monte Carlo maximum of ``||e||`` [m]."""

    @property
    def level(self) -> float: ...
    @property
    def reduced(self) -> _Reduced: ...
    @property
    def result(self) -> _Result: ...
    @property
    def simulated_s_bound(self) -> float: ...
    @property
    def found_random(self) -> float: ...


class CertifyCellData(Protocol):
    """One study cell's gate (``hovercraft_jax.analyses.certify.run.CellCertificate``): its label, its
    levels in the order run (the study's own first) and the adversary's worst [m] at the first (NaN:
    not run)."""

    @property
    def label(self) -> str: ...
    @property
    def levels(self) -> Sequence[CertifyLevelData]: ...
    @property
    def found_adversary(self) -> float: ...


def _edges(grid: _Grid, axis: int) -> np.ndarray:
    return float(grid.lo[axis]) + np.arange(int(grid.shape[axis]) + 1) * float(grid.step[axis])


def _failing_set(result: _Result) -> np.ndarray:
    out = np.zeros(tuple(int(n) for n in result.grid.shape), bool)
    for f in result.failing:
        out[tuple(int(i) for i in f.cell)] = True
    return out


def _draw_projection(ax: Any, level: CertifyLevelData, axes: tuple[int, int], *, circles: bool) -> None:
    """The set's shadow onto ``axes`` (blue cells) and over it its failing cells (red, the more opaque
    the larger their share of the set's cells above that shadow cell)."""
    r = level.result
    labels = AXIS_LABELS.get(r.chart.name, tuple(f"coordinate {a}" for a in range(4)))
    x, y = _edges(r.grid, axes[0]), _edges(r.grid, axes[1])
    occupied = np.asarray(r.occupied, bool)
    other = tuple(a for a in range(4) if a not in axes)
    held = occupied.sum(axis=other).T
    failing = _failing_set(r).sum(axis=other).T
    extent = (x[0], x[-1], y[0], y[-1])
    image = np.zeros((*held.shape, 4))
    image[held > 0] = _SET(0)
    share = np.where(held > 0, failing / np.maximum(held, 1), 0.0)
    mix = (0.35 + 0.65 * share[failing > 0])[:, None]  # red over blue, by the failing share
    image[failing > 0, :3] = mix * np.asarray(_FAIL(0)[:3]) + (1 - mix) * np.asarray(_SET(0)[:3])
    ax.imshow(image, extent=extent, origin="lower", interpolation="nearest", aspect="auto")
    xlim, ylim = [x[0], x[-1]], [y[0], y[-1]]
    if circles:
        beta = float(level.reduced.beta)
        for value, style in ((level.simulated_s_bound, ":"), (r.U if r.certified else math.nan, "-")):
            if math.isfinite(value):
                rad = beta * value
                ax.add_patch(Circle((0.0, 0.0), rad, fill=False, ls=style, lw=1.2, color="k"))
                xlim, ylim = (
                    [min(xlim[0], -1.05 * rad), max(xlim[1], 1.05 * rad)],
                    [min(ylim[0], -1.05 * rad), max(ylim[1], 1.05 * rad)],
                )
        ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(f"{labels[axes[0]]} ({r.chart.name} chart)")
    ax.set_ylabel(labels[axes[1]])
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)


def _draw_bounds(ax: Any, level: CertifyLevelData, adversary: float, missing: str) -> None:
    """The lower bounds, the simulated bound and ``U`` [m] as bars on one axis (``missing``: the text
    where the adversary's worst is NaN)."""
    r = level.result
    values = (level.found_random, adversary, level.simulated_s_bound, r.U if r.certified else math.nan)
    ys = np.arange(len(_MARKERS))[::-1]
    for (label, colour), v, yy in zip(_MARKERS, values, ys, strict=True):
        if math.isfinite(v):
            ax.barh(yy, v, color=colour, height=0.6)
            ax.text(v, yy, f" {v:.3g}", va="center", fontsize=8)
        elif label == _MARKERS[3][0]:
            ax.text(0.0, yy, f" not certified ({r.reason})", va="center", fontsize=8, color=_FAIL(0))
        else:
            ax.text(0.0, yy, f" {missing if label == _MARKERS[1][0] else 'not run'}", va="center", fontsize=8)
    ax.set_yticks(ys, [m[0] for m in _MARKERS], fontsize=8)
    finite = [v for v in values if math.isfinite(v)]
    ax.set_xlim(0.0, 1.3 * max(finite) if finite else 1.0)
    ax.set_ylim(-0.6, len(_MARKERS) - 0.4)
    ax.set_xlabel(r"$\|e\|$ [m]")


def certify_figure(cells: Sequence[CertifyCellData], out: str | Path, *, title: str = "") -> Path:
    """``certify.png``: per level run of each cell, the final set's two projections and the bounds
    panel (module docstring); returns ``out``."""
    rows = [(c, i, lv) for c in cells for i, lv in enumerate(c.levels)]
    fig, axs = plt.subplots(max(len(rows), 1), 3, figsize=(13.0, 3.6 * max(len(rows), 1)), squeeze=False)
    for (cell, i, lv), row in zip(rows, axs, strict=False):
        verdict = f"certified, U = {lv.result.U:.3g} m" if lv.result.certified else "not certified"
        row[0].set_title(f"{cell.label}: level {lv.level:g}: {verdict}", fontsize=10, loc="left")
        _draw_projection(row[0], lv, (0, 1), circles=True)
        _draw_projection(row[1], lv, (2, 3), circles=False)
        missing = "not run" if i == 0 else "run at the study's level only"
        _draw_bounds(row[2], lv, cell.found_adversary if i == 0 else math.nan, missing)
    handles = [
        Patch(color=_SET(0), label="the set (projection)"),
        Patch(color=_FAIL(0), label="failing cells (the redder, the larger their share)"),
        plt.Line2D([], [], color="k", ls="-", label=r"$\|s\| = \lambda U$"),
        plt.Line2D([], [], color="k", ls=":", label=r"simulated max $\|s\|$"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=9, frameon=False)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0.0, 0.04, 1.0, 1.0))
    return save(fig, out)
