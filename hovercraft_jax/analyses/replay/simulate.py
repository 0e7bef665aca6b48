"""Replay's simulation: a study cell started at a log's first state, its vehicles' errors and
fan commands.

The cell is the study's (:func:`~hovercraft_jax.study.build.build_cell`) with the reference read
from the replayed row on (:class:`~hovercraft_jax.core.reference.Shifted`).  Vehicle ``i`` keeps
its Monte Carlo draws (plant and gain spreads, disturbance, noise key from
``vehicle_key(seed, cell, i)`` through :func:`~hovercraft_jax.mc.cell_scenario`); only its start
state, drawn there from the study's ``[init]`` spread, is replaced by the logged one.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ...core.disturbances import noise_sequence
from ...core.keys import vehicle_key
from ...core.reference import Shifted, flat_reference
from ...core.simulate import simulate_batch
from ...mc import Cell, cell_scenario
from ...study.build import build_cell
from ...study.flightlog import PERIOD_TOLERANCE, FlightLog, LogError, commands_of_forces
from ...study.parse import Study
from ...study.schema import StudyError
from .variants import ModelVariant, variant_config

__all__ = [
    "START_FIT_ROWS",
    "replay_cell",
    "start_state",
    "check_period",
    "SimulatedRuns",
    "simulate_runs",
    "replay_draws",
    "command_changes",
]

#: rows of the log's start through which a quadratic is fitted (least squares) for the start
#: velocities: 9 rows = 0.36 s at Ts = 0.04 s (fewer if the segment is shorter)
START_FIT_ROWS = 9


def replay_cell(study: Study, cell: int, *, start: float, variant: ModelVariant | None = None) -> Cell:
    """Cell ``cell`` of ``study`` (under the assumptions of ``variant``, :func:`.variants.variant_config`;
    None: the cell's own) with its reference read ``start`` [s] later (``t = 0`` of the replay is
    the reference's ``start``).  A bad index raises :class:`StudyError`."""
    cells = study.cells()
    if not 0 <= cell < len(cells):
        raise StudyError(f"{study.path}: --cell = {cell}: allowed is 0 to {len(cells) - 1} (the study's cells)")
    cfg = cells[cell] if variant is None else variant_config(cells[cell], variant)
    c = build_cell(cfg, study.settings)
    return dataclasses.replace(c, reference=Shifted(base=c.reference, offset=float(start)))


def start_state(log: FlightLog, segment: int, cell: Cell) -> tuple[np.ndarray, str]:
    """The logged start state ``X0 = (x, y, theta, vx, vy, omega)`` of ``segment`` and how its
    velocities were found.

    Pose: the segment's first row.  Velocities: the slope at the first row of a least-squares
    quadratic in time through the segment's first :data:`START_FIT_ROWS` rows (``"fit"``); a
    segment of fewer than 3 rows has none, and takes the reference's ``p_r'`` and
    ``theta_r'`` at its start (``"reference"``, as the Monte Carlo starts its vehicles)."""
    a, b = log.segments[segment]
    pose = log.pose[a]
    rows = min(START_FIT_ROWS, b - a)
    if rows >= 3:
        tt = log.t[a : a + rows] - log.t[a]
        coef = np.polyfit(tt, log.pose[a : a + rows], 2)  # (3, 3): t^2, t, 1 for x, y, theta
        return np.concatenate([pose, coef[1]]), "fit"
    dp, dtheta = _start_velocity(cell.reference, cell.vehicle, cell.run.family)
    vel = np.concatenate([np.asarray(dp, float), [float(dtheta)]])
    return np.concatenate([pose, vel]), "reference"


@jax.jit
def _start_velocity(reference: Any, model: Any, family: Any) -> tuple[jax.Array, jax.Array]:
    """``p_r'(0)`` [m/s] and ``theta_r'(0)`` [rad/s] of the flat reference (8)-(9)."""
    ref = flat_reference(reference, jnp.zeros((), jnp.result_type(float)), model, family)
    return ref.dp, ref.dtheta_r


def check_period(log: FlightLog, cell: Cell, study: Study) -> None:
    """Refuse a log whose period is not the study's ``run.Ts`` (within the log's own
    tolerance of a regular step, :data:`~hovercraft_jax.study.flightlog.PERIOD_TOLERANCE`)."""
    Ts = float(cell.run.Ts)
    if abs(log.Ts / Ts - 1) > PERIOD_TOLERANCE:
        raise LogError(
            f"{log.path}: row 2: period {log.Ts:g} s: allowed is the study's run.Ts = {Ts:g} s "
            f"(within {PERIOD_TOLERANCE:.0%}; {study.path})"
        )


@partial(jax.jit, static_argnames=("n_samples",))
def replay_draws(cell: Cell, seed: Any, cell_index: Any, idx: jax.Array, *, n_samples: int) -> Any:
    """The Scenario and noise keys of vehicles ``idx`` (their Monte Carlo draws; the drawn
    start, from the init spread, is not used), their unit measurement noise (N, n, 6) (the
    key's own sequence, :func:`~hovercraft_jax.core.disturbances.noise_sequence`) and its
    x, y part nu (N, n, 2) [m]: what :func:`~hovercraft_jax.core.simulate.step` adds."""
    dtype = jnp.result_type(float)
    keys = jax.vmap(lambda i: vehicle_key(seed, cell_index, i))(idx)
    sc, _, noise_keys = cell_scenario(keys, cell)
    unit = jax.vmap(lambda key: noise_sequence(key, n_samples, dtype))(noise_keys)
    return sc, noise_keys, unit, jnp.asarray(sc.noise, dtype)[None, None, :2] * unit[..., :2]


def _chunk(cell: Cell, seed: int, cell_index: int, idx: jax.Array, X0: np.ndarray, *, n_samples: int) -> Any:
    """Measured position error (N, n) [m] and fan forces (N, n) [N] of vehicles ``idx``.  The
    noise is drawn once and given to the closed loop (bit for bit the key's own draw), so the
    camera's view below is the measurement the controller used.  The draws and the closed loop
    are two compiled functions (one fused program compiles about twice as long)."""
    sc, noise_keys, unit, nu = replay_draws(cell, seed, cell_index, idx, n_samples=n_samples)
    X0s = jnp.broadcast_to(jnp.asarray(X0, jnp.result_type(float)), (idx.shape[0], 6))
    out = simulate_batch(noise_keys, X0s, sc, n_samples=n_samples, noise=unit)
    # the error the camera saw: measured position X-hat = X + nu against p_r, as a log's is
    d = np.asarray(out.X[..., :2], float) + np.asarray(nu, float) - np.asarray(out.p_ref, float)
    return np.hypot(d[..., 0], d[..., 1]), np.asarray(out.Fs), np.asarray(out.Fp)


@dataclasses.dataclass(frozen=True)
class SimulatedRuns:
    """The replayed vehicles: ``error`` (N, n) measured ||e|| [m] per sample (a diverged
    vehicle's is ``cap`` from its divergence on); ``changes`` (N, n) fan-command changes at
    each sample (both fans; 0 at sample 0 and after a divergence); ``diverged`` (N,) bool."""

    error: np.ndarray
    changes: np.ndarray
    diverged: np.ndarray


def command_changes(commands: np.ndarray) -> np.ndarray:
    """Fan-command changes at each row of ``commands`` (..., n, 2) in {-1, 0, 1}: how many of
    the two fans' commands differ from the previous row's (0, 1 or 2; 0 at row 0)."""
    c = np.asarray(commands)
    d = np.sum(c[..., 1:, :] != c[..., :-1, :], axis=-1)
    return np.concatenate([np.zeros(d.shape[:-1] + (1,), d.dtype), d], axis=-1).astype(np.int16)


def simulate_runs(
    cell: Cell,
    X0: np.ndarray,
    *,
    seed: int,
    cell_index: int,
    vehicles: int,
    n_samples: int,
    chunk: int,
    cap: float,
    progress: Callable[[int, int], None] | None = None,
) -> SimulatedRuns:
    """Simulate vehicles ``0 .. vehicles-1`` of the cell from ``X0`` for ``n_samples`` samples,
    ``chunk`` at a time (the last chunk padded, so one compilation); ``progress(done, total)``
    before the first chunk (``done = 0``) and after each (vehicles)."""
    chunk = max(2, min(int(chunk), int(vehicles)))  # a batch of one compiles differently
    errs, changes = [], []
    if progress is not None:
        progress(0, vehicles)
    for lo in range(0, vehicles, chunk):
        idx = jnp.arange(lo, lo + chunk, dtype=jnp.int32)
        e, Fs, Fp = _chunk(cell, seed, cell_index, idx, X0, n_samples=n_samples)
        errs.append(e)
        changes.append(command_changes(commands_of_forces(np.nan_to_num(Fs), np.nan_to_num(Fp))))
        if progress is not None:
            progress(min(lo + chunk, vehicles), vehicles)
    e = np.concatenate(errs)[:vehicles].astype(float)
    ch = np.concatenate(changes)[:vehicles]
    dead = np.logical_or.accumulate(~np.isfinite(e) | (e > cap), axis=1)
    return SimulatedRuns(error=np.where(dead, cap, e), changes=np.where(dead, 0, ch), diverged=dead[:, -1])
