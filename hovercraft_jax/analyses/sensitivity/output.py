"""The ``sensitivity`` command's files (``sensitivity.csv``, ``sensitivity.json``, written
through the run folder) and the data of its figures (drawn by
:mod:`hovercraft_jax.figures.sensitivity`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...study.parse import Study
from ...study.run_folder import RunFolder
from ...study.schema import axis_label, value_label
from .groups import group_label
from .options import SensitivityOptions
from .run import CellSensitivity

__all__ = [
    "SENSITIVITY_FILES",
    "OUTPUT_LABELS",
    "sensitivity_columns",
    "sensitivity_rows",
    "sensitivity_document",
    "save_sensitivity",
    "output_names",
    "BarSeries",
    "HeatSeries",
    "bar_series",
    "heat_series",
    "bar_name",
]

SENSITIVITY_FILES = ("sensitivity.csv", "sensitivity.json")
#: a figure's words for each output
OUTPUT_LABELS = {
    "ultimate": "ultimate bound (window-max ||e|| [m])",
    "exceeds": "exceeds b (ultimate > the cell's p90 [m])",
    "converged": "converged",
}
_INDEX_COLUMNS = ("S1", "S1_ci_low", "S1_ci_high", "ST", "ST_ci_low", "ST_ci_high")


def sensitivity_columns(study: Study) -> tuple[str, ...]:
    """The columns of ``sensitivity.csv``: the cell, its swept values, the output and input
    group, the indices with their intervals, the runs of the cell's design."""
    return ("cell", *study.axes, "output", "input", *_INDEX_COLUMNS, "runs")


def _indices(r: CellSensitivity, o: int, g: int) -> tuple[float, ...]:
    e = r.estimate
    return tuple(float(x[o, g]) for x in (e.first, e.first_low, e.first_high, e.total, e.total_low, e.total_high))


def sensitivity_rows(study: Study, results: Sequence[CellSensitivity]) -> list[dict[str, Any]]:
    """One row per cell, output and input group (NaN indices for an output of zero variance)."""
    rows = []
    for r in results:
        for o, out in enumerate(r.outputs):
            for g, grp in enumerate(r.groups):
                vals = dict(zip(_INDEX_COLUMNS, _indices(r, o, g), strict=True))
                rows.append({"cell": r.index, **r.values, "output": out, "input": grp, **vals, "runs": r.runs})
    return rows


def sensitivity_document(study: Study, opts: SensitivityOptions, results: Sequence[CellSensitivity]) -> dict[str, Any]:
    """``sensitivity.json``: the options, and per cell its values, design, the bound of
    ``exceeds``, the outputs of zero variance and every index with its interval."""
    cells = []
    for r in results:
        e = r.estimate
        cells.append(
            {
                "cell": r.index,
                "values": r.values,
                "samples": e.n,
                "runs": r.runs,
                "exceed_level": r.exceed_level,
                "diverged": r.diverged,
                "wall_s": r.wall_s,
                "constant_outputs": [o for o, c in zip(r.outputs, e.constant, strict=True) if c],
                "indices": {
                    out: {
                        grp: dict(zip(_INDEX_COLUMNS, _indices(r, o, g), strict=True)) for g, grp in enumerate(r.groups)
                    }
                    for o, out in enumerate(r.outputs)
                },
            }
        )
    return {
        "study": study.settings.name,
        "seed": study.settings.seed,
        "options": opts.as_dict(),
        "inputs": list(results[0].groups) if results else [],
        "outputs": list(opts.outputs),
        "estimator": "scipy.stats.sobol_indices (Saltelli 2010 first order, Jansen total), percentile bootstrap",
        "cells": cells,
    }


def save_sensitivity(
    run: RunFolder, study: Study, opts: SensitivityOptions, results: Sequence[CellSensitivity]
) -> list[Path]:
    """Write ``sensitivity.csv`` and ``sensitivity.json`` into the run folder."""
    rows = sensitivity_rows(study, results)
    cols = sensitivity_columns(study)
    return [
        run.write_csv(SENSITIVITY_FILES[0], cols, ([row[c] for c in cols] for row in rows)),
        run.write_json(SENSITIVITY_FILES[1], sensitivity_document(study, opts, results)),
    ]


def bar_name(i: int) -> str:
    """The file name of cell ``i``'s bar chart."""
    return f"sensitivity_cell{i}.png"


# a shared name by design: every analysis that writes a run folder names the files it may write
# (removed before a run with --force) by ``output_names(study)``
def output_names(study: Study) -> tuple[str, ...]:
    """Every file a run may write besides ``study.toml`` and ``meta.json`` (an earlier run's,
    removed before a run with ``--force``)."""
    return (*SENSITIVITY_FILES, "sensitivity_heatmap.png", *(bar_name(i) for i in range(len(study.cells()))))


def _cell_title(study: Study, r: CellSensitivity) -> str:
    vals = ", ".join(value_label(k, v) for k, v in r.values.items())
    return (
        f"{study.settings.name}, cell {r.index}"
        + (f" ({vals})" if vals else "")
        + f": N = {r.estimate.n}, {r.runs:,} runs"
    )


@dataclass(frozen=True)
class BarSeries:
    """One cell's indices for its bar chart: ``groups`` (G,) labels, ``outputs`` (O,) labels,
    ``first``/``total`` (O, G) with ``*_low``/``*_high`` (O, G), ``confidence``, ``title``."""

    groups: tuple[str, ...]
    outputs: tuple[str, ...]
    first: np.ndarray
    first_low: np.ndarray
    first_high: np.ndarray
    total: np.ndarray
    total_low: np.ndarray
    total_high: np.ndarray
    confidence: float
    title: str


@dataclass(frozen=True)
class HeatSeries:
    """Every cell's total indices: ``x`` (C,) the swept values (or cell indices) with ``xlabel``,
    ``groups`` (G,), ``outputs`` (O,) labels and ``total`` (O, G, C); ``title``."""

    x: np.ndarray
    xlabel: str
    groups: tuple[str, ...]
    outputs: tuple[str, ...]
    total: np.ndarray
    title: str


def bar_series(study: Study, r: CellSensitivity) -> BarSeries:
    """The bar chart's data of cell result ``r``."""
    e = r.estimate
    return BarSeries(
        groups=tuple(group_label(g) for g in r.groups),
        outputs=tuple(OUTPUT_LABELS[o] for o in r.outputs),
        first=e.first,
        first_low=e.first_low,
        first_high=e.first_high,
        total=e.total,
        total_low=e.total_low,
        total_high=e.total_high,
        confidence=e.confidence,
        title=_cell_title(study, r),
    )


def heat_series(study: Study, results: Sequence[CellSensitivity]) -> HeatSeries:
    """The heat map's data: the total indices of every cell against the swept axis (a single
    numeric axis; otherwise the cell index)."""
    numeric = [a for a in study.axes if all(isinstance(v, (int, float)) for v in study.axes[a])]
    if len(study.axes) == 1 and numeric:
        x, xlabel = np.asarray([r.values[numeric[0]] for r in results], float), axis_label(numeric[0])
    else:
        x, xlabel = np.asarray([r.index for r in results], float), "cell"
    r0 = results[0]
    return HeatSeries(
        x=x,
        xlabel=xlabel,
        groups=tuple(group_label(g) for g in r0.groups),
        outputs=tuple(OUTPUT_LABELS[o] for o in r0.outputs),
        total=np.stack([r.estimate.total for r in results], axis=-1),
        title=f"{study.settings.name}: total Sobol' index S_T of each input (N = {r0.estimate.n} per cell)",
    )
