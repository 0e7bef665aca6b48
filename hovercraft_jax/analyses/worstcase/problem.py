"""The fixed part of a worst-case search and its objective.

What is fixed (:func:`make_problem`): the cell's nominal reference, run settings and
noise amplitude, and one vehicle's draws from the cell's Monte Carlo (default vehicle
0: its plant, gains, fan errors, initial state and noise key, exactly as
:func:`hovercraft_jax.mc.draw_vehicles` draws them).  The disturbance is searched, and
the measurement noise too where the search gives it (unit noise as an input of the step).
The objective (:func:`evaluate`) is one vmapped batch of closed-loop runs, each carrying
only the streaming metrics of :func:`hovercraft_jax.mc.update_metrics` (the Monte Carlo's).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ...core.disturbances import Disturbance, disturbance_fn
from ...core.keys import stream, vehicle_key
from ...core.params import Gains, VehicleParams
from ...core.plant import Actuator
from ...core.reference import wrap
from ...core.simulate import (
    Scenario,
    broadcast_tree,
    initial_state,
    scenario_axes,
    simulate_batch,
    step,
)
from ...mc import Cell, draw_actuators, draw_vehicles, init_metrics, update_metrics
from .space import JointSpace, SearchSpace, decode_joint

__all__ = [
    "Problem",
    "Trace",
    "make_worstcase_problem",
    "evaluate_candidates",
    "smooth_objective",
    "worst_trace",
    "trace_of",
]


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Problem:
    """One cell and one vehicle's fixed draws (see module docstring).

    cell; X0 (6,); noise_key: raw key data of the vehicle's noise stream; vehicle,
    gains: its plant and gains; actuator: its fans (``None``: ideal); level (3,): the
    cell's disturbance level; noise (6,): noise amplitudes (zeros: noise-free).
    """

    cell: Cell
    X0: Any
    noise_key: Any
    vehicle: VehicleParams
    gains: Gains
    actuator: Actuator | None
    level: Any
    noise: Any


def make_worstcase_problem(cell: Cell, *, seed: int, cell_index: int, vehicle: int = 0, noise: bool = True) -> Problem:
    """The problem of vehicle ``vehicle`` of cell ``cell_index`` (its Monte Carlo draws);
    ``noise=False`` sets the measurement noise to zero."""
    dtype = jnp.result_type(float)
    key = vehicle_key(seed, cell_index, vehicle)
    veh, gains, _, X0 = draw_vehicles(key[None], cell)
    act = draw_actuators(key[None], cell)
    first = partial(jax.tree.map, lambda a: a[0])
    amp = jnp.asarray(cell.draws.noise, dtype)
    return Problem(
        cell=cell,
        X0=X0[0],
        noise_key=jax.random.key_data(stream(key, "noise")),
        vehicle=first(veh),
        gains=first(gains),
        actuator=None if act is None else first(act),
        level=jnp.asarray(cell.draws.dist_level, dtype),
        noise=amp if noise else jnp.zeros_like(amp),
    )


def _pinned(pb: Problem, dist: Disturbance) -> Disturbance:
    """The searched disturbances ``dist`` (batched) shifted by the cell's pinned
    ``disturbance.vector``, if it has one: the search explores the admissible set about it."""
    offset = pb.cell.draws.dist_offset
    if offset is None:
        return dist
    n = dist.level.shape[0]
    return dataclasses.replace(dist, offset=jnp.broadcast_to(jnp.asarray(offset, dist.level.dtype), (n, 3)))


def _scenario(pb: Problem, dist: Disturbance, n: int) -> Scenario:
    c = pb.cell
    dist = _pinned(pb, dist)
    return Scenario(
        vehicle=broadcast_tree(pb.vehicle, n),
        model=c.vehicle,
        gains=broadcast_tree(pb.gains, n),
        reference=c.reference,
        run=c.run,
        noise=pb.noise,
        disturbance=dist,
        actuator=None if pb.actuator is None else broadcast_tree(pb.actuator, n),
    )


@partial(jax.jit, static_argnames=("n_samples",))
def _evaluate(
    pb: Problem, dist: Disturbance, n_samples: int, noise: jax.Array | None = None
) -> tuple[jax.Array, jax.Array]:
    dtype = jnp.result_type(float)
    n = dist.level.shape[0]
    sc = _scenario(pb, dist, n)
    key = jax.random.wrap_key_data(pb.noise_key)
    if noise is None:  # the vehicle's own noise, drawn from its key
        vstep = jax.vmap(step, in_axes=(None, 0, None, scenario_axes()))
        xs: Any = jnp.arange(n_samples)
    else:  # the unit noise (n, n_samples, 6) as an input
        given = jax.vmap(step, in_axes=(None, 0, None, scenario_axes(), 0))
        vstep = lambda key, state, kk, sc: given(key, state, kk[0], sc, kk[1])  # noqa: E731
        xs = (jnp.arange(n_samples), jnp.swapaxes(noise, 0, 1))
    Ts = jnp.asarray(pb.cell.run.Ts, dtype)
    transient = jnp.asarray(pb.cell.transient, dtype)
    cap = jnp.asarray(pb.cell.cap, dtype)
    states = jax.vmap(lambda _: initial_state(pb.X0, dtype, pb.cell.run.controller))(jnp.arange(n))
    # only ult and diverged are read: no exceedance grids, no orientation error or switches
    no_thresholds = jnp.zeros((0,), dtype)
    no_th = jnp.zeros((n,), dtype)
    no_flips = jnp.zeros((n, 2), jnp.bool_)

    def body(carry: Any, xk: Any) -> tuple[Any, None]:
        state, m = carry
        new, out = vstep(key, state, xk, sc)
        k = xk if noise is None else xk[0]
        t = k.astype(dtype) * Ts
        e = jnp.sqrt(jnp.sum((out.X[:, :2] - out.p_ref) ** 2, axis=-1))
        m = update_metrics(
            m,
            t=t,
            e=e,
            th=no_th,
            state_ok=jnp.all(jnp.isfinite(new.X), axis=-1),
            flips=no_flips,
            thresholds=no_thresholds,
            angle_thresholds=no_thresholds,
            transient=transient,
            cap=cap,
        )
        keep = ~m.diverged  # a diverged run is frozen
        state = jax.tree.map(lambda a, b: jnp.where(keep.reshape(keep.shape + (1,) * (a.ndim - 1)), a, b), new, state)
        return (state, m), None

    init = (states, init_metrics(n, 0, 0, dtype))
    (_, m), _ = jax.lax.scan(body, init, xs)
    return jnp.where(m.diverged, cap, m.ult), m.diverged


def evaluate_candidates(pb: Problem, dist: Disturbance, noise: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """Ultimate error (max ||e|| over ``[transient, duration)``) [m] and divergence flag of
    each member of a batch of disturbances; a diverged run scores the cell's cap.
    ``noise``: the members' unit noise (P, samples, 6) (``None``: the vehicle's own, from its key)."""
    n = pb.cell.run.n_samples()
    if noise is not None:
        noise = jnp.asarray(noise, jnp.result_type(float))
        if noise.shape != (dist.level.shape[0], n, 6):
            raise ValueError(f"noise has shape {noise.shape}: allowed is (members, samples, 6)")
    ult, div = _evaluate(pb, dist, n, noise)
    return np.asarray(ult), np.asarray(div)


def smooth_objective(
    pb: Problem, dist: Disturbance, noise: jax.Array, width: Any, temperature: Any, n_samples: int
) -> jax.Array:
    """The surrogate objective of the gradient search (differentiable; not jitted here):
    per member of the batch the smooth maximum ``T log sum_k exp(||e_k|| / T)`` over the window
    samples ``t_k >= transient`` (``T = temperature`` [m]; it exceeds the max by at most
    ``T log(samples)``) of the loop smoothed with ``width`` (``step(width=...)``).
    noise: unit noise (P, n_samples, 6).  Returns (P,) [m]."""
    dtype = jnp.result_type(float)
    n = dist.level.shape[0]
    sc = _scenario(pb, dist, n)
    key = jax.random.wrap_key_data(pb.noise_key)
    vstep = jax.vmap(
        lambda kk, st, k, sc_, u: step(kk, st, k, sc_, u, width=width), in_axes=(None, 0, None, scenario_axes(), 0)
    )
    Ts = jnp.asarray(pb.cell.run.Ts, dtype)
    transient = jnp.asarray(pb.cell.transient, dtype)
    states = jax.vmap(lambda _: initial_state(pb.X0, dtype, pb.cell.run.controller))(jnp.arange(n))

    def body(carry: Any, xk: Any) -> tuple[Any, None]:
        state, lse = carry
        k, u = xk
        new, out = vstep(key, state, k, sc, u)
        e = jnp.sqrt(jnp.sum((out.X[:, :2] - out.p_ref) ** 2, axis=-1) + 1e-12)
        lse = jnp.where(k.astype(dtype) * Ts >= transient, jnp.logaddexp(lse, e / temperature), lse)
        return (new, lse), None

    init = (states, jnp.full((n,), -jnp.inf, dtype))
    (_, lse), _ = jax.lax.scan(body, init, (jnp.arange(n_samples), jnp.swapaxes(noise, 0, 1)))
    return temperature * lse


@dataclass(frozen=True)
class Trace:
    """Full run of one search vector at the sample times ``t`` (samples,) [s]: ``e`` =
    ||e(t)|| [m], ``delta`` (samples, 3) the disturbance [m/s², m/s², rad/s²], ``X``
    (samples, 6) the state, ``p_ref`` (samples, 2) [m], ``theta_err`` wrap(theta - theta_d) [rad]."""

    t: np.ndarray
    e: np.ndarray
    delta: np.ndarray
    X: np.ndarray
    p_ref: np.ndarray
    theta_err: np.ndarray


def worst_trace(pb: Problem, space: SearchSpace | JointSpace, z: Any) -> Trace:
    """The full run of search vector ``z`` (D,) (see :class:`Trace`); with a
    :class:`JointSpace` that searches the noise, the run takes z's noise."""
    dtype = jnp.result_type(float)
    zb = jnp.asarray(np.asarray(z)[None], dtype)
    if isinstance(space, JointSpace):
        dist, noise = decode_joint(space, zb, pb.level, pb.cell.run.n_samples(), pb.cell.run.Ts)
    else:
        dist, noise = space.decode(zb, pb.level), None
    return trace_of(pb, dist, None if noise is None else noise[0])


def trace_of(pb: Problem, dist: Disturbance, noise: Any = None) -> Trace:
    """The full run (:func:`hovercraft_jax.core.simulate.simulate_batch`) of the disturbance
    ``dist`` (batched, one member) with the unit noise ``noise`` (samples, 6) (``None``: the
    vehicle's own, from its key): the replay of a stored realisation."""
    dtype = jnp.result_type(float)
    sc = _scenario(pb, dist, 1)
    key = jax.random.wrap_key_data(pb.noise_key)
    given = None if noise is None else jnp.asarray(noise, dtype)[None]
    rec = simulate_batch(key[None], jnp.asarray(pb.X0, dtype)[None], sc, noise=given)
    t = np.asarray(rec.t[0])
    one = jax.tree.map(lambda a: a[0], _pinned(pb, dist))
    ks = jnp.arange(t.shape[0])
    delta = np.asarray(jax.vmap(lambda tt, kk: disturbance_fn(one, tt, kk)(tt))(jnp.asarray(t, dtype), ks))
    X = np.asarray(rec.X[0])
    pr = np.asarray(rec.p_ref[0])
    th = np.asarray(wrap(rec.X[0, :, 2] - rec.theta_d[0]))
    return Trace(t=t, e=np.hypot(X[:, 0] - pr[:, 0], X[:, 1] - pr[:, 1]), delta=delta, X=X, p_ref=pr, theta_err=th)
