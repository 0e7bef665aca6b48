"""Monte Carlo engine: per-vehicle draws, chunked runs, streaming metrics.

A *cell* (:class:`Cell`) is one point of a sweep: nominal vehicle and gains, the
reference, run settings, noise/disturbance levels and the spreads of the draws.
Vehicle ``i`` of cell ``c`` draws everything random from
``vehicle_key(seed, c, i)`` (see :mod:`hovercraft_jax.keys`), so its result is the
same whatever the chunk it runs in.  The scan carries only O(1) summaries per
vehicle (:class:`Metrics`); nothing grows with the horizon except the optional
decimated error trace.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .disturbances import Disturbance, draw_disturbance
from .keys import stream, vehicle_key
from .model import Actuator
from .params import Gains, RunSettings, VehicleParams
from .reference import flat_reference, wrap
from .simulate import Scenario, SimState, StepOutput, initial_state, scenario_axes, step

__all__ = [
    "DrawSpec",
    "Cell",
    "Metrics",
    "VEHICLE_FIELDS",
    "GAIN_FIELDS",
    "DEFAULT_THRESHOLDS",
    "DEFAULT_ANGLE_THRESHOLDS",
    "draw_vehicles",
    "draw_actuators",
    "run_chunk",
    "run_cell",
    "compile_chunk",
    "vehicle_mesh",
    "VEHICLE_AXIS",
    "trace_count",
    "simulate_vehicles",
    "summarise_cell",
    "settling_times",
    "SUMMARY_COLUMNS",
]

VEHICLE_FIELDS = ("m", "J", "l", "b_lin", "b_rot", "F_fwd", "F_rev")
#: gains that are drawn with a spread (theta_max is a structural limit, kept fixed)
GAIN_FIELDS = ("lam", "k", "lam_theta", "eps", "eps_theta")

#: error thresholds [m] for the last-exceedance times (log grid, ratio ~1.12)
DEFAULT_THRESHOLDS = tuple(float(x) for x in np.geomspace(1e-3, 20.0, 88))
#: orientation-error thresholds [rad]
DEFAULT_ANGLE_THRESHOLDS = tuple(float(x) for x in np.geomspace(1e-3, 3.0, 36))


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class DrawSpec:
    """How one cell's vehicles are drawn (all relative spreads are fractions).

    noise (6,): amplitude of nu per component; dist_level (3,): disturbance level;
    dist_hold [s], f_min/f_max [Hz]: disturbance model options; init_offset [m]: start
    uniform in a disk about p_r(0); init_heading [rad]: heading within +-this of
    theta_r(0); init_velocity [m/s]: per-component uniform spread about p_r'(0);
    gains (5,): relative spreads of :data:`GAIN_FIELDS`; vehicle (7,): of
    :data:`VEHICLE_FIELDS`; rev_ratio: relative spread of F_rev/F_fwd on top;
    fan_tau: relative spread of the fan time constant; fan_gain: per-fan thrust
    magnitude error (each fan's force scaled by 1 + fan_gain u, u uniform in [-1, 1]).
    """

    noise: Any
    dist_level: Any
    dist_hold: Any = 2.0
    f_min: Any = 0.05
    f_max: Any = 0.5
    init_offset: Any = 0.5
    init_heading: Any = 0.5
    init_velocity: Any = 0.0
    gains: Any = (0.0,) * 5
    vehicle: Any = (0.0,) * 7
    rev_ratio: Any = 0.0
    fan_tau: Any = 0.0
    fan_gain: Any = 0.0
    dist_model: str = field(default="constant", metadata={"static": True})
    gains_log: bool = field(default=False, metadata={"static": True})


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Cell:
    """Everything shared by the vehicles of one cell (all numbers traced).

    transient [s]: start of the metric window (its end is the run's duration);
    cap [m]: an error beyond it counts as divergence; thresholds [m] and
    angle_thresholds [rad]: grids of the last-exceedance times; actuator: nominal
    fan non-idealities (``None``: ideal fans).
    """

    vehicle: VehicleParams
    gains: Gains
    reference: Any
    run: RunSettings
    draws: DrawSpec
    transient: Any = 40.0
    cap: Any = 50.0
    thresholds: Any = DEFAULT_THRESHOLDS
    angle_thresholds: Any = DEFAULT_ANGLE_THRESHOLDS
    actuator: Actuator | None = None


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Metrics:
    """O(1) per-vehicle summaries carried through the scan.

    ult: max ||e|| over the window [m]; sum_e, sum_e2: sums of ||e|| and ||e||^2 over the
    window; theta_max: max |wrap(theta - theta_d)| over the window [rad];
    last_exceed (T,): last sample time with ||e|| > threshold (-1: never) [s];
    last_exceed_theta (A,): same for the orientation error; switches (2,): sign
    changes of u1 and of u2 in the window; diverged: 1 once the state went
    non-finite or ||e|| > cap (the vehicle is then frozen); t_diverged [s].
    """

    ult: jax.Array
    sum_e: jax.Array
    sum_e2: jax.Array
    theta_max: jax.Array
    last_exceed: jax.Array
    last_exceed_theta: jax.Array
    switches: jax.Array
    diverged: jax.Array
    t_diverged: jax.Array


_TRACES = {"run_chunk": 0}

#: vmap axes of the carried state and of the per-sample output in :func:`run_chunk`:
#: the vehicle axis last, so every component is one contiguous vector
_STATE_AXES = SimState(X=1, held1=0, held2=0, prev_pose=1, pending=1, force=1)
_OUT_AXES = StepOutput(t=None, X=1, p_ref=None, theta_r=None, theta_d=0, theta_err=0, Fs=0, Fp=0, sign_u1=0,
                       sign_u2=0)


def trace_count() -> int:
    """How many times the chunk function has been traced (= compiled) in this process."""
    return _TRACES["run_chunk"]


def _uniform(key: jax.Array, shape: tuple[int, ...], dtype: Any) -> jax.Array:
    return jax.random.uniform(key, shape, dtype, -1.0, 1.0)


def _spread(nominal: Any, spread: Any, u: jax.Array, log: bool) -> jax.Array:
    if log:
        return nominal * jnp.exp(jnp.log1p(spread) * u)
    return nominal * (1 + spread * u)


def draw_vehicles(keys: jax.Array, cell: Cell) -> tuple[VehicleParams, Gains, Disturbance, jax.Array]:
    """Draw vehicles, gains, disturbances and initial states for ``keys`` (one per vehicle)."""
    dtype = jnp.result_type(float)
    d = cell.draws
    ref0 = flat_reference(cell.reference, jnp.zeros((), dtype), cell.vehicle, cell.run.family)

    def one(key: jax.Array) -> tuple[VehicleParams, Gains, Disturbance, jax.Array]:
        kv = stream(key, "vehicle")
        u = _uniform(kv, (8,), dtype)
        vs = jnp.asarray(d.vehicle, dtype)
        vals = {n: _spread(jnp.asarray(getattr(cell.vehicle, n), dtype), vs[i], u[i], False)
                for i, n in enumerate(VEHICLE_FIELDS)}
        vals["F_rev"] = vals["F_rev"] * (1 + jnp.asarray(d.rev_ratio, dtype) * u[7])
        veh = VehicleParams(**vals)
        ug = _uniform(stream(key, "gains"), (5,), dtype)
        gs = jnp.asarray(d.gains, dtype)
        gvals = {n: _spread(jnp.asarray(getattr(cell.gains, n), dtype), gs[i], ug[i], d.gains_log)
                 for i, n in enumerate(GAIN_FIELDS)}
        gains = Gains(theta_max=jnp.asarray(cell.gains.theta_max, dtype), **gvals)
        dist = draw_disturbance(stream(key, "disturbance"), d.dist_level, model=d.dist_model, hold=d.dist_hold,
                                f_min=d.f_min, f_max=d.f_max, dtype=dtype)
        ui = jax.random.uniform(stream(key, "init"), (6,), dtype)
        r = jnp.asarray(d.init_offset, dtype) * jnp.sqrt(ui[0])
        a = 2 * jnp.pi * ui[1]
        th = ref0.theta_r + jnp.asarray(d.init_heading, dtype) * (2 * ui[2] - 1)
        v = ref0.dp + jnp.asarray(d.init_velocity, dtype) * (2 * ui[3:5] - 1)
        X0 = jnp.stack([ref0.p[0] + r * jnp.cos(a), ref0.p[1] + r * jnp.sin(a), th, v[0], v[1], ref0.dtheta_r])
        return veh, gains, dist, X0

    return jax.vmap(one)(keys)


def draw_actuators(keys: jax.Array, cell: Cell) -> Actuator | None:
    """Per-vehicle fan time constants and thrust-magnitude errors (``None`` if ideal)."""
    if cell.actuator is None:
        return None
    dtype = jnp.result_type(float)
    a, d = cell.actuator, cell.draws

    def one(key: jax.Array) -> Actuator:
        u = _uniform(stream(key, "fans"), (3,), dtype)
        g = jnp.asarray(d.fan_gain, dtype)
        return Actuator(tau=_spread(jnp.asarray(a.tau, dtype), jnp.asarray(d.fan_tau, dtype), u[0], False),
                        gain_s=1 + g * u[1], gain_p=1 + g * u[2], lag=a.lag, delay=a.delay)

    return jax.vmap(one)(keys)


def _scenario(keys: jax.Array, cell: Cell) -> tuple[Scenario, jax.Array, jax.Array]:
    """The batched Scenario, initial states and noise keys of vehicles ``keys``."""
    dtype = jnp.result_type(float)
    veh, gains, dist, X0 = draw_vehicles(keys, cell)
    sc = Scenario(vehicle=veh, model=cell.vehicle, gains=gains, reference=cell.reference, run=cell.run,
                  noise=jnp.asarray(cell.draws.noise, dtype), disturbance=dist, actuator=draw_actuators(keys, cell))
    return sc, X0, jax.vmap(lambda k: stream(k, "noise"))(keys)


def _init_metrics(n: int, n_thr: int, n_ang: int, dtype: Any) -> Metrics:
    z = jnp.zeros((n,), dtype)
    return Metrics(ult=z, sum_e=z, sum_e2=z, theta_max=z, last_exceed=jnp.full((n, n_thr), -1.0, dtype),
                   last_exceed_theta=jnp.full((n, n_ang), -1.0, dtype), switches=jnp.zeros((n, 2), jnp.int32),
                   diverged=jnp.zeros((n,), jnp.bool_), t_diverged=jnp.full((n,), -1.0, dtype))


@partial(jax.jit, static_argnames=("n_samples", "trace_every"))
def run_chunk(cell: Cell, seed: Any, cell_index: Any, idx: jax.Array, *, n_samples: int,
              trace_every: int = 0) -> dict[str, Any]:
    """Run the vehicles with indices ``idx`` of cell ``cell_index``; return per-vehicle
    metrics, draws and (if ``trace_every`` > 0) ||e|| every ``trace_every`` samples."""
    return _chunk(cell, seed, cell_index, idx, n_samples=n_samples, trace_every=trace_every)


def _chunk(cell: Cell, seed: Any, cell_index: Any, idx: jax.Array, *, n_samples: int,
           trace_every: int = 0) -> dict[str, Any]:
    """The body of :func:`run_chunk` (traced once per compilation, on one device or,
    under ``shard_map``, on each device's slice of ``idx``)."""
    _TRACES["run_chunk"] += 1
    dtype = jnp.result_type(float)
    keys = jax.vmap(lambda i: vehicle_key(seed, cell_index, i))(idx)
    sc, X0, noise_keys = _scenario(keys, cell)
    veh, gains, dist = sc.vehicle, sc.gains, sc.disturbance
    axes = scenario_axes()
    # component-major layout: X (6, n), prev_pose (3, n), ... so each state component
    # is a contiguous vector (see results/benchmarks.md, "layout")
    vstep = jax.vmap(step, in_axes=(0, _STATE_AXES, None, axes), out_axes=(_STATE_AXES, _OUT_AXES))
    thr = jnp.asarray(cell.thresholds, dtype)
    athr = jnp.asarray(cell.angle_thresholds, dtype)
    n = idx.shape[0]
    transient = jnp.asarray(cell.transient, dtype)
    cap = jnp.asarray(cell.cap, dtype)

    def body(carry: tuple[SimState, Metrics], k: jax.Array) -> tuple[tuple[SimState, Metrics], Any]:
        state, m = carry
        new, out = vstep(noise_keys, state, k, sc)
        t = k.astype(dtype) * jnp.asarray(cell.run.Ts, dtype)  # the same as out.t, unbatched
        e = jnp.sqrt(jnp.sum((out.X[:2] - out.p_ref[:, None]) ** 2, axis=0))
        th = jnp.abs(wrap(out.X[2] - out.theta_d))
        bad = ~jnp.all(jnp.isfinite(new.X), axis=0) | ~jnp.isfinite(e) | (e > cap)
        alive = ~m.diverged
        live = alive & ~bad
        win = (t >= transient) & live
        newly = alive & bad
        flip1 = (state.held1 != 0) & (new.held1 != state.held1)
        flip2 = (state.held2 != 0) & (new.held2 != state.held2)
        m = Metrics(
            ult=jnp.where(win, jnp.maximum(m.ult, e), m.ult),
            sum_e=jnp.where(win, m.sum_e + e, m.sum_e),
            sum_e2=jnp.where(win, m.sum_e2 + e * e, m.sum_e2),
            theta_max=jnp.where(win, jnp.maximum(m.theta_max, th), m.theta_max),
            last_exceed=jnp.where(live[:, None] & (e[:, None] > thr), t, m.last_exceed),
            last_exceed_theta=jnp.where(live[:, None] & (th[:, None] > athr), t, m.last_exceed_theta),
            switches=m.switches + (win[:, None] & jnp.stack([flip1, flip2], axis=-1)).astype(jnp.int32),
            diverged=m.diverged | bad,
            t_diverged=jnp.where(newly, t, m.t_diverged),
        )
        keep = ~m.diverged  # a diverged vehicle is frozen
        state = jax.tree.map(lambda a, b: jnp.where(keep, a, b), new, state)  # (n,) broadcasts on the last axis
        rec = jnp.where(m.diverged, jnp.nan, e) if trace_every else None
        return (state, m), rec

    states = jax.vmap(lambda x: initial_state(x, dtype), out_axes=_STATE_AXES)(X0)
    carry = (states, _init_metrics(n, thr.shape[0], athr.shape[0], dtype))
    if trace_every:
        # outer scan over decimation blocks, inner over the samples of a block
        n_blocks = n_samples // trace_every

        def block(c: Any, b: jax.Array) -> tuple[Any, jax.Array]:
            c, recs = jax.lax.scan(body, c, b * trace_every + jnp.arange(trace_every))
            return c, recs[0]

        carry, trace = jax.lax.scan(block, carry, jnp.arange(n_blocks))
        rest = n_samples - n_blocks * trace_every
        if rest:
            carry, _ = jax.lax.scan(body, carry, n_blocks * trace_every + jnp.arange(rest))
        trace = trace.T
    else:
        carry, _ = jax.lax.scan(body, carry, jnp.arange(n_samples))
        trace = None
    _, m = carry
    out = {
        "ult": m.ult, "sum_e": m.sum_e, "sum_e2": m.sum_e2, "theta_max": m.theta_max,
        "last_exceed": m.last_exceed, "last_exceed_theta": m.last_exceed_theta, "switches": m.switches,
        "diverged": m.diverged, "t_diverged": m.t_diverged, "X0": X0,
        "disturbance": dist.value, "dist_freq": dist.freq, "dist_phase": dist.phase,
    }
    for name in VEHICLE_FIELDS:
        out[f"vehicle.{name}"] = getattr(veh, name)
    for name in GAIN_FIELDS:
        out[f"gains.{name}"] = getattr(gains, name)
    if sc.actuator is not None:
        out["fan.tau"], out["fan.gain_s"], out["fan.gain_p"] = sc.actuator.tau, sc.actuator.gain_s, sc.actuator.gain_p
    if trace is not None:
        out["trace"] = trace
    return out


VEHICLE_AXIS = "vehicles"


def vehicle_mesh(devices: Any = None) -> jax.sharding.Mesh:
    """1-D mesh over ``devices`` (default: every device of every process, ``jax.devices()``)
    whose single axis :data:`VEHICLE_AXIS` splits the vehicles of a chunk."""
    devs = list(jax.devices() if devices is None else devices)
    return jax.sharding.Mesh(np.asarray(devs), (VEHICLE_AXIS,))


@partial(jax.jit, static_argnames=("n_samples", "trace_every", "mesh"))
def _run_chunk_sharded(cell: Cell, seed: Any, cell_index: Any, idx: jax.Array, *, n_samples: int,
                       trace_every: int, mesh: jax.sharding.Mesh) -> dict[str, Any]:
    """:func:`run_chunk` with the vehicle axis split over ``mesh``: each device runs the
    same program on its own contiguous slice of ``idx`` (``shard_map``: no communication,
    and every vehicle's numbers are those of a one-device run)."""
    from jax.sharding import PartitionSpec as P

    body = partial(_chunk, n_samples=n_samples, trace_every=trace_every)
    return jax.shard_map(body, mesh=mesh, in_specs=(P(), P(), P(), P(VEHICLE_AXIS)), out_specs=P(VEHICLE_AXIS),
                         check_vma=False)(cell, seed, cell_index, idx)


def _fetch(tree: Any) -> Any:
    """Host copy of a chunk's results (gathered from every process when the mesh spans
    several, as after ``jax.distributed.initialize``)."""
    leaves = jax.tree.leaves(tree)
    if all(getattr(a, "is_fully_addressable", True) for a in leaves):
        return jax.device_get(tree)
    from jax.experimental import multihost_utils

    return multihost_utils.process_allgather(tree, tiled=True)


def _chunk_launcher(cell: Cell, *, seed: Any, cell_index: Any, chunk: int, trace_every: int,
                    devices: Any) -> tuple[int, Any, Any]:
    """(rounded chunk, ``launch(c)`` that queues chunk ``c``, ``lower()`` of the chunk
    function) for the devices of :func:`run_cell`."""
    n_samples = cell.run.n_samples()
    devs = list(jax.devices() if devices is None else devices)
    nd = len(devs)
    chunk = -(-max(1, int(chunk)) // nd) * nd
    if nd > 1:
        from jax.sharding import NamedSharding, PartitionSpec as P

        mesh = vehicle_mesh(devs)
        sharding = NamedSharding(mesh, P(VEHICLE_AXIS))

        def args(c: int) -> tuple[Any, ...]:
            host = np.arange(c * chunk, (c + 1) * chunk, dtype=np.int32)
            return (cell, seed, cell_index, jax.make_array_from_callback(host.shape, sharding, lambda i: host[i]))

        fn = partial(_run_chunk_sharded, n_samples=n_samples, trace_every=trace_every, mesh=mesh)
        lower = partial(_run_chunk_sharded.lower, n_samples=n_samples, trace_every=trace_every, mesh=mesh)
    else:
        def args(c: int) -> tuple[Any, ...]:
            return (cell, seed, cell_index,
                    jax.device_put(jnp.arange(c * chunk, (c + 1) * chunk, dtype=jnp.int32), devs[0]))

        fn = partial(run_chunk, n_samples=n_samples, trace_every=trace_every)
        lower = partial(run_chunk.lower, n_samples=n_samples, trace_every=trace_every)
    return chunk, (lambda c: fn(*args(c))), (lambda: lower(*args(0)))


def compile_chunk(cell: Cell, *, seed: int, cell_index: int, vehicles: int, chunk: int, trace_every: int = 0,
                  devices: Any = None) -> Any:
    """Lower and compile (ahead of time) the chunk function :func:`run_cell` would use
    with these arguments; returns the compiled object (for timing the compilation)."""
    chunk = max(1, min(int(chunk), int(vehicles)))
    _, _, lower = _chunk_launcher(cell, seed=seed, cell_index=cell_index, chunk=chunk, trace_every=trace_every,
                                  devices=devices)
    return lower().compile()


def run_cell(cell: Cell, *, seed: int, cell_index: int, vehicles: int, chunk: int, trace_every: int = 0,
             stop: Any = None, devices: Any = None) -> dict[str, np.ndarray] | None:
    """Run all ``vehicles`` of one cell in chunks of ``chunk`` (the last one padded, so
    every chunk has the same shape and nothing is re-traced).  Returns NumPy arrays
    with a leading vehicle axis, or ``None`` if ``stop()`` became true between chunks.

    ``devices``: the devices a chunk is split over (default ``jax.devices()``: every
    local device, and every process's after ``jax.distributed.initialize``); with more
    than one, ``chunk`` is rounded up to a multiple of their number.  A vehicle's
    results do not depend on the chunk size or the device count (bit for bit).
    Chunks are dispatched asynchronously: chunk ``c + 1`` is queued before chunk ``c``
    is copied to the host."""
    # at least 2 vehicles per device: XLA compiles a batch of one differently (the
    # degenerate axis changes fusion and multiply-add contraction, so the last bits
    # would differ from the same vehicle in a larger batch)
    n_dev = len(devices) if devices is not None else jax.device_count()
    chunk = max(2 * n_dev, min(int(chunk), int(vehicles)))
    chunk, launch, _ = _chunk_launcher(cell, seed=seed, cell_index=cell_index, chunk=chunk,
                                       trace_every=trace_every, devices=devices)
    n_chunks = math.ceil(vehicles / chunk)
    parts: list[dict[str, Any]] = []
    pending = None
    for c in range(n_chunks):
        res = launch(c)
        if pending is not None:  # fetch the previous chunk while this one runs
            parts.append(_fetch(pending))
        pending = res
        if stop is not None and stop():
            return None
    parts.append(_fetch(pending))
    return {k: np.concatenate([np.asarray(p[k]) for p in parts])[:vehicles] for k in parts[0]}


SUMMARY_COLUMNS = ("vehicles", "diverged_frac", "ultimate_mean", "ultimate_p50", "ultimate_p90", "ultimate_p99",
                   "ultimate_max", "exceed_eps99", "settling_p50", "settling_p90", "switch_rate", "d_margin")


def settling_times(res: dict[str, np.ndarray], thresholds: Any, factor: float = 1.5) -> np.ndarray:
    """Per-vehicle settling time [s]: the last time ||e|| exceeded ``factor`` x the vehicle's
    own ultimate bound, read off the threshold grid at the largest threshold <= that
    level (so the value is an upper bound, to the grid's resolution).  0 if never."""
    thr = np.asarray(thresholds, dtype=float)
    target = factor * np.asarray(res["ult"], dtype=float)
    j = np.clip(np.searchsorted(thr, target, side="right") - 1, 0, thr.size - 1)
    last = np.take_along_axis(np.asarray(res["last_exceed"], dtype=float), j[:, None], axis=1)[:, 0]
    return np.maximum(last, 0.0)


def summarise_cell(res: dict[str, np.ndarray], *, thresholds: Any, duration: float, transient: float,
                   d_margin: float) -> dict[str, float]:
    """The summary.csv metrics of one cell from its per-vehicle results (float64)."""
    div = np.asarray(res["diverged"], dtype=bool)
    n = div.size
    ok = ~div
    n_ok = int(ok.sum())
    ult = np.asarray(res["ult"], dtype=float)[ok]
    window = duration - transient
    nan = float("nan")
    if n_ok:
        q = np.quantile(ult, [0.5, 0.9, 0.99])
        settle = settling_times({k: np.asarray(v)[ok] for k, v in res.items() if k in ("ult", "last_exceed")},
                                thresholds)
        s50, s90 = np.quantile(settle, [0.5, 0.9])
        sw = np.asarray(res["switches"], dtype=float)[ok].sum(axis=1) / window
        row = {"ultimate_mean": float(ult.mean()), "ultimate_p50": float(q[0]), "ultimate_p90": float(q[1]),
               "ultimate_p99": float(q[2]), "ultimate_max": float(ult.max()),
               "exceed_eps99": float(1 - 0.01 ** (1 / n_ok)), "settling_p50": float(s50),
               "settling_p90": float(s90), "switch_rate": float(sw.mean())}
    else:
        row = {k: nan for k in ("ultimate_mean", "ultimate_p50", "ultimate_p90", "ultimate_p99", "ultimate_max",
                                "exceed_eps99", "settling_p50", "settling_p90", "switch_rate")}
    row.update({"vehicles": n, "diverged_frac": float(div.mean()) if n else nan, "d_margin": float(d_margin)})
    return {k: row[k] for k in SUMMARY_COLUMNS}


def simulate_vehicles(cell: Cell, *, seed: int, cell_index: int, idx: Any) -> Any:
    """Full trajectories (a :class:`~hovercraft_jax.simulate.StepOutput`, leading axes
    vehicle, sample) of vehicles ``idx`` of a cell, with exactly their Monte Carlo draws."""
    from .simulate import simulate_batch

    idx = jnp.asarray(idx, jnp.int32)
    keys = jax.vmap(lambda i: vehicle_key(seed, cell_index, i))(idx)
    sc, X0, noise_keys = _scenario(keys, cell)
    return simulate_batch(noise_keys, X0, sc)
