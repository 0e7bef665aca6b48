"""Small builders shared by the tests."""

import jax
import jax.numpy as jnp
import numpy as np

from hovercraft_jax import (
    DisturbanceSettings,
    Gains,
    RunSettings,
    Scenario,
    VehicleParams,
    draw_disturbance,
    simulate_batch,
)
from hovercraft_jax.core import broadcast_tree


def batch_run(X0, *, reference, gains=None, vehicle=None, run=None, noise=0.0, level=0.0, model="constant", seed=0):
    """Simulate ``len(X0)`` vehicles with shared parameters; returns the StepOutput."""
    X0 = np.asarray(X0, dtype=float)
    n = X0.shape[0]
    vehicle = vehicle or VehicleParams()
    gains = gains or Gains()
    run = run or RunSettings()
    keys = jax.random.split(jax.random.key(seed), n)
    dist = jax.vmap(lambda k: draw_disturbance(k, DisturbanceSettings(level=level, model=model)))(keys)
    sc = Scenario(
        vehicle=broadcast_tree(vehicle, n),
        model=vehicle,
        gains=broadcast_tree(gains, n),
        reference=reference,
        run=run,
        noise=jnp.broadcast_to(jnp.asarray(noise, float), (6,)),
        disturbance=dist,
    )
    return simulate_batch(jax.random.split(jax.random.key(seed + 1), n), X0, sc)


def position_error(out):
    return np.linalg.norm(np.asarray(out.X[..., :2] - out.p_ref), axis=-1)
