"""Builders and jitted helpers shared by the property tests.

* :class:`Case` is one vehicle of a closed-loop batch, written with plain Python
  numbers so that its ``repr`` can be pasted to rebuild the failing scenario::

      import jax; jax.config.update("jax_enable_x64", True)  # as tests/conftest.py
      from hovercraft_jax import *
      from tests.properties.support import *
      keys, X0, sc = build_batch([Case(...)], RunSettings(...))
      out = simulate_batch(keys, X0, sc, n_samples=..., axes=FULL_AXES)

* :class:`Transformed` is a trajectory pytree ``t -> Rot(angle) diag(1, mirror) base(t) + (dx, dy)``
  (a mirrored circle is no :class:`~hovercraft_jax.Circle`, so the symmetry tests
  use this wrapper for both runs of a pair, with the identity transform for the
  original run: ``angle = 0, mirror = 1, dx = dy = 0`` reproduces ``base`` exactly).
* :func:`controller_trace` re-evaluates the cascade law at every recorded sample of
  a closed-loop run (same noise keys, same memory) and returns the
  :class:`~hovercraft_jax.ControlOutput` signals (s1, s_theta, ...) that the
  simulator does not record.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from hypothesis import HealthCheck

from hovercraft_jax import Gains, RunSettings, Scenario, VehicleParams
from hovercraft_jax.core.controller import cascade_control, velocity_estimate
from hovercraft_jax.core.disturbances import Disturbance, draw_noise
from hovercraft_jax.core.keys import stream, vehicle_key
from hovercraft_jax.core.reference import flat_reference
from hovercraft_jax.core.simulate import scenario_axes

__all__ = [
    "BATCH_HEALTH",
    "Case",
    "Transformed",
    "FULL_AXES",
    "build_batch",
    "constant_disturbance",
    "controller_trace",
    "reference_at",
    "stack_trees",
]

#: health checks a batch-per-example test suppresses (its smallest example is a whole
#: batch of cases, on purpose; the profile's own suppressions are kept)
BATCH_HEALTH = [HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.large_base_example]

#: every Scenario field but the run settings batched on axis 0 (one reference,
#: vehicle, model, gains, noise amplitude and disturbance per vehicle)
FULL_AXES = scenario_axes(vehicle=0, model=0, gains=0, reference=0, run=None, noise=0, disturbance=0)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Transformed:
    """``p(t) = Rot(angle) @ diag(1, mirror) @ base(t) + (dx, dy)``: an element of E(2)
    applied to any trajectory pytree ``base``.  ``mirror`` is +1.0 or -1.0 (y -> -y
    before the rotation).  With ``angle = 0, mirror = 1, dx = dy = 0`` every
    operation is exact in floating point, so the wrapped trajectory equals ``base``
    bit for bit."""

    base: Any
    angle: Any = 0.0
    mirror: Any = 1.0
    dx: Any = 0.0
    dy: Any = 0.0

    def __call__(self, t: Any) -> jax.Array:
        p = self.base(t)
        x, y = p[0], self.mirror * p[1]
        c, s = jnp.cos(self.angle), jnp.sin(self.angle)
        return jnp.stack([c * x - s * y + self.dx, s * x + c * y + self.dy])


def constant_disturbance(value: Any) -> Disturbance:
    """A ``constant`` :class:`Disturbance` with the given value (3,) [m/s^2, m/s^2, rad/s^2]."""
    value = np.asarray(value, dtype=np.float64)
    return Disturbance(
        level=np.abs(value),
        value=value,
        freq=np.zeros(3),
        phase=np.zeros(3),
        key=np.zeros(2, np.uint32),
        hold=np.float64(2.0),
        model="constant",
    )


@dataclass(frozen=True)
class Case:
    """One vehicle of a closed-loop batch.

    reference: a trajectory pytree of Python floats (Circle, Lissajous, Transformed);
    X0: initial state (x, y, theta, vx, vy, omega); vehicle: the true plant; model:
    the controller's model (None: the true plant); gains; noise: (6,) amplitudes of
    nu; disturbance: (3,) constant value of delta; seed: noise key is
    ``stream(vehicle_key(seed, 0, 0), "noise")``.
    """

    reference: Any
    X0: tuple
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    model: VehicleParams | None = None
    gains: Gains = field(default_factory=Gains)
    noise: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    disturbance: tuple = (0.0, 0.0, 0.0)
    seed: int = 0


def _as_leaf(x: Any) -> np.ndarray:
    a = np.asarray(x)
    return a if a.dtype == np.uint32 else a.astype(np.float64)


def stack_trees(trees: list[Any]) -> Any:
    """Stack equal-structure pytrees leaf by leaf on a new axis 0 (float64 leaves)."""
    return jax.tree.map(lambda *xs: np.stack([_as_leaf(x) for x in xs]), *trees)


def build_batch(cases: list[Case], run: RunSettings) -> tuple[jax.Array, np.ndarray, Scenario]:
    """``(keys, X0, scenario)`` for :func:`~hovercraft_jax.simulate_batch` with ``axes=FULL_AXES``."""
    sc = Scenario(
        vehicle=stack_trees([c.vehicle for c in cases]),
        model=stack_trees([c.model or c.vehicle for c in cases]),
        gains=stack_trees([c.gains for c in cases]),
        reference=stack_trees([c.reference for c in cases]),
        run=run,
        noise=np.stack([np.asarray(c.noise, np.float64) for c in cases]),
        disturbance=stack_trees([constant_disturbance(c.disturbance) for c in cases]),
    )
    keys = jnp.stack([stream(vehicle_key(c.seed, 0, 0), "noise") for c in cases])
    X0 = np.stack([np.asarray(c.X0, np.float64) for c in cases])
    return keys, X0, sc


@jax.jit
def _reference_at(reference: Any, t: Any, model: VehicleParams, family: Any) -> Any:
    return flat_reference(reference, t, model, family)


def reference_at(reference: Any, t: float, model: VehicleParams | None = None, family: float = 1.0) -> Any:
    """The flat reference (8)-(9) of one trajectory at one time, as NumPy numbers."""
    model = model or VehicleParams()
    fr = _reference_at(reference, jnp.asarray(t, jnp.float64), model, jnp.asarray(family, jnp.float64))
    return jax.tree.map(np.asarray, fr)


def _trace_one(key: jax.Array, X: jax.Array, sign_u1: jax.Array, sign_u2: jax.Array, sc: Scenario, mode: str) -> Any:
    """ControlOutput at every sample of one vehicle's run, re-evaluated from its recorded states."""
    dtype = X.dtype
    n = X.shape[0]
    ks = jnp.arange(n)
    Ts = jnp.asarray(sc.run.Ts, dtype)
    meas = X + jax.vmap(lambda k: draw_noise(jax.random.fold_in(key, k), sc.noise, dtype))(ks)
    prev = jnp.concatenate([meas[:1, :3], meas[:-1, :3]], axis=0)
    # memory at sample k = the signs decided at k - 1 (sig = -sign_u), none at k = 0
    held1 = jnp.concatenate([jnp.zeros((1,), dtype), -sign_u1[:-1]])
    held2 = jnp.concatenate([jnp.zeros((1,), dtype), -sign_u2[:-1]])

    def one(k: jax.Array, m: jax.Array, p: jax.Array, h1: jax.Array, h2: jax.Array) -> Any:
        t = jnp.asarray(k, dtype) * Ts
        vel = velocity_estimate(m, p, Ts, mode)
        ref = flat_reference(sc.reference, t, sc.model, sc.run.family)
        out = cascade_control(m[:3], vel, ref, sc.gains, sc.model, h1, h2)
        return out, ref.u1r

    return jax.vmap(one)(ks, meas, prev, held1, held2)


@partial(jax.jit, static_argnames=("mode",))
def _trace(keys: jax.Array, X: jax.Array, sign_u1: jax.Array, sign_u2: jax.Array, sc: Scenario, mode: str) -> Any:
    axes = dataclasses.replace(FULL_AXES, run=None)
    return jax.vmap(_trace_one, in_axes=(0, 0, 0, 0, axes, None))(keys, X, sign_u1, sign_u2, sc, mode)


def controller_trace(keys: jax.Array, out: Any, sc: Scenario) -> tuple[Any, np.ndarray]:
    """``(ControlOutput, u1r)`` with leading axes (vehicle, sample), re-evaluated from the
    recorded states ``out.X`` of ``simulate_batch(keys, X0, sc, axes=FULL_AXES)``,
    the same noise draws (``fold_in(key, k)``) and the recorded sign memory."""
    co, u1r = _trace(keys, out.X, out.sign_u1, out.sign_u2, sc, sc.run.velocity)
    return jax.tree.map(np.asarray, co), np.asarray(u1r)
