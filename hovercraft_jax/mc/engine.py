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

from ..core.keys import stream, vehicle_key
from ..core.simulate import simulate_batch
from .cell import Cell
from .closed_loop import scenario_metrics
from .draws import (
    cell_scenario,
    uniforms_scenario,
    vehicle_uniforms,
    with_trajectory,
)
from .inputs import NOISE_COLUMN, VehicleInputs, mixed_uniforms
from .metrics import BAD_COMMANDS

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
    return scenario_metrics(cell, sc, X0, noise_keys, None, n_samples=n_samples, trace_every=trace_every)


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
    return scenario_metrics(cell, sc, X0, None, noise, n_samples=n_samples, level=lv)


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
    return scenario_metrics(cell, sc, X0, noise_keys, None, n_samples=n_samples)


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
