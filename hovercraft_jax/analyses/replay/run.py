"""The ``replay`` command's work: a flight log against a study cell's simulated runs, and its
files ``replay.json`` and ``replay.csv`` (written through the run folder, whose ``meta.json`` holds
the provenance).

The replayed stretch is one segment of the log (:attr:`ReplayOptions.segment`, default the
first; the others are not used: each starts from its own state and would be a replay of its
own).  Its first row is the reference's ``t = start`` with ``start`` = that row's time since
the log's first row + ``offset`` (so, by default, the log's first row is the reference's
``t = 0``).  Every simulated vehicle starts at the logged state (:func:`start_state`), runs as
many samples as the segment has rows, on the study's ``run.Ts`` grid, and row ``j`` of the
segment is compared with sample ``j``.

The log is judged under every assumption variant it cannot tell apart (:mod:`.variants`: velocity
estimate, fan lag, disturbance; :attr:`ReplayOptions.vary`), each variant's vehicles keeping
their Monte Carlo draws (the same ``vehicle_key(seed, cell, i)``), each verdict corrected for the
K variants (:data:`~.compare.CORRECTION`).  ``replay.csv`` and the figures are the study's own
variant; ``replay.json`` holds every variant.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ...study.flightlog import FlightLog, LogError
from ...study.parse import Study, input_files
from ...study.run_folder import RunFolder
from .compare import (
    CORRECTION,
    MIN_INSIDE,
    QUANTILES,
    SWITCH_WINDOW,
    TYPICAL_RANGE,
    LogComparison,
    LogVerdict,
    compare,
    corrected_range,
    verdict,
)
from .simulate import check_period, command_changes, replay_cell, simulate_runs, start_state
from .variants import AXIS_NAMES, ModelVariant, explain, variants_of

__all__ = [
    "ReplayOptions",
    "VariantReplay",
    "Replay",
    "ReplayPlan",
    "plan_replay",
    "replay",
    "replay_json",
    "replay_rows",
    "replay_inputs",
    "save_replay",
    "CSV_COLUMNS",
]


@dataclass(frozen=True, kw_only=True)
class ReplayOptions:
    """cell: the study cell; segment: the log segment replayed; offset [s]: the reference time of
    the log's first row; vehicles: simulated runs (None: the study's ``vehicles``); transient
    [s]: start of the judged window after the replayed row (None: the study's ``transient``, at
    most half the replayed stretch); chunk: vehicles per compiled batch (None: the study's);
    vary: the assumption axes whose variants the log is judged under
    (:func:`.variants.variants_of`; empty: the cell's own assumptions alone, one comparison)."""

    cell: int = 0
    segment: int = 0
    offset: float = 0.0
    vehicles: int | None = None
    transient: float | None = None
    chunk: int | None = None
    vary: tuple[str, ...] = AXIS_NAMES


@dataclass(frozen=True)
class VariantReplay:
    """The log under one :class:`~.variants.Variant`: the ``comparison`` with its simulated runs
    (``comparison.verdict``: the rule for a single comparison, uncorrected), the ``corrected``
    verdict (one of the replay's K comparisons, :data:`~.compare.CORRECTION`) and ``diverged``:
    its simulated runs that diverged."""

    variant: ModelVariant
    comparison: LogComparison
    corrected: LogVerdict
    diverged: int


@dataclass(frozen=True)
class Replay:
    """A replay: the log and study files, the options resolved (``start`` [s]: the reference
    time of the replayed row; ``transient`` [s]; ``vehicles``; ``seed``: the study's), the start
    state ``X0`` (6,) [m, m, rad, m/s, m/s, rad/s] and where its velocities came from
    (``"fit"`` or ``"reference"``, :func:`start_state`), ``segments``: the log's segment count,
    ``diverged``: simulated runs that diverged (their error counts as the study's cap), and the
    :class:`~.compare.Comparison`, both of the study's own variant; ``variants``: the log under
    each assumption variant judged (table order, the own among them), ``notes``: the axes run
    at one level because their two coincide in this cell, and ``vary``: the axes varied."""

    log: str
    study: str
    cell: int
    segment: int
    segments: int
    offset: float
    start: float
    transient: float
    vehicles: int
    seed: int
    X0: np.ndarray
    start_velocity: str
    diverged: int
    comparison: LogComparison
    variants: tuple[VariantReplay, ...]
    notes: tuple[str, ...]
    vary: tuple[str, ...] = AXIS_NAMES

    @property
    def own(self) -> VariantReplay:
        """The study's own variant."""
        return next(v for v in self.variants if v.variant.own)

    def explanation(self, *, corrected: bool = True) -> str:
        """Which assumptions the log contradicts (:func:`.variants.explain`), by the corrected
        verdicts (``corrected = False``: the single-comparison rule's)."""
        flags = [(v.corrected if corrected else v.comparison.verdict).typical for v in self.variants]
        return explain([v.variant for v in self.variants], flags)


def _segment(log: FlightLog, options: ReplayOptions) -> tuple[int, int]:
    if not 0 <= options.segment < len(log.segments):
        raise LogError(
            f"{log.path}: --segment = {options.segment}: allowed is 0 to {len(log.segments) - 1} (the log's segments)"
        )
    a, b = log.segments[options.segment]
    if b - a < 2:
        raise LogError(f"{log.path}: row {a + 2}: segment {options.segment} has {b - a} row: allowed is at least 2")
    return a, b


@jax.jit
def _positions(reference: Any, t: jax.Array) -> jax.Array:
    """``p_r(t)`` (n, 2) [m] at the times ``t`` (n,) [s]."""
    return jax.vmap(reference)(t)


def _judge(
    log: FlightLog,
    study: Study,
    options: ReplayOptions,
    plan: ReplayPlan,
    variant: ModelVariant,
    *,
    progress: Callable[[int, int], None] | None,
) -> VariantReplay:
    """The log's rows ``plan.rows`` against the cell's ``plan.vehicles`` vehicles under
    ``variant``, from ``plan.X0``, its verdict corrected for the plan's variants."""
    a, b = plan.rows
    n = b - a
    settings = study.settings
    cell = replay_cell(study, options.cell, start=plan.start, variant=None if variant.own else variant)
    Ts = float(cell.run.Ts)
    runs = simulate_runs(
        cell,
        plan.X0,
        seed=int(settings.seed),
        cell_index=options.cell,
        vehicles=plan.vehicles,
        n_samples=n,
        chunk=int(settings.chunk if options.chunk is None else options.chunk),
        cap=float(settings.cap),
        progress=progress,
    )
    t = log.t[a:b] - log.t[a]
    p_ref = np.asarray(_positions(cell.reference, jnp.asarray(t)), float)  # p_r(t + start)
    log_error = np.hypot(*(log.pose[a:b, :2] - p_ref).T)
    c = compare(
        np.arange(n) * Ts,
        log_error,
        command_changes(log.commands[a:b]),
        runs.error,
        runs.changes,
        Ts=Ts,
        transient=plan.transient,
    )
    v = c.verdict
    corrected = verdict(v.error_percentile, v.switching_percentile, v.inside_fraction, comparisons=len(plan.variants))
    return VariantReplay(variant=variant, comparison=c, corrected=corrected, diverged=int(runs.diverged.sum()))


def _offset_progress(
    progress: Callable[[int, int], None] | None, k: int, total: int
) -> Callable[[int, int], None] | None:
    """``progress`` counting the runs of variant ``k`` after those of the ones before it (the
    call before a later variant's first batch is not repeated)."""
    if progress is None:
        return None

    def show(done: int, vehicles: int) -> None:
        if done or not k:
            progress(k * vehicles + done, total)

    return show


@dataclass(frozen=True)
class ReplayPlan:
    """A replay's inputs checked and resolved (:func:`plan_replay`): the replayed ``rows``
    (half-open) of the log, ``start`` [s] (the reference time of its first), ``transient`` [s],
    ``vehicles``, the start state ``X0`` (6,) and where its velocities came from, the
    assumption ``variants`` judged and ``notes`` (the axes run at one level)."""

    rows: tuple[int, int]
    start: float
    transient: float
    vehicles: int
    X0: np.ndarray
    start_velocity: str
    variants: tuple[ModelVariant, ...]
    notes: tuple[str, ...]


def plan_replay(log: FlightLog, study: Study, options: ReplayOptions = ReplayOptions()) -> ReplayPlan:
    """Check and resolve a replay's inputs before any vehicle is simulated (a command calls it
    before it opens its run folder): bad options raise a one-line
    :class:`~hovercraft_jax.study.schema.StudyError` (a :class:`LogError` for the log's)."""
    a, b = _segment(log, options)
    n = b - a
    start = float(log.t[a] - log.t[0]) + float(options.offset)
    cell = replay_cell(study, options.cell, start=start)
    check_period(log, cell, study)
    Ts = float(cell.run.Ts)
    settings = study.settings
    transient = min(float(settings.transient), n * Ts / 2) if options.transient is None else float(options.transient)
    if not 0 <= transient < n * Ts:
        raise LogError(
            f"{log.path}: --transient = {transient:g}: allowed is 0 <= T < {n * Ts:g} s (the replayed stretch)"
        )
    vehicles = int(settings.vehicles if options.vehicles is None else options.vehicles)
    if vehicles < 2:
        raise LogError(f"{log.path}: --vehicles = {vehicles}: allowed is at least 2 (a distribution to place it in)")
    X0, how = start_state(log, options.segment, cell)
    variants, notes = variants_of(study.cells()[options.cell], options.vary)
    return ReplayPlan(
        rows=(a, b),
        start=start,
        transient=transient,
        vehicles=vehicles,
        X0=np.asarray(X0, float),
        start_velocity=how,
        variants=tuple(variants),
        notes=tuple(notes),
    )


def replay(
    log: FlightLog,
    study: Study,
    options: ReplayOptions = ReplayOptions(),
    *,
    plan: ReplayPlan | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Replay:
    """Replay ``log`` against cell ``options.cell`` of ``study`` under each assumption variant
    (see module docstring); ``plan``: its inputs checked (:func:`plan_replay`, made here when
    None); ``progress(done, total)`` after each batch of vehicles (runs of all variants)."""
    p = plan_replay(log, study, options) if plan is None else plan
    k = len(p.variants)
    judged = tuple(
        _judge(log, study, options, p, v, progress=_offset_progress(progress, i, k * p.vehicles))
        for i, v in enumerate(p.variants)
    )
    own = next(j for j in judged if j.variant.own)
    return Replay(
        log=log.path,
        study=study.path,
        cell=options.cell,
        segment=options.segment,
        segments=len(log.segments),
        offset=float(options.offset),
        start=p.start,
        transient=p.transient,
        vehicles=p.vehicles,
        seed=int(study.settings.seed),
        X0=p.X0,
        start_velocity=p.start_velocity,
        diverged=own.diverged,
        comparison=own.comparison,
        variants=judged,
        notes=p.notes,
        vary=tuple(options.vary),
    )


def _quantiles(x: np.ndarray) -> dict[str, float]:
    return {f"p{q:g}": float(v) for q, v in zip(QUANTILES, np.percentile(x, QUANTILES), strict=True)}


def replay_json(r: Replay) -> dict[str, Any]:
    """The JSON document of a replay (``replay.json``): the top-level statistics and ``verdict``
    are the study's own variant's under the single-comparison rule (as a replay of one variant
    gives them); ``variants`` holds every variant with its corrected verdict ``typical``."""
    c, v = r.comparison, r.comparison.verdict
    return {
        "log": r.log,
        "study": r.study,
        "cell": r.cell,
        "segment": r.segment,
        "segments": r.segments,
        "offset_s": r.offset,
        "start_s": r.start,
        "transient_s": r.transient,
        "duration_s": float(c.t.size * (c.t[1] - c.t[0])),
        "vehicles": r.vehicles,
        "seed": r.seed,
        "X0": [float(x) for x in r.X0],
        "start_velocity": r.start_velocity,
        "diverged": r.diverged,
        "verdict": {
            "typical": v.typical,
            "rule": v.rule,
            "error_percentile": v.error_percentile,
            "switching_percentile": v.switching_percentile,
            "inside_fraction": v.inside_fraction,
            "typical_range": list(TYPICAL_RANGE),
            "min_inside": MIN_INSIDE,
        },
        "log_mean_error_m": c.mean_error,
        "log_switching_rate_per_s": c.switching_rate,
        "sim_mean_error_m": _quantiles(c.sim_mean_error),
        "sim_switching_rate_per_s": _quantiles(c.sim_switching_rate),
        "sim_inside_fraction": _quantiles(c.sim_inside),
        "switch_window_s": SWITCH_WINDOW,
        "correction": {
            "method": CORRECTION,
            "comparisons": len(r.variants),
            "typical_range": list(corrected_range(len(r.variants))),
            "uncorrected_range": list(TYPICAL_RANGE),
        },
        "vary": list(r.vary),
        "variants": [_variant_json(v) for v in r.variants],
        "coinciding": list(r.notes),
        "explanation": r.explanation(),
        "explanation_uncorrected": r.explanation(corrected=False),
    }


def _variant_json(v: VariantReplay) -> dict[str, Any]:
    """One variant of ``replay.json``: its settings, statistics and both verdicts."""
    c, u, w = v.comparison, v.comparison.verdict, v.corrected
    return {
        "velocity": v.variant.velocity,
        "lag": v.variant.lag,
        "tau_s": v.variant.tau,
        "disturbance": v.variant.disturbance,
        "own": v.variant.own,
        "diverged": v.diverged,
        "error_percentile": u.error_percentile,
        "switching_percentile": u.switching_percentile,
        "inside_fraction": u.inside_fraction,
        "typical": w.typical,
        "typical_uncorrected": u.typical,
        "typical_range": list(w.typical_range),
        "sim_mean_error_m": _quantiles(c.sim_mean_error),
        "sim_switching_rate_per_s": _quantiles(c.sim_switching_rate),
        "sim_inside_fraction": _quantiles(c.sim_inside),
    }


#: the columns of ``replay.csv``: one row per replayed sample
CSV_COLUMNS = ("t", "log_error", *(f"p{q:g}" for q in QUANTILES), "inside", "judged", "log_changes")


def replay_rows(r: Replay) -> Iterator[tuple[str, ...]]:
    """The rows of ``replay.csv`` (columns :data:`CSV_COLUMNS`): per sample, t [s], the logged
    error and the simulated error quantiles [m] (6 significant digits), whether it is inside the
    5-95 % band and judged (0/1), the log's fan-command changes."""
    c = r.comparison
    for j in range(c.t.size):
        vals = [f"{c.t[j]:.6g}", f"{c.log_error[j]:.6g}", *(f"{q:.6g}" for q in c.bands[:, j])]
        yield (*vals, str(int(c.inside[j])), str(int(c.judged[j])), str(int(c.log_changes[j])))


def replay_inputs(log: FlightLog, study: Study) -> dict[str, Path]:
    """The files a replay read (label: the path as given -> file), for ``meta.json``'s ``inputs``:
    the log, the study file and the files the study reads."""
    return {log.path: Path(log.path), study.path: Path(study.path), **input_files(study)}


def save_replay(run: RunFolder, r: Replay) -> list[Path]:
    """Write ``replay.json`` (:func:`replay_json`) and ``replay.csv`` (:func:`replay_rows`) into the
    open run folder ``run``; returns their paths."""
    return [run.write_json("replay.json", replay_json(r)), run.write_csv("replay.csv", CSV_COLUMNS, replay_rows(r))]
