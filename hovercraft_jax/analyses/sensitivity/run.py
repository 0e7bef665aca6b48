"""The ``sensitivity`` command's work: each cell's pick-and-freeze design run by the Monte Carlo
engine, its outputs, and their Sobol' indices.

The design of cell ``c`` with ``N`` rows and groups ``g_1 .. g_D``: row ``i`` of A is vehicle
``(seed, c, i)`` of the study's keys (its own Monte Carlo run), row ``i`` of B vehicle
``(seed, c, N + i)``, and row ``i`` of AB_j vehicle ``(seed, c, i)`` with the input columns of
``g_j`` (:mod:`.groups`) taken from vehicle ``(seed, c, N + i)``
(:func:`~hovercraft_jax.mc.run_mixed`): ``N (D + 2)`` closed loops, in one stream of chunks.
``c`` is the cell's key index (:meth:`~hovercraft_jax.study.parse.Study.key_index`); the swept
values are not inputs.

Outputs per vehicle: ``ultimate`` [m], its window-max ||e||, with a diverged vehicle at the
cell's cap (``study.cap``: the error at which a run counts as diverged, a lower bound of what it
would have reached); ``exceeds``, 1 where ``ultimate > b`` with ``b`` the ``exceed_quantile``
(0.9) quantile of the A rows' ``ultimate``; ``converged``, 1 where
:func:`~hovercraft_jax.mc.converged_mask` says so.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...mc import converged_mask, run_mixed
from ...study.build import build_cell
from ...study.parse import Study
from .estimator import SobolEstimate, bootstrap_rng, sobol_groups
from .groups import group_mask, resolve_groups
from .options import SensitivityOptions

__all__ = ["CellSensitivity", "design_rows", "design_outputs", "sensitivity_cell", "run_sensitivity", "study_groups"]


@dataclass(frozen=True)
class CellSensitivity:
    """One cell's analysis: ``index``, ``values`` (its swept values), the ``groups`` and
    ``outputs`` (the estimate's columns and rows), the ``estimate``, ``runs`` (closed loops of
    the design), ``exceed_level`` [m] (the bound b of ``exceeds``), ``diverged`` (vehicles of the
    design that diverged) and ``wall_s`` [s]."""

    index: int
    values: dict[str, Any]
    groups: tuple[str, ...]
    outputs: tuple[str, ...]
    estimate: SobolEstimate
    runs: int
    exceed_level: float
    diverged: int
    wall_s: float


def study_groups(study: Study, opts: SensitivityOptions) -> tuple[str, ...]:
    """The groups of an analysis of ``study`` (:func:`~.groups.resolve_groups` over its cells)."""
    return resolve_groups(opts.inputs, [build_cell(c, study.settings) for c in study.cells()])


def design_rows(n: int, groups: Sequence[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(a, b, from_b)`` of :func:`~hovercraft_jax.mc.run_mixed` for the design of ``n`` rows:
    the A rows, the B rows (vehicles ``n .. 2n - 1`` on their own), then AB_j for each group."""
    i = np.arange(n)
    masks = np.stack([group_mask(g) for g in groups]) if groups else np.zeros((0, group_mask("dummy").size), bool)
    a = np.concatenate([i, n + i, np.tile(i, len(groups))])
    b = np.concatenate([i, n + i, np.tile(n + i, len(groups))])
    none = np.zeros((2 * n, masks.shape[1]), bool)
    return a, b, np.concatenate([none, np.repeat(masks, n, axis=0)])


def design_outputs(
    res: dict[str, np.ndarray], n: int, *, cap: float, converge_bound: float, exceed_quantile: float
) -> tuple[dict[str, np.ndarray], float]:
    """Per output name (:data:`~.options.OUTPUTS`), its value at every design row (module
    docstring), and the bound b [m] of ``exceeds``."""
    diverged = np.asarray(res["diverged"], bool)
    ult = np.where(diverged, float(cap), np.asarray(res["ult"], float))
    level = float(np.quantile(ult[:n], exceed_quantile))
    return {
        "ultimate": ult,
        "exceeds": (ult > level).astype(float),
        "converged": converged_mask(diverged, res["ult"], converge_bound).astype(float),
    }, level


def _split(y: np.ndarray, n: int, d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(f_A (n,), f_B (n,), f_AB (d, n)) of one output's design values (the order of :func:`design_rows`)."""
    return y[:n], y[n : 2 * n], y[2 * n :].reshape(d, n)


def sensitivity_cell(
    study: Study,
    i: int,
    opts: SensitivityOptions,
    groups: Sequence[str],
    *,
    samples: int | None = None,
    on_chunk: Callable[[int, int, int], None] | None = None,
    devices: Any = None,
) -> CellSensitivity:
    """The analysis of cell ``i`` of ``study`` with ``groups`` (``samples``: N, default the
    options'); the bootstrap's generator from the study's seed and the cell's index."""
    t0 = time.perf_counter()
    s = study.settings
    n = int(samples or opts.samples)
    cell = build_cell(study.cells()[i], s)
    a, b, from_b = design_rows(n, groups)
    res = run_mixed(
        cell,
        seed=s.seed,
        cell_index=study.key_index(i),
        a=a,
        b=b,
        from_b=from_b,
        chunk=s.chunk,
        devices=devices,
        on_chunk=on_chunk,
    )
    assert res is not None
    ys, level = design_outputs(
        res, n, cap=float(cell.cap), converge_bound=float(s.converge_bound), exceed_quantile=opts.exceed_quantile
    )
    parts = [_split(ys[o], n, len(groups)) for o in opts.outputs]
    est = sobol_groups(
        np.stack([p[0] for p in parts]),
        np.stack([p[1] for p in parts]),
        np.stack([p[2] for p in parts], axis=1),
        confidence=opts.confidence,
        resamples=opts.resamples,
        rng=bootstrap_rng(s.seed, i),
    )
    return CellSensitivity(
        index=i,
        values=study.cell_values()[i],
        groups=tuple(groups),
        outputs=tuple(opts.outputs),
        estimate=est,
        runs=int(a.size),
        exceed_level=level,
        diverged=int(np.count_nonzero(res["diverged"])),
        wall_s=time.perf_counter() - t0,
    )


def run_sensitivity(
    study: Study,
    opts: SensitivityOptions,
    *,
    samples: int | None = None,
    progress: Callable[[int, int, int, int], None] | None = None,
    done: Callable[[CellSensitivity], None] | None = None,
) -> list[CellSensitivity]:
    """Every cell's analysis (:func:`sensitivity_cell`), one after the other;
    ``progress(cell, done, total, size)`` per chunk, ``done(result)`` per cell."""
    groups = study_groups(study, opts)
    out = []
    for i in range(len(study.cells())):
        cb = None if progress is None else (lambda d, t, sz, i=i: progress(i, d, t, sz))
        r = sensitivity_cell(study, i, opts, groups, samples=samples, on_chunk=cb)
        out.append(r)
        if done is not None:
            done(r)
    return out
