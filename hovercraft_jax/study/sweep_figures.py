"""A sweep's figures' data: what they show (the bound series, the error traces, the sample
paths), computed from a finished sweep folder's cells and rows; drawn by
:mod:`hovercraft_jax.figures.sweep` (re-exported by :mod:`.sweep`)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..mc import SUMMARY_CONF, CellSummary, breakdown_level, simulate_vehicles
from . import store
from .build import build_cell
from .parse import Study
from .schema import axis_label, value_label

__all__ = ["UltimateSeries", "SweepFigureData", "DrawFigures", "sweep_figure_data", "values_label"]


@dataclass(frozen=True)
class UltimateSeries:
    """The ultimate-bound figure's data: one series per group of cells that differ only in the
    x axis (label: the other swept values).  ``x``: the swept values of the last group;
    ``xs``: each group's; ``series``: label -> ``{"p50", "p90", "max"}`` ultimate bound [m];
    ``margin``: label -> D-feasibility margins (None: not shown); ``diverged``: label ->
    diverged fractions; ``breakdown``: label -> the series' breakdown level (smallest x at which
    fewer than 90 % of the vehicles converge, :func:`hovercraft_jax.mc.breakdown_level`, the
    definition of the Theorem 6 claim 4; NaN: none), None: not marked; ``ci``: label ->
    ``{"p50", "p90"}`` -> (low, high) [m], the ``summary.csv`` intervals of those quantiles
    (confidence ``ci_conf``; NaN ends: too few vehicles), None: not shown."""

    x: np.ndarray
    xlabel: str
    xs: dict[str, np.ndarray]
    series: dict[str, dict[str, np.ndarray]]
    margin: dict[str, np.ndarray] | None
    diverged: dict[str, np.ndarray]
    log_x: bool
    log_y: bool
    breakdown: dict[str, float] | None
    ci: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] | None = None
    ci_conf: float = SUMMARY_CONF


@dataclass(frozen=True)
class SweepFigureData:
    """Everything a sweep's figures show (drawn by :func:`hovercraft_jax.figures.sweep.study_figures`).

    ``name``: the study's name (the files' prefix); ``vehicles``: per cell; ``ultimate``: the
    bound-vs-swept-value figure (None without a numeric axis); ``trace_t`` [s] and ``traces``
    (label -> ``||e(t)||`` [m], vehicles x samples) for the band figure (empty: none);
    ``paths``: label -> (X (vehicles, samples, 2) [m], p_ref (samples, 2) [m]) for the
    sample-path figure (empty: none)."""

    name: str
    vehicles: int
    ultimate: UltimateSeries | None
    trace_t: np.ndarray | None
    traces: dict[str, np.ndarray]
    paths: dict[str, tuple[np.ndarray, np.ndarray]]


#: ``draw(data, folder)``: draws a sweep's figures into ``folder``, returns the files written
DrawFigures = Callable[[SweepFigureData, Path], Sequence[Path]]


def values_label(values: dict[str, Any], skip: str = "") -> str:
    """A legend's or panel's text for one cell's swept ``values`` (name -> value), ``skip`` left
    out: each as :func:`~.schema.value_label` writes it (``radius R = 1 m``), joined by commas."""
    return ", ".join(value_label(k, v) for k, v in values.items() if k != skip)


def _ultimate_series(study: Study, rows: dict[int, CellSummary]) -> UltimateSeries | None:
    values = study.cell_values()
    numeric = [a for a in study.axes if all(isinstance(v, (int, float)) for v in study.axes[a])]
    x_axis = study.figures.x or (numeric[0] if numeric else None)
    if x_axis is None:
        return None
    groups: dict[str, list[int]] = {}
    for i, v in enumerate(values):
        groups.setdefault(values_label(v, x_axis), []).append(i)
    series, margin, diverged, xs_of, ci, brk = {}, {}, {}, {}, {}, {}
    xs = None
    for label, idx in groups.items():
        idx = sorted(idx, key=lambda i: values[i][x_axis])
        xs = np.asarray([values[i][x_axis] for i in idx], float)
        xs_of[label] = xs
        series[label] = {q: np.asarray([getattr(rows[i], f"ultimate_{q}") for i in idx]) for q in ("p50", "p90", "max")}
        ci[label] = {
            q: tuple(np.asarray([getattr(rows[i], f"ultimate_{q}_ci_{end}") for i in idx]) for end in ("low", "high"))
            for q in ("p50", "p90")
        }
        margin[label] = np.asarray([rows[i].d_margin for i in idx])
        diverged[label] = np.asarray([rows[i].diverged_frac for i in idx])
        n = [int(rows[i].vehicles) for i in idx]
        conv = [int(round(float(rows[i].converged_frac) * m)) if m else 0 for i, m in zip(idx, n, strict=True)]
        a_star = breakdown_level(xs, conv, n).a_star
        brk[label] = float("nan") if a_star is None else a_star
    show_margin = x_axis.startswith("reference.") or x_axis.startswith("vehicle.")
    return UltimateSeries(
        x=xs,
        xlabel=axis_label(x_axis),
        xs=xs_of,
        series=series,
        margin=margin if show_margin else None,
        diverged=diverged,
        log_x=study.figures.log_x,
        log_y=study.figures.log_y,
        breakdown=brk if study.figures.breakdown else None,
        ci=ci,
    )


def sweep_figure_data(study: Study, out: str | Path, rows: dict[int, CellSummary]) -> SweepFigureData:
    """The data of the figures of a finished sweep in ``out`` (``rows``: every cell's summary,
    e.g. :attr:`SweepResult.rows`).  The error traces come from the cell files; the sample
    paths are simulated here (:func:`~hovercraft_jax.mc.simulate_vehicles`, the first
    ``figures.paths_vehicles`` vehicles with exactly their Monte Carlo draws)."""
    values = study.cell_values()
    traces: dict[str, np.ndarray] = {}
    for i in study.figures.bands:
        cell = store.load_cell(out, i)
        if "trace" in cell:
            traces[values_label(values[i]) or f"cell {i}"] = cell["trace"]
    trace_t = np.arange(next(iter(traces.values())).shape[1]) * study.settings.trace_dt if traces else None
    paths: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    if study.figures.paths and study.figures.paths_vehicles:
        cells = study.cells()
        for i in study.figures.paths:
            cell = build_cell(cells[i], study.settings)
            rec = simulate_vehicles(
                cell,
                seed=study.settings.seed,
                cell_index=study.key_index(i),
                idx=np.arange(study.figures.paths_vehicles),
            )
            paths[values_label(values[i]) or f"cell {i}"] = (np.asarray(rec.X[..., :2]), np.asarray(rec.p_ref[0]))
    return SweepFigureData(
        name=study.settings.name,
        vehicles=study.settings.vehicles,
        ultimate=_ultimate_series(study, rows),
        trace_t=trace_t,
        traces=traces,
        paths=paths,
    )
