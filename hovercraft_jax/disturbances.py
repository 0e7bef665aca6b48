"""Measurement noise and input disturbance models (MODEL.md §1 eq. 7, §7).

Noise ``nu`` is uniform in ``[-a_i, a_i]`` on each of the six state components,
redrawn every control sample from ``fold_in(key, sample_index)``.

A :class:`Disturbance` is one vehicle's *realisation* of the input disturbance
``delta = (dx, dy, dtheta)``; every model keeps ``|delta_i| <= level_i`` (the
``||delta||_inf <= delta_bar`` of Theorem 6):

- ``none``: zero.
- ``constant`` (default, MODEL.md §7): planar part of norm exactly the planar level in
  a uniformly random direction, yaw part uniform in ``[-level, level]``.
- ``piecewise``: a fresh ``constant`` draw every ``hold`` seconds (``hold`` should
  be a multiple of Ts: the value is taken at each control sample and held).
- ``sinusoid``: ``level_i sin(2 pi f_i t + phi_i)`` with ``f_i`` uniform in
  ``[f_min, f_max]`` Hz and ``phi_i`` uniform in ``[0, 2 pi)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import jax
import jax.numpy as jnp

__all__ = [
    "DISTURBANCE_MODELS",
    "Disturbance",
    "draw_noise",
    "draw_constant",
    "draw_disturbance",
    "disturbance_fn",
]

DISTURBANCE_MODELS = ("none", "constant", "piecewise", "sinusoid")


def draw_noise(key: jax.Array, amplitude: Any, dtype: Any) -> jax.Array:
    """One sample of measurement noise, uniform in ``[-a, a]`` per component, shape (6,)."""
    return jnp.asarray(amplitude, dtype) * jax.random.uniform(key, (6,), dtype, -1.0, 1.0)


def draw_constant(key: jax.Array, level: Any, dtype: Any) -> jax.Array:
    """MODEL.md §7 constant draw: ``(dx, dy)`` of norm ``level[0]`` (planar level; the
    ``level[1]`` entry scales y, equal to ``level[0]`` by default) in a random
    direction, ``dtheta`` uniform in ``[-level[2], level[2]]``."""
    level = jnp.asarray(level, dtype)
    ka, kb = jax.random.split(key)
    ang = jax.random.uniform(ka, (), dtype, 0.0, 2 * jnp.pi)
    yaw = jax.random.uniform(kb, (), dtype, -1.0, 1.0)
    return jnp.stack([level[0] * jnp.cos(ang), level[1] * jnp.sin(ang), level[2] * yaw])


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Disturbance:
    """One realisation of the disturbance (see module docstring).

    level (3,) [m/s^2, m/s^2, rad/s^2]; value (3,) constant value; freq (3,) [Hz];
    phase (3,) [rad]; key: key data for ``piecewise``; hold [s].
    """

    level: Any
    value: Any
    freq: Any
    phase: Any
    key: Any
    hold: Any = 2.0
    model: str = field(default="constant", metadata={"static": True})


def draw_disturbance(
    key: jax.Array,
    level: Any,
    *,
    model: str = "constant",
    hold: Any = 2.0,
    f_min: Any = 0.05,
    f_max: Any = 0.5,
    dtype: Any = None,
) -> Disturbance:
    """Draw one vehicle's disturbance realisation from ``key``."""
    if model not in DISTURBANCE_MODELS:
        raise ValueError(f"disturbance.model: got {model!r}; allowed: {', '.join(DISTURBANCE_MODELS)}")
    dtype = dtype or jnp.result_type(float)
    level = jnp.broadcast_to(jnp.asarray(level, dtype), (3,))
    k_const, k_freq, k_phase, k_piece = jax.random.split(key, 4)
    value = draw_constant(k_const, level, dtype)
    freq = jax.random.uniform(k_freq, (3,), dtype, 0.0, 1.0) * (jnp.asarray(f_max, dtype) - f_min) + jnp.asarray(f_min, dtype)
    phase = jax.random.uniform(k_phase, (3,), dtype, 0.0, 2 * jnp.pi)
    return Disturbance(
        level=level,
        value=value,
        freq=freq,
        phase=phase,
        key=jax.random.key_data(k_piece),
        hold=jnp.asarray(hold, dtype),
        model=model,
    )


def disturbance_fn(d: Disturbance, t_sample: Any) -> Callable[[Any], jax.Array]:
    """The disturbance over the control period that starts at ``t_sample`` [s], as a
    function of time (evaluated at the RK4 stages)."""
    if d.model == "none":
        zero = jnp.zeros_like(d.value)
        return lambda t: zero
    if d.model == "constant":
        return lambda t: d.value
    if d.model == "piecewise":
        piece = jnp.floor(t_sample / d.hold + 1e-6).astype(jnp.int32)
        key = jax.random.fold_in(jax.random.wrap_key_data(d.key), piece)
        value = draw_constant(key, d.level, d.value.dtype)
        return lambda t: value
    # sinusoid
    two_pi = jnp.asarray(2 * jnp.pi, d.value.dtype)
    return lambda t: d.level * jnp.sin(two_pi * d.freq * t + d.phase)
