"""A sweep's figures: ultimate bound vs the swept value, error bands, sample paths."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..mc import simulate_vehicles
from ..study.parse import Study
from . import common as plots

__all__ = ["study_figures", "breakdown_level"]


def breakdown_level(x: np.ndarray, p90: np.ndarray, diverged: np.ndarray) -> float:
    """Smallest swept value at which the bound breaks down: some vehicle diverged, or
    the p90 ultimate bound reached 10x its value at the smallest swept value (an
    order-of-magnitude jump).  ``inf`` if it never does."""
    order = np.argsort(x)
    x, p90, diverged = np.asarray(x)[order], np.asarray(p90)[order], np.asarray(diverged)[order]
    hit = (diverged > 0) | (p90 >= 10 * p90[0])
    return float(x[np.argmax(hit)]) if np.any(hit) else float("inf")


def _label(values: dict[str, Any], skip: str) -> str:
    return ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in values.items() if k != skip)


def study_figures(
    study: Study,
    out: Path,
    results: dict[int, dict[str, np.ndarray]],
    rows: dict[int, dict[str, float]],
    margins: list[float],
) -> list[Path]:
    """Write the figures the study asks for; returns their paths."""
    from ..study.build import build_cell

    values = study.cell_values()
    name = study.settings.name
    written: list[Path] = []
    numeric = [a for a in study.axes if all(isinstance(v, (int, float)) for v in study.axes[a])]
    x_axis = study.figures.x or (numeric[0] if numeric else None)
    if x_axis is not None:
        groups: dict[str, list[int]] = {}
        for i, v in enumerate(values):
            groups.setdefault(_label(v, x_axis), []).append(i)
        series, margin, diverged, xs_of = {}, {}, {}, {}
        xs = None
        for label, idx in groups.items():
            idx = sorted(idx, key=lambda i: values[i][x_axis])
            xs = np.asarray([values[i][x_axis] for i in idx], float)
            xs_of[label] = xs
            series[label] = {q: np.asarray([rows[i][f"ultimate_{q}"] for i in idx]) for q in ("p50", "p90", "max")}
            margin[label] = np.asarray([margins[i] for i in idx])
            diverged[label] = np.asarray([rows[i]["diverged_frac"] for i in idx])
        brk = None
        if study.figures.breakdown:
            brk = {label: breakdown_level(xs_of[label], series[label]["p90"], diverged[label]) for label in series}
        show_margin = x_axis.startswith("reference.") or x_axis.startswith("vehicle.")
        written.append(
            plots.ultimate_vs_axis(
                xs,
                series,
                out / f"{name}_ultimate.png",
                xlabel=x_axis,
                margin=margin if show_margin else None,
                diverged=diverged,
                log_x=study.figures.log_x,
                log_y=study.figures.log_y,
                title=f"{name}: ultimate error bound ({study.settings.vehicles} vehicles per cell)",
                breakdown=brk,
            )
        )
    bands = [i for i in study.figures.bands if "trace" in results[i]]
    if bands:
        dt = study.settings.trace_dt
        traces = {_label(values[i], "") or f"cell {i}": results[i]["trace"] for i in bands}
        t = np.arange(next(iter(traces.values())).shape[1]) * dt
        written.append(
            plots.error_bands(
                t, traces, out / f"{name}_bands.png", title=f"{name}: ||e(t)|| across vehicles (Fig. 10 style)"
            )
        )
    if study.figures.paths and study.figures.paths_vehicles:
        cells = study.cells()
        paths = {}
        for i in study.figures.paths:
            cell = build_cell(cells[i], study.settings)
            rec = simulate_vehicles(
                cell, seed=study.settings.seed, cell_index=i, idx=np.arange(study.figures.paths_vehicles)
            )
            paths[_label(values[i], "") or f"cell {i}"] = (np.asarray(rec.X[..., :2]), np.asarray(rec.p_ref[0]))
        written.append(
            plots.sample_paths(paths, out / f"{name}_paths.png", title=f"{name}: sample paths (Fig. 9 style)")
        )
    return written
