"""Per-vehicle draws of a Monte Carlo cell (MODEL.md §7).

A *cell* (:class:`~.cell.Cell`) is one point of a sweep.  Vehicle ``i`` of cell ``c`` draws
everything random from ``vehicle_key(seed, c, i)`` (see :mod:`hovercraft_jax.core.keys`), so
its draws do not depend on the chunk it runs in.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ..core import threefry
from ..core.control_law import gain_names, law_of, own_gains
from ..core.disturbances import (
    DISTURBANCE_PATHS,
    DISTURBANCE_UNIFORMS,
    PIECE_PATH,
    Disturbance,
    DisturbanceSettings,
    disturbance_from_uniforms,
    disturbance_uniforms_from_words,
    uniform_from_unit,
)
from ..core.keys import STREAMS, stream
from ..core.params import Gains, RunSettings, VehicleParams
from ..core.plant import Actuator
from ..core.reference import as_trajectory, flat_reference
from ..core.simulate import Scenario
from ..core.threefry import derive_words, key_words, words_to_uniform
from .cell import GAIN_FIELDS, VEHICLE_FIELDS, Cell

__all__ = [
    "VehicleUniforms",
    "vehicle_uniforms",
    "UNIFORM_SIZES",
    "vehicle_from_uniforms",
    "actuator_from_uniforms",
    "draw_vehicles",
    "draw_actuators",
    "cell_scenario",
    "uniforms_scenario",
    "LAW_GAINS_STREAM",
    "law_gain_count",
]

#: the tag of a plugin law's gain stream under a vehicle key: beyond :data:`~..core.keys.STREAMS`,
#: so the built-in laws' draws (and every committed result) are untouched by it
LAW_GAINS_STREAM = 0x4C415700


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class VehicleUniforms:
    """Every uniform in ``[0, 1)`` one vehicle's draws are made of, except its noise.

    vehicle (8,): the spreads of :data:`VEHICLE_FIELDS` and of F_rev/F_fwd; gains (5,):
    of :data:`GAIN_FIELDS`; disturbance (8,): see
    :func:`~hovercraft_jax.core.disturbances.disturbance_uniforms`; init (6,): start
    (radius, angle, heading, 2 velocities, unused); fans (3,): fan time constant and the
    two thrust-magnitude errors; piece_key: key data of the ``piecewise`` disturbance;
    law_gains: a plugin law's gain uniforms, from their own stream :data:`LAW_GAINS_STREAM`
    (None: a built-in law, or inputs given without them: the plugin's nominal gains)."""

    vehicle: Any
    gains: Any
    disturbance: Any
    init: Any
    fans: Any
    piece_key: Any
    law_gains: Any = None


def _pm1(f: Any, dtype: Any) -> jax.Array:
    """The draw ``jax.random.uniform(key, shape, dtype, -1.0, 1.0)`` makes from its uniform ``f``
    in [0, 1) (``f = jax.random.uniform(key, shape, dtype)``), bit for bit."""
    return uniform_from_unit(f, -1.0, 1.0, dtype)


def _spread(nominal: Any, spread: Any, u: jax.Array, log: bool) -> jax.Array:
    if log:
        return nominal * jnp.exp(jnp.log1p(spread) * u)
    return nominal * (1 + spread * u)


#: sizes of the uniform groups of :class:`VehicleUniforms`, in the order of ``z``
#: (:mod:`hovercraft_jax.mc.inputs`); every group but ``disturbance`` is
#: ``jax.random.uniform(stream(key, name), (size,))`` of the stream of that name
UNIFORM_SIZES = (("vehicle", 8), ("gains", 5), ("disturbance", DISTURBANCE_UNIFORMS), ("init", 6), ("fans", 3))
_STREAM_GROUPS = tuple((name, n) for name, n in UNIFORM_SIZES if name != "disturbance")


def _uniform_paths() -> list[tuple[int, ...]]:
    """The counter paths (:func:`~hovercraft_jax.core.threefry.derive_words`) of a vehicle's
    uniforms under its key: word ``j`` of each stream group, then the disturbance stream's
    :data:`~hovercraft_jax.core.disturbances.DISTURBANCE_PATHS` and piece key."""
    paths = [(STREAMS[name], j) for name, n in _STREAM_GROUPS for j in range(n)]
    return paths + [(STREAMS["disturbance"],) + p for p in DISTURBANCE_PATHS + (PIECE_PATH,)]


def law_gain_count(run: RunSettings) -> int:
    """How many gain uniforms a vehicle of a cell run by ``run.controller`` draws on the law's own
    stream: the number of a plugin's own gains (0 for a law on :class:`~..core.params.Gains`)."""
    return len(gain_names(law_of(run.controller))) if own_gains(run.controller) else 0


def vehicle_uniforms(key: jax.Array, dtype: Any, law_gains: int = 0) -> VehicleUniforms:
    """The uniforms vehicle key ``key`` draws (one vehicle; its streams of :mod:`hovercraft_jax.core.keys`):
    ``jax.random.uniform(stream(key, "vehicle"), (8,))`` and so on, bit for bit, derived as one
    key tree (one hash per depth; ``jax.random``'s calls would be a dozen rolled loops, each
    kernels of its own to compile)."""
    y1, y2 = derive_words(*key_words(key), _uniform_paths())
    sizes = [n for _, n in _STREAM_GROUPS]
    n = sum(sizes)
    groups = jnp.split(words_to_uniform(y1[:n], y2[:n], dtype), np.cumsum(sizes)[:-1])
    f_dist, piece_key = disturbance_uniforms_from_words(y1[n:], y2[n:], dtype)
    law = jax.random.uniform(threefry.fold_in(key, LAW_GAINS_STREAM), (law_gains,), dtype) if law_gains else None
    return VehicleUniforms(
        disturbance=f_dist,
        piece_key=piece_key,
        law_gains=law,
        **{name: g for (name, _), g in zip(_STREAM_GROUPS, groups, strict=True)},
    )


def vehicle_from_uniforms(f: VehicleUniforms, cell: Cell) -> tuple[VehicleParams, Gains, Disturbance, jax.Array]:
    """One vehicle's plant, gains, disturbance and initial state from its uniforms; the plant
    spreads about ``cell.plant`` (or ``cell.vehicle`` without one)."""
    dtype = jnp.result_type(float)
    d = cell.draws
    nominal = cell.vehicle if cell.plant is None else cell.plant
    ref0 = flat_reference(cell.reference, jnp.zeros((), dtype), cell.vehicle, cell.run.family)
    u = _pm1(f.vehicle, dtype)
    vs = jnp.asarray(d.vehicle, dtype)
    vals = {
        n: _spread(jnp.asarray(getattr(nominal, n), dtype), vs[i], u[i], False) for i, n in enumerate(VEHICLE_FIELDS)
    }
    vals["F_rev"] = vals["F_rev"] * (1 + jnp.asarray(d.rev_ratio, dtype) * u[7])
    veh = VehicleParams(**vals)
    gains = _drawn_gains(f, cell, dtype)
    settings = DisturbanceSettings(
        level=d.dist_level, model=d.dist_model, hold=d.dist_hold, f_min=d.f_min, f_max=d.f_max, offset=d.dist_offset
    )
    dist = disturbance_from_uniforms(f.disturbance, f.piece_key, settings, dtype=dtype)
    ui = jnp.asarray(f.init, dtype)
    r = jnp.asarray(d.init_offset, dtype) * jnp.sqrt(ui[0])
    a = 2 * jnp.pi * ui[1]
    th = ref0.theta_r + jnp.asarray(d.init_heading, dtype) * (2 * ui[2] - 1)
    v = ref0.dp + jnp.asarray(d.init_velocity, dtype) * (2 * ui[3:5] - 1)
    X0 = jnp.stack([ref0.p[0] + r * jnp.cos(a), ref0.p[1] + r * jnp.sin(a), th, v[0], v[1], ref0.dtheta_r])
    return veh, gains, dist, X0


def _drawn_gains(f: VehicleUniforms, cell: Cell, dtype: Any) -> Any:
    """One vehicle's gains: :data:`GAIN_FIELDS` of :class:`~..core.params.Gains` spread by
    ``draws.gains`` on the ``gains`` uniforms; a plugin's own gains each spread by ``draws.law_gains``
    on their own uniforms (its nominal gains where the uniforms are not given)."""
    d = cell.draws
    if not own_gains(cell.run.controller):
        ug = _pm1(f.gains, dtype)
        gs = jnp.asarray(d.gains, dtype)
        gvals = {
            n: _spread(jnp.asarray(getattr(cell.gains, n), dtype), gs[i], ug[i], d.gains_log)
            for i, n in enumerate(GAIN_FIELDS)
        }
        return Gains(theta_max=jnp.asarray(cell.gains.theta_max, dtype), **gvals)
    names = gain_names(law_of(cell.run.controller))
    nominal = {n: jnp.asarray(getattr(cell.gains, n), dtype) for n in names}
    if f.law_gains is None or d.law_gains is None:
        return type(cell.gains)(**nominal)
    ug = _pm1(f.law_gains, dtype)
    gs = jnp.asarray(d.law_gains, dtype)
    return type(cell.gains)(**{n: _spread(nominal[n], gs[i], ug[i], d.gains_log) for i, n in enumerate(names)})


def with_trajectory(cell: Cell) -> Cell:
    """``cell`` with its reference as a trajectory pytree (:func:`~hovercraft_jax.core.reference.as_trajectory`):
    a plain function ``t -> (x, y)`` or one returning a tuple works as ``Cell.reference`` (and
    the cell can then be an argument of a compiled function)."""
    ref = as_trajectory(cell.reference)
    return cell if ref is cell.reference else dataclasses.replace(cell, reference=ref)


@jax.jit
def _draw_vehicles(keys: jax.Array, cell: Cell) -> tuple[VehicleParams, Gains, Disturbance, jax.Array]:
    dtype = jnp.result_type(float)
    n_law = law_gain_count(cell.run)
    return jax.vmap(lambda key: vehicle_from_uniforms(vehicle_uniforms(key, dtype, n_law), cell))(keys)


def draw_vehicles(keys: jax.Array, cell: Cell) -> tuple[VehicleParams, Gains, Disturbance, jax.Array]:
    """Draw vehicles, gains, disturbances and initial states for ``keys`` (one per vehicle; the
    plants about ``cell.plant``, or ``cell.vehicle`` without one).  One compiled program, as
    inside the Monte Carlo's chunk (op by op, the sinusoid frequencies' last bit could differ from
    the chunk's, and every new batch size would compile each operation anew)."""
    return _draw_vehicles(keys, with_trajectory(cell))


def actuator_from_uniforms(f_fans: Any, cell: Cell) -> Actuator | None:
    """One vehicle's fans from its fan uniforms (3,) in [0, 1) (``None`` if ideal)."""
    if cell.actuator is None:
        return None
    dtype = jnp.result_type(float)
    a, d = cell.actuator, cell.draws
    u = _pm1(f_fans, dtype)
    g = jnp.asarray(d.fan_gain, dtype)
    return Actuator(
        tau=_spread(jnp.asarray(a.tau, dtype), jnp.asarray(d.fan_tau, dtype), u[0], False),
        gain_s=1 + g * u[1],
        gain_p=1 + g * u[2],
        lag=a.lag,
        delay=a.delay,
    )


@jax.jit
def _draw_actuators(keys: jax.Array, cell: Cell) -> Actuator:
    dtype = jnp.result_type(float)
    return jax.vmap(lambda key: actuator_from_uniforms(vehicle_uniforms(key, dtype).fans, cell))(keys)


def draw_actuators(keys: jax.Array, cell: Cell) -> Actuator | None:
    """Per-vehicle fan time constants and thrust-magnitude errors (``None`` if ideal); one
    compiled program, as :func:`draw_vehicles`."""
    if cell.actuator is None:
        return None
    return _draw_actuators(keys, with_trajectory(cell))


def uniforms_scenario(f: VehicleUniforms, cell: Cell) -> tuple[Scenario, jax.Array]:
    """The batched Scenario and initial states (n, 6) of vehicles given by their uniforms
    (``f`` batched on axis 0)."""
    dtype = jnp.result_type(float)
    veh, gains, dist, X0 = jax.vmap(lambda one: vehicle_from_uniforms(one, cell))(f)
    sc = Scenario(
        vehicle=veh,
        model=cell.vehicle,
        gains=gains,
        reference=cell.reference,
        run=cell.run,
        noise=jnp.asarray(cell.draws.noise, dtype),
        disturbance=dist,
        actuator=None if cell.actuator is None else jax.vmap(lambda u: actuator_from_uniforms(u, cell))(f.fans),
    )
    return sc, X0


def cell_scenario(keys: jax.Array, cell: Cell) -> tuple[Scenario, jax.Array, jax.Array]:
    """The batched Scenario, initial states and noise keys of vehicles ``keys``."""
    dtype = jnp.result_type(float)
    n_law = law_gain_count(cell.run)
    sc, X0 = uniforms_scenario(jax.vmap(lambda k: vehicle_uniforms(k, dtype, n_law))(keys), cell)
    return sc, X0, jax.vmap(lambda k: stream(k, "noise"))(keys)
