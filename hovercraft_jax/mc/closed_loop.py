"""The closed loops of one batch of drawn vehicles with the streaming metrics: what each chunk of
the Monte Carlo engine (:mod:`~hovercraft_jax.mc.engine`) computes, traced once per compilation.

The state is laid out component-major: X (6, n), prev_pose (3, n), ... so each state component
is one contiguous vector (see results/benchmarks.md, "layout").  A scan over blocks of samples
(with a trace: its decimation blocks) runs a scan over each block's samples; the
last-exceedance grids are folded in once per block.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp

from ..core.control_law import is_built_in
from ..core.disturbances import sample_noise_words
from ..core.reference import wrap
from ..core.simulate import Scenario, SimState, StepOutput, initial_state, scenario_axes, step
from ..core.threefry import key_words
from .cell import VEHICLE_FIELDS, Cell
from .metrics import BAD_COMMANDS, gain_columns, init_metrics, last_exceed_update, update_metrics

__all__ = ["scenario_metrics", "replace_memory", "GRID_BLOCK"]

#: most samples per block of the last-exceedance grids (folded in once per block: the grid is
#: read and written once per block instead of once per sample; results do not depend on it);
#: the block is the largest divisor of the run's samples up to this
GRID_BLOCK = 25

#: vmap axes of the carried state and of the per-sample output in :func:`scenario_metrics`:
#: the vehicle axis last, so every component is one contiguous vector
_STATE_AXES = SimState(X=1, memory=0, prev_pose=1, pending=1, force=1, signs=1)
_OUT_AXES = StepOutput(
    t=None, X=1, p_ref=None, theta_r=None, theta_d=0, theta_err=0, Fs=0, Fp=0, sign_u1=0, sign_u2=0, cmd_ok=0
)


def replace_memory(state: SimState, memory: Any) -> SimState:
    """``state`` with the law's memory ``memory``."""
    return dataclasses.replace(state, memory=memory)


@dataclass(frozen=True)
class _BatchLoop:
    """What every sample of one batch's closed loop reads (:func:`_batch_loop`): ``vstep`` the
    step vmapped over the component-major state; ``noise_keys`` (n,) and their hash ``words``
    (both None: the unit noise is given); the metric ``thresholds`` [m] and
    ``angle_thresholds`` [rad], the ``transient`` [s], the ``cap`` [m] and ``Ts`` [s] in the
    run's precision ``dtype``; ``level`` (n,) [m] of ``first_exceed`` (None: not asked);
    ``trace_every``: the decimation of the error trace (0: none)."""

    vstep: Any
    noise_keys: Any
    words: Any
    thresholds: jax.Array
    angle_thresholds: jax.Array
    transient: jax.Array
    cap: jax.Array
    Ts: jax.Array
    level: Any
    trace_every: int
    dtype: Any


def _batch_loop(cell: Cell, noise_keys: Any, level: Any, trace_every: int) -> _BatchLoop:
    """The constants of a batch's loop (:class:`_BatchLoop`) for ``cell``."""
    dtype = jnp.result_type(float)
    axes = scenario_axes()
    # the unit noise comes in through the step's noise door: given (n, 6) per sample, or drawn
    # here for the whole batch from the keys' words, component first (6, n): the same bits
    # as the step's own draw, but one vectorised kernel; drawn one sample ahead and carried,
    # so it is stored once (XLA:CPU would otherwise copy the hash into every consumer kernel)
    vstep = jax.vmap(
        step, in_axes=(0, _STATE_AXES, None, axes, 0 if noise_keys is None else 1), out_axes=(_STATE_AXES, _OUT_AXES)
    )
    words = None if noise_keys is None else key_words(noise_keys)
    thr = jnp.asarray(cell.thresholds, dtype)
    athr = jnp.asarray(cell.angle_thresholds, dtype)
    transient = jnp.asarray(cell.transient, dtype)
    cap = jnp.asarray(cell.cap, dtype)
    Ts = jnp.asarray(cell.run.Ts, dtype)
    return _BatchLoop(
        vstep=vstep,
        noise_keys=noise_keys,
        words=words,
        thresholds=thr,
        angle_thresholds=athr,
        transient=transient,
        cap=cap,
        Ts=Ts,
        level=level,
        trace_every=trace_every,
        dtype=dtype,
    )


def _initial_carry(loop: _BatchLoop, cell: Cell, X0: jax.Array) -> tuple[Any, ...]:
    """The scan's carry at sample 0: the law's initial states of the vehicles ``X0`` (n, 6), empty
    metrics, ``first_exceed`` -1 (if asked), the unit noise of sample 0 (drawn noise only) and
    the count of a plugin's commands outside its declared set (a plugin only)."""
    n = X0.shape[0]
    controller = cell.run.controller
    states = jax.vmap(lambda x: initial_state(x, loop.dtype, controller), out_axes=_STATE_AXES)(X0)
    first0 = None if loop.level is None else jnp.full((n,), -1, jnp.int32)
    u0 = None if loop.words is None else sample_noise_words(*loop.words, 0, loop.dtype)
    bad0 = None if is_built_in(controller) else jnp.zeros((n,), jnp.int32)
    metrics = init_metrics(n, loop.thresholds.shape[0], loop.angle_thresholds.shape[0], loop.dtype)
    return (states, metrics, first0, u0, bad0)


def _keep_live(live: jax.Array, new: SimState, state: SimState) -> SimState:
    """``new`` where the vehicle is ``live`` (n,), ``state`` where it is not: a diverged vehicle is
    frozen.  (n,) broadcasts on the last axis of the component-major state; the law's memory has
    the vehicle axis first (its leaves may have shapes of their own)."""
    memory = jax.tree.map(
        lambda a, b: jnp.where(live.reshape(live.shape + (1,) * (a.ndim - 1)), a, b), new.memory, state.memory
    )
    rest = jax.tree.map(lambda a, b: jnp.where(live, a, b), replace_memory(new, ()), replace_memory(state, ()))
    return replace_memory(rest, memory)


def _sample(loop: _BatchLoop, sc: Scenario, carry: tuple[Any, ...], xs: Any) -> tuple[tuple[Any, ...], Any]:
    """One sample ``k`` of every vehicle (``xs = (k, unit noise or None)``): the step, the
    tracking error ``e`` [m] and heading error ``th`` [rad], the metrics' update but the
    threshold grids (:func:`_block` folds those in), ``first_exceed`` and the plugin's count;
    returns the new carry and ``(t, e, th, live, e or NaN where diverged if traced)``."""
    state, m, first, u_next, bad = carry
    k, u = xs
    dtype = loop.dtype
    if loop.words is not None:
        u, u_next = u_next, sample_noise_words(*loop.words, k + 1, dtype)
    new, out = loop.vstep(loop.noise_keys, state, k, sc, u)
    t = k.astype(dtype) * loop.Ts  # the same as out.t, unbatched
    e = jnp.sqrt(jnp.sum((out.X[:2] - out.p_ref[:, None]) ** 2, axis=0))
    if loop.level is not None:
        crossed = (first < 0) & ~m.diverged & (t >= loop.transient) & (e > loop.level)
        first = jnp.where(crossed, k.astype(jnp.int32), first)
    th = jnp.abs(wrap(out.X[2] - out.theta_d))
    # a change of the law's switch signals after the first sample (the paper's held signs
    # are never 0 after it, so this is its hysteresis flip count)
    flips = ((k > 0) & (new.signs != state.signs)).T
    if bad is not None:  # a plugin's commands outside its declared set, while the vehicle is live
        bad = bad + (~out.cmd_ok & ~m.diverged).astype(jnp.int32)
    m = update_metrics(  # the threshold grids per block, below
        m,
        t=t,
        e=e,
        th=th,
        state_ok=jnp.all(jnp.isfinite(new.X), axis=0),
        flips=flips,
        thresholds=None,
        angle_thresholds=None,
        transient=loop.transient,
        cap=loop.cap,
    )
    live = ~m.diverged  # live at this sample (not diverged before, nor now)
    state = _keep_live(live, new, state)
    rec = jnp.where(live, e, jnp.nan) if loop.trace_every else None
    return (state, m, first, u_next, bad), (t, e, th, live, rec)


def _block(loop: _BatchLoop, sc: Scenario, c: tuple[Any, ...], ks: jax.Array, us: Any) -> tuple[Any, Any]:
    """The samples ``ks`` (B,) (unit noise ``us`` (B, n, 6), or None), then the last-exceedance
    grids folded in once for the block; returns the carry and the block's trace (None: none)."""
    c, (t, E, TH, LIVE, rec) = jax.lax.scan(partial(_sample, loop, sc), c, (ks, us))
    m = dataclasses.replace(
        c[1],
        last_exceed=last_exceed_update(c[1].last_exceed, t, E, LIVE, loop.thresholds),
        last_exceed_theta=last_exceed_update(c[1].last_exceed_theta, t, TH, LIVE, loop.angle_thresholds),
    )
    return (c[0], m, c[2], c[3], c[4]), rec


def _all_blocks(
    loop: _BatchLoop, sc: Scenario, carry: tuple[Any, ...], noise: Any, n_samples: int
) -> tuple[tuple[Any, ...], Any]:
    """Every sample: an outer scan over blocks, an inner one over a block's samples; without a
    trace the block divides the run (no second copy of the loop body to compile), with one it is
    the trace's decimation and a shorter last block follows.  Returns the final carry and the
    trace (n, blocks) (None: none)."""
    trace_every = loop.trace_every
    B = int(trace_every) if trace_every else max(d for d in range(1, GRID_BLOCK + 1) if n_samples % d == 0)
    n_blocks, rest = divmod(n_samples, B)
    ks = jnp.arange(n_samples)

    def blocked(a: Any, lo: int, hi: int) -> Any:
        return None if a is None else a[lo:hi].reshape((-1, B) + a.shape[1:])

    def outer(c: Any, xs: Any) -> tuple[Any, Any]:
        c, rec = _block(loop, sc, c, *xs)
        return c, (rec[0] if trace_every else None)

    carry, trace = jax.lax.scan(outer, carry, (blocked(ks, 0, n_blocks * B), blocked(noise, 0, n_blocks * B)))
    if rest:
        carry, _ = _block(loop, sc, carry, ks[n_blocks * B :], None if noise is None else noise[n_blocks * B :])
    return carry, (trace.T if trace_every else None)


def _outputs(cell: Cell, sc: Scenario, X0: jax.Array, carry: tuple[Any, ...], trace: Any) -> dict[str, Any]:
    """The per-vehicle results of a finished batch (:func:`scenario_metrics`'s): the metrics, the
    start states, the drawn disturbance, vehicle, gains and fans, and the optional columns."""
    _, m, first, _, bad = carry
    veh, gains, dist = sc.vehicle, sc.gains, sc.disturbance
    out = {
        "ult": m.ult,
        "sum_e": m.sum_e,
        "sum_e2": m.sum_e2,
        "theta_max": m.theta_max,
        "last_exceed": m.last_exceed,
        "last_exceed_theta": m.last_exceed_theta,
        "switches": m.switches,
        "diverged": m.diverged,
        "t_diverged": m.t_diverged,
        "X0": X0,
        "disturbance": dist.value,
        "dist_freq": dist.freq,
        "dist_phase": dist.phase,
    }
    for name in VEHICLE_FIELDS:
        out[f"vehicle.{name}"] = getattr(veh, name)
    for column, name in gain_columns(cell.run.controller):
        out[column] = getattr(gains, name)
    if bad is not None:
        out[BAD_COMMANDS] = bad
    if sc.actuator is not None:
        out["fan.tau"], out["fan.gain_s"], out["fan.gain_p"] = sc.actuator.tau, sc.actuator.gain_s, sc.actuator.gain_p
    if trace is not None:
        out["trace"] = trace
    if first is not None:
        out["first_exceed"] = first
    return out


def scenario_metrics(
    cell: Cell,
    sc: Scenario,
    X0: jax.Array,
    noise_keys: Any,
    noise: Any,
    *,
    n_samples: int,
    trace_every: int = 0,
    level: Any = None,
) -> dict[str, Any]:
    """The closed loops of a batch of drawn vehicles (``sc`` batched, ``X0`` (n, 6)) with the
    streaming metrics: their noise from ``noise_keys`` (n,) or, where ``noise_keys`` is
    ``None``, the unit noise ``noise`` (n_samples, n, 6) given (no trace then).  ``level``
    (n,) [m], if given: also ``first_exceed``, the first sample index of the window at which
    a live vehicle's ||e|| exceeds its level (-1: none)."""
    loop = _batch_loop(cell, noise_keys, level, trace_every)
    carry = _initial_carry(loop, cell, X0)
    if trace_every and noise_keys is None:
        raise ValueError("trace_every: allowed is 0 with given noise")
    carry, trace = _all_blocks(loop, sc, carry, noise, n_samples)
    return _outputs(cell, sc, X0, carry, trace)
