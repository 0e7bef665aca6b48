"""Monte Carlo engine: chunked, sharded runs of a cell's vehicles with streaming metrics.

Vehicle ``i`` of cell ``c`` draws everything random from ``vehicle_key(seed, c, i)``
(:mod:`hovercraft_jax.mc.draws`), so its result is the same whatever the chunk or
device it runs on.  The scan carries only O(1) summaries per vehicle
(:class:`~hovercraft_jax.mc.metrics.Metrics`); nothing grows with the horizon except
the optional decimated error trace.
"""

from __future__ import annotations

import dataclasses
import math
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.experimental import multihost_utils
from jax.sharding import NamedSharding
from jax.sharding import PartitionSpec as P

from ..core.control_law import is_built_in
from ..core.disturbances import sample_noise_words
from ..core.keys import stream, vehicle_key
from ..core.reference import wrap
from ..core.simulate import Scenario, SimState, StepOutput, initial_state, scenario_axes, simulate_batch, step
from ..core.threefry import key_words
from .draws import (
    VEHICLE_FIELDS,
    Cell,
    cell_scenario,
    uniforms_scenario,
    vehicle_uniforms,
    with_trajectory,
)
from .inputs import NOISE_COLUMN, VehicleInputs, mixed_uniforms
from .metrics import BAD_COMMANDS, Metrics, gain_columns, init_metrics, last_exceed_update, update_metrics

__all__ = [
    "run_chunk",
    "run_cell",
    "run_inputs",
    "run_mixed",
    "run_candidates",
    "compile_chunk",
    "vehicle_mesh",
    "VEHICLE_AXIS",
    "trace_count",
    "with_trajectory",
    "simulate_vehicles",
]

_TRACES = {"run_chunk": 0}

#: most samples per block of the last-exceedance grids (folded in once per block: the grid is
#: read and written once per block instead of once per sample; results do not depend on it);
#: the block is the largest divisor of the run's samples up to this
GRID_BLOCK = 25

#: vmap axes of the carried state and of the per-sample output in :func:`run_chunk`:
#: the vehicle axis last, so every component is one contiguous vector
_STATE_AXES = SimState(X=1, memory=0, prev_pose=1, pending=1, force=1, signs=1)
_OUT_AXES = StepOutput(
    t=None, X=1, p_ref=None, theta_r=None, theta_d=0, theta_err=0, Fs=0, Fp=0, sign_u1=0, sign_u2=0, cmd_ok=0
)


def replace_memory(state: SimState, memory: Any) -> SimState:
    """``state`` with the law's memory ``memory``."""
    return dataclasses.replace(state, memory=memory)


def trace_count() -> int:
    """How many times the chunk function has been traced (= compiled) in this process."""
    return _TRACES["run_chunk"]


@partial(jax.jit, static_argnames=("n_samples", "trace_every"))
def run_chunk(
    cell: Cell, seed: Any, cell_index: Any, idx: jax.Array, *, n_samples: int, trace_every: int = 0
) -> dict[str, Any]:
    """Run the vehicles with indices ``idx`` of cell ``cell_index``; return per-vehicle
    metrics, draws and (if ``trace_every`` > 0) ||e|| every ``trace_every`` samples.
    ``cell.reference`` must be a pytree here (:func:`with_trajectory`; :func:`run_cell` applies it)."""
    return _chunk(cell, seed, cell_index, idx, n_samples=n_samples, trace_every=trace_every)


def _chunk(
    cell: Cell, seed: Any, cell_index: Any, idx: jax.Array, *, n_samples: int, trace_every: int = 0
) -> dict[str, Any]:
    """The body of :func:`run_chunk` (traced once per compilation, on one device or,
    under ``shard_map``, on each device's slice of ``idx``)."""
    _TRACES["run_chunk"] += 1
    keys = jax.vmap(lambda i: vehicle_key(seed, cell_index, i))(idx)
    sc, X0, noise_keys = cell_scenario(keys, cell)
    return _scenario_metrics(cell, sc, X0, noise_keys, None, n_samples=n_samples, trace_every=trace_every)


def _scenario_metrics(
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
    dtype = jnp.result_type(float)
    veh, gains, dist = sc.vehicle, sc.gains, sc.disturbance
    axes = scenario_axes()
    # component-major layout: X (6, n), prev_pose (3, n), ... so each state component
    # is a contiguous vector (see results/benchmarks.md, "layout")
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
    n = X0.shape[0]
    transient = jnp.asarray(cell.transient, dtype)
    cap = jnp.asarray(cell.cap, dtype)

    Ts = jnp.asarray(cell.run.Ts, dtype)

    def body(carry: tuple[SimState, Metrics, Any, Any, Any], xs: Any) -> tuple[tuple[Any, ...], Any]:
        state, m, first, u_next, bad = carry
        k, u = xs
        if words is not None:
            u, u_next = u_next, sample_noise_words(*words, k + 1, dtype)
        new, out = vstep(noise_keys, state, k, sc, u)
        t = k.astype(dtype) * Ts  # the same as out.t, unbatched
        e = jnp.sqrt(jnp.sum((out.X[:2] - out.p_ref[:, None]) ** 2, axis=0))
        if level is not None:
            crossed = (first < 0) & ~m.diverged & (t >= transient) & (e > level)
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
            transient=transient,
            cap=cap,
        )
        live = ~m.diverged  # live at this sample (not diverged before, nor now); a diverged vehicle is frozen
        # (n,) broadcasts on the last axis of the component-major state; the law's memory has the
        # vehicle axis first (its leaves may have shapes of their own)
        memory = jax.tree.map(
            lambda a, b: jnp.where(live.reshape(live.shape + (1,) * (a.ndim - 1)), a, b), new.memory, state.memory
        )
        rest = jax.tree.map(lambda a, b: jnp.where(live, a, b), replace_memory(new, ()), replace_memory(state, ()))
        state = replace_memory(rest, memory)
        rec = jnp.where(live, e, jnp.nan) if trace_every else None
        return (state, m, first, u_next, bad), (t, e, th, live, rec)

    def run_block(c: Any, ks: jax.Array, us: Any) -> tuple[Any, Any]:
        """The samples ``ks`` (B,), then the last-exceedance grids folded in once for the block."""
        c, (t, E, TH, LIVE, rec) = jax.lax.scan(body, c, (ks, us))
        m = dataclasses.replace(
            c[1],
            last_exceed=last_exceed_update(c[1].last_exceed, t, E, LIVE, thr),
            last_exceed_theta=last_exceed_update(c[1].last_exceed_theta, t, TH, LIVE, athr),
        )
        return (c[0], m, c[2], c[3], c[4]), rec

    controller = cell.run.controller
    states = jax.vmap(lambda x: initial_state(x, dtype, controller), out_axes=_STATE_AXES)(X0)
    first0 = None if level is None else jnp.full((n,), -1, jnp.int32)
    u0 = None if words is None else sample_noise_words(*words, 0, dtype)
    bad0 = None if is_built_in(controller) else jnp.zeros((n,), jnp.int32)
    carry = (states, init_metrics(n, thr.shape[0], athr.shape[0], dtype), first0, u0, bad0)
    if trace_every and noise_keys is None:
        raise ValueError("trace_every: allowed is 0 with given noise")
    # outer scan over blocks (with a trace: its decimation blocks), inner over a block's samples
    # without a trace the block divides the run (no second copy of the loop body to compile)
    B = int(trace_every) if trace_every else max(d for d in range(1, GRID_BLOCK + 1) if n_samples % d == 0)
    n_blocks, rest = divmod(n_samples, B)
    ks = jnp.arange(n_samples)

    def blocked(a: Any, lo: int, hi: int) -> Any:
        return None if a is None else a[lo:hi].reshape((-1, B) + a.shape[1:])

    def outer(c: Any, xs: Any) -> tuple[Any, Any]:
        c, rec = run_block(c, *xs)
        return c, (rec[0] if trace_every else None)

    carry, trace = jax.lax.scan(outer, carry, (blocked(ks, 0, n_blocks * B), blocked(noise, 0, n_blocks * B)))
    if rest:
        carry, _ = run_block(carry, ks[n_blocks * B :], None if noise is None else noise[n_blocks * B :])
    trace = trace.T if trace_every else None
    _, m, first, _, bad = carry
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
    for column, name in gain_columns(controller):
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


VEHICLE_AXIS = "vehicles"


def vehicle_mesh(devices: Any = None) -> jax.sharding.Mesh:
    """1-D mesh over ``devices`` (default: every device of every process, ``jax.devices()``)
    whose single axis :data:`VEHICLE_AXIS` splits the vehicles of a chunk."""
    devs = list(jax.devices() if devices is None else devices)
    return jax.sharding.Mesh(np.asarray(devs), (VEHICLE_AXIS,))


@partial(jax.jit, static_argnames=("n_samples", "trace_every", "mesh"))
def _run_chunk_sharded(
    cell: Cell, seed: Any, cell_index: Any, idx: jax.Array, *, n_samples: int, trace_every: int, mesh: jax.sharding.Mesh
) -> dict[str, Any]:
    """:func:`run_chunk` with the vehicle axis split over ``mesh``: each device runs the
    same program on its own contiguous slice of ``idx`` (``shard_map``: no communication,
    and every vehicle's numbers are those of a one-device run)."""
    body = partial(_chunk, n_samples=n_samples, trace_every=trace_every)
    return jax.shard_map(
        body, mesh=mesh, in_specs=(P(), P(), P(), P(VEHICLE_AXIS)), out_specs=P(VEHICLE_AXIS), check_vma=False
    )(cell, seed, cell_index, idx)


def _fetch(tree: Any) -> Any:
    """Host copy of a chunk's results (gathered from every process when the mesh spans
    several, as after ``jax.distributed.initialize``)."""
    leaves = jax.tree.leaves(tree)
    if all(getattr(a, "is_fully_addressable", True) for a in leaves):
        return jax.device_get(tree)
    return multihost_utils.process_allgather(tree, tiled=True)


def _chunk_launcher(
    cell: Cell, *, seed: Any, cell_index: Any, chunk: int, trace_every: int, devices: Any, start: int = 0
) -> tuple[int, Any, Any]:
    """(rounded chunk, ``launch(c)`` that queues chunk ``c`` (vehicles ``start + c chunk ..``),
    ``lower()`` of the chunk function) for the devices of :func:`run_cell`."""
    cell = with_trajectory(cell)
    n_samples = cell.run.n_samples()
    devs = list(jax.devices() if devices is None else devices)
    nd = len(devs)
    chunk = -(-max(1, int(chunk)) // nd) * nd
    if nd > 1:
        mesh = vehicle_mesh(devs)
        sharding = NamedSharding(mesh, P(VEHICLE_AXIS))

        def args(c: int) -> tuple[Any, ...]:
            host = np.arange(start + c * chunk, start + (c + 1) * chunk, dtype=np.int32)
            return (cell, seed, cell_index, jax.make_array_from_callback(host.shape, sharding, lambda i: host[i]))

        fn = partial(_run_chunk_sharded, n_samples=n_samples, trace_every=trace_every, mesh=mesh)
        lower = partial(_run_chunk_sharded.lower, n_samples=n_samples, trace_every=trace_every, mesh=mesh)
    else:

        def args(c: int) -> tuple[Any, ...]:
            return (
                cell,
                seed,
                cell_index,
                jax.device_put(jnp.arange(start + c * chunk, start + (c + 1) * chunk, dtype=jnp.int32), devs[0]),
            )

        fn = partial(run_chunk, n_samples=n_samples, trace_every=trace_every)
        lower = partial(run_chunk.lower, n_samples=n_samples, trace_every=trace_every)
    return chunk, (lambda c: fn(*args(c))), (lambda: lower(*args(0)))


def compile_chunk(
    cell: Cell, *, seed: int, cell_index: int, vehicles: int, chunk: int, trace_every: int = 0, devices: Any = None
) -> Any:
    """Lower and compile (ahead of time) the chunk function :func:`run_cell` would use
    with these arguments; returns the compiled object (for timing the compilation)."""
    chunk = max(1, min(int(chunk), int(vehicles)))
    _, _, lower = _chunk_launcher(
        cell, seed=seed, cell_index=cell_index, chunk=chunk, trace_every=trace_every, devices=devices
    )
    return lower().compile()


def run_cell(
    cell: Cell,
    *,
    seed: int,
    cell_index: int,
    vehicles: int,
    chunk: int,
    trace_every: int = 0,
    stop: Any = None,
    devices: Any = None,
    on_chunk: Any = None,
    start: int = 0,
) -> dict[str, np.ndarray] | None:
    """Run vehicles ``start .. start + vehicles - 1`` of one cell in chunks of ``chunk`` (the
    last one padded, so every chunk has the same shape and nothing is re-traced).  Returns
    NumPy arrays with a leading vehicle axis, or ``None`` if ``stop()`` became true between
    chunks.  Vehicle ``i`` gets the same results whatever ``start`` and ``chunk`` are (so a
    cell can be extended in rounds: ``start = 0, n1, n2, ...``).

    ``devices``: the devices a chunk is split over (default ``jax.devices()``: every
    local device, and every process's after ``jax.distributed.initialize``); with more
    than one, ``chunk`` is rounded up to a multiple of their number.  A vehicle's
    results do not depend on the chunk size or the device count (bit for bit).
    Chunks are dispatched asynchronously: chunk ``c + 1`` is queued before chunk ``c``
    is copied to the host.

    ``on_chunk(done, total, size)``, if given, is called with ``done = 0`` once chunk 0 is
    queued (the chunk function is compiled by then) and after each chunk reaches the host
    (``done`` chunks of ``total``, ``size`` vehicles per chunk); it changes no number."""
    # at least 2 vehicles per device: XLA compiles a batch of one differently (the
    # degenerate axis changes fusion and multiply-add contraction, so the last bits
    # would differ from the same vehicle in a larger batch)
    n_dev = len(devices) if devices is not None else jax.device_count()
    chunk = max(2 * n_dev, min(int(chunk), int(vehicles)))
    if int(start) < 0:
        raise ValueError(f"start: got {start!r}; allowed is a vehicle index >= 0")
    chunk, launch, _ = _chunk_launcher(
        cell, seed=seed, cell_index=cell_index, chunk=chunk, trace_every=trace_every, devices=devices, start=int(start)
    )
    out = _stream(launch, math.ceil(vehicles / chunk), chunk, int(vehicles), on_chunk=on_chunk, stop=stop)
    if out is not None and BAD_COMMANDS in out and not out[BAD_COMMANDS].any():
        # a plugin whose commands all stayed in its declared set stores what a built-in law stores
        del out[BAD_COMMANDS]
    return out


def _stream(
    launch: Any, n_chunks: int, chunk: int, total: int, *, on_chunk: Any = None, stop: Any = None
) -> dict[str, np.ndarray] | None:
    """Run chunks ``0 .. n_chunks - 1`` (``launch(c)`` queues chunk ``c`` of ``chunk`` rows) with
    chunk ``c + 1`` queued before chunk ``c`` is copied to the host; the first ``total`` rows of
    their results as NumPy arrays (``None``: ``stop()`` became true between chunks).
    ``on_chunk(done, n_chunks, chunk)`` as in :func:`run_cell`."""
    parts: list[dict[str, Any]] = []
    pending = None
    for c in range(n_chunks):
        res = launch(c)
        if on_chunk is not None and c == 0:
            on_chunk(0, n_chunks, chunk)
        if pending is not None:  # fetch the previous chunk while this one runs
            parts.append(_fetch(pending))
            if on_chunk is not None:
                on_chunk(len(parts), n_chunks, chunk)
        pending = res
        if stop is not None and stop():
            return None
    parts.append(_fetch(pending))
    if on_chunk is not None:
        on_chunk(len(parts), n_chunks, chunk)
    return {k: np.concatenate([np.asarray(p[k]) for p in parts])[:total] for k in parts[0]}


def _inputs_body(cell: Cell, rows: tuple[VehicleInputs, Any], *, n_samples: int) -> dict[str, Any]:
    """The closed loops of the vehicles ``rows = (inputs, level)`` (:func:`run_inputs`)."""
    inputs, level = rows
    dtype = jnp.result_type(float)
    sc, X0 = uniforms_scenario(inputs.uniforms, cell)
    noise = jnp.swapaxes(jnp.asarray(inputs.noise, dtype), 0, 1)
    lv = None if level is None else jnp.asarray(level, dtype)
    return _scenario_metrics(cell, sc, X0, None, noise, n_samples=n_samples, level=lv)


def _mixed_body(cell: Cell, seed: Any, cell_index: Any, rows: tuple[Any, Any, Any], *, n_samples: int) -> Any:
    """The closed loops of the mixed vehicles ``rows = (a, b, from_b)`` (:func:`run_mixed`): the
    uniforms of both keys derived on the device and picked per column, and the noise drawn in
    the loop from the picked key (no noise array: the sweep's own path)."""
    a, b, from_b = rows
    dtype = jnp.result_type(float)
    ka = jax.vmap(lambda i: vehicle_key(seed, cell_index, i))(a)
    kb = jax.vmap(lambda i: vehicle_key(seed, cell_index, i))(b)
    ua = jax.vmap(lambda k: vehicle_uniforms(k, dtype))(ka)
    ub = jax.vmap(lambda k: vehicle_uniforms(k, dtype))(kb)
    sc, X0 = uniforms_scenario(jax.vmap(mixed_uniforms)(ua, ub, from_b), cell)
    na = jax.random.key_data(jax.vmap(lambda k: stream(k, "noise"))(ka))
    nb = jax.random.key_data(jax.vmap(lambda k: stream(k, "noise"))(kb))
    noise_keys = jax.random.wrap_key_data(jnp.where(from_b[:, NOISE_COLUMN, None], nb, na))
    return _scenario_metrics(cell, sc, X0, noise_keys, None, n_samples=n_samples)


#: the per-row bodies :func:`_run_rows` runs, by name (a static argument: one compilation each)
_ROW_BODIES = {"inputs": _inputs_body, "mixed": _mixed_body}


@partial(jax.jit, static_argnames=("body", "n_samples", "mesh"))
def _run_rows(shared: tuple[Any, ...], rows: Any, *, body: str, n_samples: int, mesh: Any) -> dict[str, Any]:
    """``_ROW_BODIES[body](*shared, rows)`` on one chunk of rows (every leaf of ``rows`` has the
    leading row axis), the rows split over ``mesh`` when given (``shard_map``, as
    :func:`_run_chunk_sharded`: no communication, each row's numbers those of one device)."""
    fn = partial(_ROW_BODIES[body], n_samples=n_samples)
    if mesh is None:
        return fn(*shared, rows)
    return jax.shard_map(
        lambda sh, r: fn(*sh, r), mesh=mesh, in_specs=(P(), P(VEHICLE_AXIS)), out_specs=P(VEHICLE_AXIS), check_vma=False
    )(shared, rows)


def _stream_rows(
    body: str, shared: tuple[Any, ...], rows: Any, *, n_samples: int, chunk: int, devices: Any, on_chunk: Any, stop: Any
) -> dict[str, np.ndarray] | None:
    """Stream the host rows ``rows`` (NumPy leaves, leading row axis) through ``body`` in chunks
    of ``chunk`` rows (at least 2 per device, a multiple of the device count; the last chunk
    padded with copies of the last row, so one compiled shape serves every chunk)."""
    rows = jax.tree.map(np.asarray, rows)
    total = int(jax.tree.leaves(rows)[0].shape[0])
    devs = list(jax.devices() if devices is None else devices)
    nd = len(devs)
    chunk = -(-max(2 * nd, min(int(chunk), total)) // nd) * nd
    n_chunks = math.ceil(total / chunk)
    pad = n_chunks * chunk - total
    rows = jax.tree.map(lambda a: np.concatenate([a, np.repeat(a[-1:], pad, axis=0)]) if pad else a, rows)
    mesh = vehicle_mesh(devs) if nd > 1 else None

    def put(a: np.ndarray) -> jax.Array:
        if mesh is None:
            return jax.device_put(a, devs[0])
        return jax.make_array_from_callback(a.shape, NamedSharding(mesh, P(VEHICLE_AXIS)), lambda i: a[i])

    def launch(c: int) -> Any:
        part = jax.tree.map(lambda a: put(a[c * chunk : (c + 1) * chunk]), rows)
        return _run_rows(shared, part, body=body, n_samples=n_samples, mesh=mesh)

    return _stream(launch, n_chunks, chunk, total, on_chunk=on_chunk, stop=stop)


def run_inputs(
    cell: Cell,
    inputs: VehicleInputs,
    *,
    n_samples: int,
    level: Any = None,
    chunk: int | None = None,
    devices: Any = None,
    on_chunk: Any = None,
) -> dict[str, Any]:
    """The closed loops of vehicles given by their random inputs (a batched
    :class:`~hovercraft_jax.mc.inputs.VehicleInputs`, leading axis vehicle: uniforms and
    unit noise (n, n_samples, 6)) with the Monte Carlo's metrics; the inputs a vehicle
    key draws (:func:`~hovercraft_jax.mc.inputs.key_inputs`: its draws' uniforms and the unit
    noise of its ``noise`` stream) give that vehicle's :func:`run_chunk` numbers bit for bit.
    ``level`` (n,) [m]: also ``first_exceed``, the first sample index of the metric window
    with ||e|| above it (-1: none).

    ``chunk = None``: one batch, traceable (callable inside ``jax.jit``; ``cell.reference`` a
    pytree there, :func:`with_trajectory`), JAX arrays out.  ``chunk`` given: host inputs in
    chunks of ``chunk`` vehicles split over ``devices`` (default ``jax.devices()``) and streamed
    as :func:`run_cell` does (``on_chunk`` likewise), NumPy arrays out; a vehicle's numbers do
    not depend on the chunk size or the device count (bit for bit)."""
    if chunk is None:
        return _run_rows((cell,), (inputs, level), body="inputs", n_samples=n_samples, mesh=None)
    out = _stream_rows(
        "inputs",
        (with_trajectory(cell),),
        (inputs, level),
        n_samples=n_samples,
        chunk=chunk,
        devices=devices,
        on_chunk=on_chunk,
        stop=None,
    )
    assert out is not None
    return out


def run_mixed(
    cell: Cell,
    *,
    seed: int,
    cell_index: int,
    a: Any,
    b: Any,
    from_b: Any,
    chunk: int,
    devices: Any = None,
    on_chunk: Any = None,
    stop: Any = None,
) -> dict[str, np.ndarray] | None:
    """Run vehicles made of two vehicle keys' inputs each: row ``r`` has the inputs of vehicle
    key ``(seed, cell_index, a[r])`` except the input columns where ``from_b[r]``
    (:data:`~hovercraft_jax.mc.inputs.INPUT_COLUMNS`,) bool is true, which are those of
    ``(seed, cell_index, b[r])``: the :func:`run_inputs` numbers of
    :func:`~hovercraft_jax.mc.inputs.mixed_inputs`, bit for bit, built on the device from the
    two indices and the mask (no host noise arrays).  ``a``, ``b`` (n,) int; chunked, sharded
    and streamed as :func:`run_cell` (``chunk``, ``devices``, ``on_chunk``, ``stop``); a row's
    numbers do not depend on the chunk size or the device count.  NumPy arrays out, leading
    row axis (``None`` if ``stop()`` became true)."""
    rows = (np.asarray(a, np.int32), np.asarray(b, np.int32), np.asarray(from_b, bool))
    shared = (with_trajectory(cell), seed, cell_index)
    n_samples = cell.run.n_samples()
    return _stream_rows(
        "mixed", shared, rows, n_samples=n_samples, chunk=chunk, devices=devices, on_chunk=on_chunk, stop=stop
    )


def _candidates(cell: Cell, gains: Any, seed: Any, cell_index: Any, idx: jax.Array, *, n_samples: int) -> Any:
    """The chunk body once per candidate: ``gains`` holds the candidates' nominal gains (a
    leading candidate axis on every leaf); every candidate sees the same vehicles ``idx``."""
    return jax.vmap(lambda g: _chunk(dataclasses.replace(cell, gains=g), seed, cell_index, idx, n_samples=n_samples))(
        gains
    )


_run_candidates = jax.jit(_candidates, static_argnames=("n_samples",))


@partial(jax.jit, static_argnames=("n_samples", "mesh"))
def _run_candidates_sharded(
    cell: Cell, gains: Any, seed: Any, cell_index: Any, idx: jax.Array, *, n_samples: int, mesh: jax.sharding.Mesh
) -> Any:
    body = partial(_candidates, n_samples=n_samples)
    return jax.shard_map(
        body,
        mesh=mesh,
        in_specs=(P(), P(), P(), P(), P(VEHICLE_AXIS)),
        out_specs=P(None, VEHICLE_AXIS),
        check_vma=False,
    )(cell, gains, seed, cell_index, idx)


def run_candidates(
    cell: Cell, gains: Any, *, seed: int, cell_index: int, vehicles: int, devices: Any = None
) -> dict[str, np.ndarray]:
    """Run vehicles ``0 .. vehicles-1`` of cell ``cell_index`` once per candidate gain set.

    ``gains``: a :class:`~hovercraft_jax.core.params.Gains` whose leaves have a leading
    candidate axis (P,): the candidates' *nominal* gains, replacing ``cell.gains``.  Every
    candidate gets the same vehicles, with the same keys ``vehicle_key(seed, cell_index, i)``
    and so the same draws (the gain spread is relative to the nominal gains): common random
    numbers, so two candidates differ only by their gains.  One vmapped batch (P x vehicles
    closed loops), split over ``devices`` along the vehicle axis (default ``jax.devices()``).
    Returns the per-vehicle results of :func:`run_chunk` as NumPy arrays with leading axes
    (candidate, vehicle)."""
    cell = with_trajectory(cell)
    devs = list(jax.devices() if devices is None else devices)
    nd = len(devs)
    n = -(-max(int(vehicles), 2 * nd) // nd) * nd  # at least 2 per device, a multiple of the count
    n_samples = cell.run.n_samples()
    if nd > 1:
        mesh = vehicle_mesh(devs)
        sharding = NamedSharding(mesh, P(VEHICLE_AXIS))
        host = np.arange(n, dtype=np.int32)
        idx = jax.make_array_from_callback(host.shape, sharding, lambda i: host[i])
        res = _run_candidates_sharded(cell, gains, seed, cell_index, idx, n_samples=n_samples, mesh=mesh)
    else:
        idx = jax.device_put(jnp.arange(n, dtype=jnp.int32), devs[0])
        res = _run_candidates(cell, gains, seed, cell_index, idx, n_samples=n_samples)
    return {k: np.asarray(v)[:, :vehicles] for k, v in _fetch(res).items()}


def simulate_vehicles(cell: Cell, *, seed: int, cell_index: int, idx: Any) -> Any:
    """Full trajectories (a :class:`~hovercraft_jax.core.simulate.StepOutput`, leading axes
    vehicle, sample) of vehicles ``idx`` of a cell, with exactly their Monte Carlo draws."""
    cell = with_trajectory(cell)
    idx = jnp.asarray(idx, jnp.int32)
    keys = jax.vmap(lambda i: vehicle_key(seed, cell_index, i))(idx)
    sc, X0, noise_keys = cell_scenario(keys, cell)
    return simulate_batch(noise_keys, X0, sc)
