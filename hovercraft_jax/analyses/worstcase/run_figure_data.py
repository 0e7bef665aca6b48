"""The worst-case figures' data, read from a worst-case run folder: one :class:`SearchPanelData`
per cell (the search by generation, the random Monte Carlo's quantiles, the worst trace) and,
where the folder holds a method comparison, one :class:`MethodsPanelData` per cell.  Both the
``worst-case`` command (from the folder it has just written) and ``plot worstcase`` draw from
:func:`worstcase_figure_data`, so a redrawn figure is the one the run drew.  Nothing here draws (see
:mod:`hovercraft_jax.figures.worstcase`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ...study.run_folder import Run
from .compare import REQUIREMENTS
from .run import cell_label, npz_name, stored_study

__all__ = ["SearchPanelData", "MethodsPanelData", "WorstCaseFigureData", "worstcase_figure_data"]


@dataclass(frozen=True)
class SearchPanelData:
    """One cell's search for the figures.

    label: the cell's swept values; generation, best, gen_max, gen_p50: the search by
    generation (best so far, population max and median) [m]; mc: the random Monte Carlo's
    ``p50``, ``p99``, ``max`` [m]; fixed_max: max of the random constant draws with fixed
    noise [m] (NaN: none); t [s], e [m], delta (samples, 3) [m/s², m/s², rad/s²]: the worst
    trace; t0 [s], e0 [m]: the fixed vehicle's own random draw.
    """

    label: str
    generation: np.ndarray
    best: np.ndarray
    gen_max: np.ndarray
    gen_p50: np.ndarray
    mc: Mapping[str, float]
    fixed_max: float
    t: np.ndarray
    e: np.ndarray
    delta: np.ndarray
    t0: np.ndarray
    e0: np.ndarray


@dataclass(frozen=True)
class MethodsPanelData:
    """One cell's method comparison for the figures.

    label: the cell's swept values; curves: method -> one (simulations, best so far [m]) pair of
    arrays per seed; first: (method, requirement) -> the seeds' simulations to the first
    violation (NaN: none); mc_max, bias_best [m]: the random Monte Carlo max and the best
    constant-bias adversary; b: requirement name -> level [m].
    """

    label: str
    curves: Mapping[str, Sequence[tuple[np.ndarray, np.ndarray]]]
    first: Mapping[tuple[str, str], np.ndarray]
    mc_max: float
    bias_best: float
    b: Mapping[str, float]


@dataclass(frozen=True)
class WorstCaseFigureData:
    """A worst-case run folder's figures: the study's ``name``, its ``transient`` [s], one search
    panel per cell and (empty: no method comparison) one methods panel per cell."""

    name: str
    transient: float
    panels: tuple[SearchPanelData, ...]
    methods: tuple[MethodsPanelData, ...] = ()


def _floats(rows: Sequence[Mapping[str, str]], column: str) -> np.ndarray:
    return np.asarray([float(r[column]) for r in rows])


def _search_panel(
    run: Run, row: Mapping[str, str], history: Sequence[Mapping[str, str]], label: str
) -> SearchPanelData:
    """The search panel of ``row`` (a worstcase.csv row) from its history rows and npz file."""
    a = run.arrays(npz_name(int(row["cell"])))
    return SearchPanelData(
        label=label,
        generation=_floats(history, "generation"),
        best=_floats(history, "best"),
        gen_max=_floats(history, "gen_max"),
        gen_p50=_floats(history, "gen_p50"),
        mc={q: float(row[f"mc_{q}"]) for q in ("p50", "p99", "max")},
        fixed_max=float(row["fixed_random_max"]),
        t=a["t"],
        e=a["e"],
        delta=a["delta"],
        t0=a["t"],  # the vehicle's own draw runs on the same samples
        e0=a["e_random_vehicle"],
    )


def _methods_panel(
    row: Mapping[str, str], runs: Sequence[Mapping[str, str]], curves: Sequence[Mapping[str, str]], label: str
) -> MethodsPanelData:
    """The methods panel of ``row`` (a worstcase.csv row) from the cell's runs.csv and curves.csv rows."""
    cv: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    first: dict[tuple[str, str], np.ndarray] = {}
    for m in dict.fromkeys(x["method"] for x in runs):
        mine = [x for x in runs if x["method"] == m]
        for seed in dict.fromkeys(x["seed"] for x in mine):
            pts = [p for p in curves if p["method"] == m and p["seed"] == seed]
            cv.setdefault(m, []).append((_floats(pts, "sims"), _floats(pts, "best")))
        first.update({(m, q): _floats(mine, f"first_violation_{q}") for q in REQUIREMENTS})
    return MethodsPanelData(
        label=label,
        curves=cv,
        first=first,
        mc_max=float(row["mc_max"]),
        bias_best=float(row["bias_best"]),
        b={q: float(row[q]) for q in REQUIREMENTS},
    )


def worstcase_figure_data(run: Run) -> WorstCaseFigureData:
    """The figures' data of the worst-case run folder ``run`` (:func:`~.run.worstcase_run`): from
    its worstcase.csv, history.csv, worst_cellNNN.npz and study.toml (the cells' labels), and
    with a method comparison its runs.csv and curves.csv."""
    study, _ = stored_study(run)
    values = study.cell_values()
    rows = run.table("worstcase.csv")
    history = run.table("history.csv")
    labels = [cell_label(values[int(r["cell"])], int(r["cell"])) for r in rows]
    panels = tuple(
        _search_panel(run, r, [h for h in history if h["cell"] == r["cell"]], label)
        for r, label in zip(rows, labels, strict=True)
    )
    methods: tuple[MethodsPanelData, ...] = ()
    if "curves.csv" in run.files:
        runs, curves = run.table("runs.csv"), run.table("curves.csv")
        methods = tuple(
            _methods_panel(
                r, [x for x in runs if x["cell"] == r["cell"]], [x for x in curves if x["cell"] == r["cell"]], label
            )
            for r, label in zip(rows, labels, strict=True)
        )
    name, transient = study.settings.name, float(study.settings.transient)
    return WorstCaseFigureData(name=name, transient=transient, panels=panels, methods=methods)
