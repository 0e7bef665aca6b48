"""Figures of the general trajectory (Figs. 3/11 and 12): the reference inputs over the
feasible and D-feasible sets, the paper law's run and the controllers' errors (matplotlib).
Data in (see :mod:`hovercraft_jax.analyses.general`), PNGs out."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from .common import plt, save
from .runs import single_run_figures

__all__ = [
    "GeneralFigureData",
    "InputRegionsData",
    "general_figures",
    "feasible_regions",
    "reference_input_path",
]

#: a polygon or point set in the (u1 [m/s^2], u2 [rad/s^2]) plane
Polygon = tuple[np.ndarray, np.ndarray]


def feasible_regions(ax: Any, *, feasible: Polygon, d_feasible: Polygon, actions: Polygon) -> None:
    """Draw on ``ax`` the feasible set (rotated square of fan forces in [-F_rev, F_fwd]), the
    D-feasible box (10) and the nine fan actions, each given as (u1, u2) points in the
    (u1 [m/s^2], u2 [rad/s^2]) plane (the outlines closed)."""
    u1, u2 = feasible
    ax.fill(u1, u2, color="C2", alpha=0.12, label="feasible")
    ax.plot(u1, u2, "C2-", lw=1.0)
    bx, by = d_feasible
    ax.fill(bx, by, color="C0", alpha=0.15, label="D-feasible (10)")
    ax.plot(bx, by, "C0-", lw=1.0)
    ax.plot(actions[0], actions[1], "ks", ms=4, label="the nine fan actions")


def reference_input_path(
    paths: Mapping[str, Polygon], regions: Mapping[str, Polygon], out: str | Path, *, title: str = ""
) -> Path:
    """Fig. 3/11 style: the reference's (u1r(t), u2r(t)) over the feasible and D-feasible
    regions.  ``paths``: label -> (u1r, u2r); ``regions``: the keyword arguments of
    :func:`feasible_regions` (``feasible``, ``d_feasible``, ``actions``)."""
    fig, ax = plt.subplots(figsize=(6.5, 5.5))
    feasible_regions(ax, **regions)
    for j, (label, (u1, u2)) in enumerate(paths.items()):
        u1, u2 = np.asarray(u1), np.asarray(u2)
        ax.plot(u1, u2, f"C{3 + j}-", lw=1.5, label=label)
        ax.plot(u1[:1], u2[:1], f"C{3 + j}o", ms=6)  # a circle's inputs are one point
    ax.axhline(0, color="0.6", lw=0.5)
    ax.axvline(0, color="0.6", lw=0.5)
    ax.set_xlabel("u1 [m/s²]")
    ax.set_ylabel("u2 [rad/s²]")
    ax.legend(fontsize=8, loc="lower left")
    ax.grid(alpha=0.3)
    ax.set_title(title)
    return save(fig, out)


class InputRegionsData(Protocol):
    """The default vehicle's input regions (the analysis layer's ``InputRegions``)."""

    @property
    def feasible(self) -> Polygon: ...
    @property
    def d_feasible(self) -> Polygon: ...
    @property
    def actions(self) -> Polygon: ...


class GeneralFigureData(Protocol):
    """The figure-eight figures' data (the analysis layer's ``GeneralData``, read by attribute)."""

    @property
    def eight_inputs(self) -> Polygon: ...
    @property
    def feasibility_margin(self) -> float: ...
    @property
    def d_feasibility_margin(self) -> float: ...
    @property
    def circle_inputs(self) -> Mapping[float, Polygon]: ...
    @property
    def circle_speed(self) -> float: ...
    @property
    def regions(self) -> InputRegionsData: ...
    @property
    def tracking(self) -> Mapping[str, np.ndarray]: ...
    @property
    def errors(self) -> Mapping[str, tuple[np.ndarray, np.ndarray]]: ...
    @property
    def tail_max(self) -> Mapping[str, float]: ...
    @property
    def duration(self) -> float: ...


def general_figures(out: str | Path, data: GeneralFigureData) -> list[Path]:
    """Figs. 3/11 and 12 for the figure-eight: ``general_inputs.png`` (its (u1r, u2r), with its
    feasibility and D-feasibility margins, and the circles' ``circle_inputs`` (radius [m] ->
    (u1r, u2r) at ``circle_speed`` [m/s]) over ``regions``, see :func:`feasible_regions`),
    ``tracking/`` (the single-run figures of the paper law's run ``tracking``) and
    ``general_error.png`` (``errors``: controller -> (t [s], ||e(t)|| [m]), labelled with
    ``tail_max``: the max [m] over t >= ``duration``/2 [s])."""
    out = Path(out)
    r = data.regions
    regions = {"feasible": r.feasible, "d_feasible": r.d_feasible, "actions": r.actions}
    paths = {
        f"figure-eight (feasibility margin {data.feasibility_margin:.2f}, D-margin {data.d_feasibility_margin:.2f})": (
            data.eight_inputs
        )
    }
    for R, inputs in data.circle_inputs.items():
        paths[f"circle R = {R:g} m, v = {data.circle_speed:g} m/s"] = inputs
    written = [
        reference_input_path(
            paths,
            regions,
            out / "general_inputs.png",
            title="Reference inputs over the feasible / D-feasible sets (Figs. 3, 11)",
        )
    ]
    written += single_run_figures(data.tracking, out / "tracking", title="(figure-eight, Fig. 12)")
    fig, ax = plt.subplots(figsize=(7, 3.8))
    for c, (t, e) in data.errors.items():
        ax.semilogy(
            t,
            np.maximum(e, 1e-6),
            lw=0.9,
            label=f"{c}: max over t >= {data.duration / 2:g} s = {data.tail_max[c]:.3g} m",
        )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("||e(t)|| [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("figure-eight, noise-free, start at the origin at rest")
    written.append(save(fig, out / "general_error.png"))
    return written
