"""The vehicle: ODE (1)-(6), the fan selection of Table 2, and fixed-step RK4.

State ``X = (x, y, theta, vx, vy, omega)`` in the inertial frame (m, rad, m/s, rad/s).
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp

from .params import VehicleParams

__all__ = ["table2", "normalised_inputs", "dynamics", "rk4_step", "integrate"]


def table2(sign_u1: Any, sign_u2: Any, vehicle: VehicleParams) -> tuple[jax.Array, jax.Array]:
    """Fan forces ``(Fs, Fp)`` [N] for the signs of u1 and u2 (MODEL.md Table 2).

    One fan at a time: (+,+) starboard forward, (+,-) port forward,
    (-,+) port reverse, (-,-) starboard reverse.
    """
    pos1 = sign_u1 > 0
    pos2 = sign_u2 > 0
    zero = jnp.zeros_like(jnp.asarray(vehicle.F_fwd))
    Fs = jnp.where(pos1, jnp.where(pos2, vehicle.F_fwd, zero), jnp.where(pos2, zero, -vehicle.F_rev))
    Fp = jnp.where(pos1, jnp.where(pos2, zero, vehicle.F_fwd), jnp.where(pos2, -vehicle.F_rev, zero))
    return Fs, Fp


def normalised_inputs(Fs: Any, Fp: Any, vehicle: VehicleParams) -> tuple[jax.Array, jax.Array]:
    """``u1 = (Fs+Fp)/m`` [m/s^2], ``u2 = (Fs-Fp) l/J`` [rad/s^2] (MODEL.md §1)."""
    return (Fs + Fp) / vehicle.m, (Fs - Fp) * vehicle.l / vehicle.J


def dynamics(X: jax.Array, u1: Any, u2: Any, delta: jax.Array, vehicle: VehicleParams) -> jax.Array:
    """Right-hand side of (1)-(6); ``delta = (dx, dy, dtheta)`` [m/s^2, m/s^2, rad/s^2]."""
    _, _, th, vx, vy, om = X[0], X[1], X[2], X[3], X[4], X[5]
    beta, gamma = vehicle.beta, vehicle.gamma
    return jnp.stack(
        [
            vx,  # (1)
            vy,  # (2)
            om,  # (3)
            -beta * vx + u1 * jnp.cos(th) + delta[0],  # (4)
            -beta * vy + u1 * jnp.sin(th) + delta[1],  # (5)
            -gamma * om + u2 + delta[2],  # (6)
        ]
    )


def rk4_step(f: Callable[[Any, jax.Array], jax.Array], t: Any, x: jax.Array, h: Any) -> jax.Array:
    """One classical fourth-order Runge-Kutta step of ``x' = f(t, x)``."""
    k1 = f(t, x)
    k2 = f(t + h / 2, x + (h / 2) * k1)
    k3 = f(t + h / 2, x + (h / 2) * k2)
    k4 = f(t + h, x + h * k3)
    return x + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)


def integrate(
    X: jax.Array,
    u1: Any,
    u2: Any,
    delta_fn: Callable[[Any], jax.Array],
    vehicle: VehicleParams,
    t0: Any,
    Ts: Any,
    substeps: int,
) -> jax.Array:
    """Advance ``X`` over one zero-order-hold period ``Ts`` with ``substeps`` RK4 steps.

    ``delta_fn(t)`` gives the disturbance at time ``t`` (evaluated at each RK4 stage).
    """
    h = Ts / substeps

    def f(t: Any, x: jax.Array) -> jax.Array:
        return dynamics(x, u1, u2, delta_fn(t), vehicle)

    for i in range(substeps):  # substeps is static and small: unrolled
        X = rk4_step(f, t0 + i * h, X, h)
    return X
