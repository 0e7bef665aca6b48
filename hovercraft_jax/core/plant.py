"""The vehicle: ODE (1)-(6), the fan selection of Table 2, and fixed-step RK4.

State ``X = (x, y, theta, vx, vy, omega)`` in the inertial frame (m, rad, m/s, rad/s).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp

from .params import VehicleParams
from .trig import sincos

__all__ = [
    "Actuator",
    "fan_commands",
    "smooth_fan_commands",
    "fan_forces",
    "table2",
    "normalised_inputs",
    "lagged_force",
    "dynamics",
    "rk4_step",
    "integrate",
    "integrate_inputs",
]


def fan_commands(sign_u1: Any, sign_u2: Any) -> tuple[jax.Array, jax.Array]:
    """Fan states ``(cs, cp)`` in {-1, 0, +1} for the signs of u1 and u2 (MODEL.md Table 2).

    One fan at a time: (+,+) starboard forward, (+,-) port forward,
    (-,+) port reverse, (-,-) starboard reverse.
    """
    pos1 = sign_u1 > 0
    pos2 = sign_u2 > 0
    one = jnp.ones_like(jnp.asarray(sign_u1, jnp.result_type(float)))
    zero = jnp.zeros_like(one)
    cs = jnp.where(pos1, jnp.where(pos2, one, zero), jnp.where(pos2, zero, -one))
    cp = jnp.where(pos1, jnp.where(pos2, zero, one), jnp.where(pos2, -one, zero))
    return cs, cp


def smooth_fan_commands(sign_u1: Any, sign_u2: Any) -> tuple[jax.Array, jax.Array]:
    """The interpolation of Table 2 used by the smoothed surrogate loop:
    ``cs = (a + b) / 2``, ``cp = (a - b) / 2`` for ``a = sign_u1``, ``b = sign_u2`` in [-1, 1].

    On the four corners ``a, b = +-1`` it is :func:`fan_commands` exactly (one fan at a
    time, the signs of Table 2); in between it is bilinear (linear in each sign)."""
    a = jnp.asarray(sign_u1)
    b = jnp.asarray(sign_u2)
    return (a + b) / 2, (a - b) / 2


def fan_forces(cs: Any, cp: Any, vehicle: VehicleParams) -> tuple[jax.Array, jax.Array]:
    """Fan forces [N] for fan commands in [-1, 1]: ``c F_fwd`` forward, ``c F_rev`` reverse."""
    Fs = jnp.where(cs > 0, cs * vehicle.F_fwd, cs * vehicle.F_rev)
    Fp = jnp.where(cp > 0, cp * vehicle.F_fwd, cp * vehicle.F_rev)
    return Fs, Fp


def table2(sign_u1: Any, sign_u2: Any, vehicle: VehicleParams) -> tuple[jax.Array, jax.Array]:
    """Fan forces ``(Fs, Fp)`` [N] for the signs of u1 and u2 (MODEL.md Table 2).

    Both signs positive: the starboard fan forward at full thrust ``F_fwd``; thrust positive and
    turning negative: the port fan instead; both negative: the starboard fan in reverse:

    ```pycon
    >>> from hovercraft_jax import VehicleParams, table2
    >>> [[round(float(f), 3) for f in table2(s1, s2, VehicleParams())] for s1, s2 in [(1, 1), (1, -1), (-1, -1)]]
    [[0.4, 0.0], [0.0, 0.4], [-0.4, 0.0]]

    ```
    """
    return fan_forces(*fan_commands(sign_u1, sign_u2), vehicle)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Actuator:
    """Fan non-idealities (paper Sec. 7.2): each fan's force follows its command
    through a first-order lag of time constant ``tau`` [s] (when ``lag``), scaled by a
    thrust-magnitude factor ``gain_s``/``gain_p``; ``delay`` whole samples of command
    delay (static, 0 or 1).  The default is the ideal actuator of (1)-(6)."""

    tau: Any = 0.0
    gain_s: Any = 1.0
    gain_p: Any = 1.0
    lag: bool = field(default=False, metadata={"static": True})
    delay: int = field(default=0, metadata={"static": True})


def lagged_force(F_cmd: Any, F0: Any, tau: Any, dt: Any) -> jax.Array:
    """Fan force [N] ``dt`` [s] into a hold period of the fan lag ``F' = (F_cmd - F)/tau``
    (paper Sec. 7.2), solved exactly from ``F0`` at the period's start."""
    return F_cmd + (F0 - F_cmd) * jnp.exp(-dt / tau)


def normalised_inputs(Fs: Any, Fp: Any, vehicle: VehicleParams) -> tuple[jax.Array, jax.Array]:
    """``u1 = (Fs+Fp)/m`` [m/s^2], ``u2 = (Fs-Fp) l/J`` [rad/s^2] (MODEL.md §1)."""
    return (Fs + Fp) / vehicle.m, (Fs - Fp) * vehicle.l / vehicle.J


def dynamics(X: jax.Array, u1: Any, u2: Any, delta: jax.Array, vehicle: VehicleParams) -> jax.Array:
    """Right-hand side of (1)-(6); ``delta = (dx, dy, dtheta)`` [m/s^2, m/s^2, rad/s^2]."""
    _, _, th, vx, vy, om = X[0], X[1], X[2], X[3], X[4], X[5]
    beta, gamma = vehicle.beta, vehicle.gamma
    s, c = sincos(th)
    return jnp.stack(
        [
            vx,  # (1)
            vy,  # (2)
            om,  # (3)
            -beta * vx + u1 * c + delta[0],  # (4)
            -beta * vy + u1 * s + delta[1],  # (5)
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


def _materialise(values: Any) -> Any:
    """Identity that XLA may not fuse across: the values are computed once and stored,
    instead of being recomputed inside every consumer kernel (XLA:CPU's fusion copies
    a shared elementwise chain into each consumer)."""
    return jax.lax.optimization_barrier(values)


def integrate_inputs(
    X: jax.Array,
    u_fn: Callable[[Any], tuple[Any, Any]],
    delta_fn: Callable[[Any], jax.Array],
    vehicle: VehicleParams,
    t0: Any,
    Ts: Any,
    substeps: int,
) -> jax.Array:
    """Advance ``X`` over one control period ``Ts`` with ``substeps`` RK4 steps, with
    inputs ``u_fn(t) = (u1, u2)`` and disturbance ``delta_fn(t)`` evaluated at each stage.

    The result is ``substeps`` times :func:`rk4_step` of :func:`dynamics` (the same
    floating-point operations in the same order; XLA's fused multiply-add contraction
    may still round the last bit differently), but organised for speed: the yaw pair
    (theta, omega) does not depend on the trigonometry, so it is integrated first
    through every stage; cos and sin of all ``4 * substeps`` stage headings are then
    taken in one array operation; the planar part (x, y, vx, vy) follows with those
    values.  Written on components, so a batch (``vmap``) works on contiguous
    per-component vectors and XLA cannot split the shared RK4 chain into one kernel
    per state component that recomputes the sin/cos (see results/benchmarks.md).
    """
    h = Ts / substeps
    beta, gamma = vehicle.beta, vehicle.gamma
    x, y, th, vx, vy, om = (X[i] for i in range(6))

    def comb(a: Any, k: list) -> Any:  # the RK4 combination of the four stage slopes
        return a + (h / 6) * (k[0] + 2 * k[1] + 2 * k[2] + k[3])

    times = []
    for i in range(substeps):  # substeps is static and small: unrolled
        ti = t0 + i * h
        times += [ti, ti + h / 2, ti + h / 2, ti + h]
    inputs = [u_fn(tt) for tt in times]
    deltas = [delta_fn(tt) for tt in times]
    # pass 1: theta, omega (eqs. 3, 6) and the stage headings
    stage_th = []
    for i in range(substeps):
        j = 4 * i
        k_th, k_om = [], []
        th_s, om_s = th, om
        for q in range(4):
            stage_th.append(th_s)
            k_th.append(om_s)  # (3)
            k_om.append(-gamma * om_s + inputs[j + q][1] + deltas[j + q][2])  # (6)
            if q < 3:
                step_h = h / 2 if q < 2 else h
                th_s = th + step_h * k_th[-1]
                om_s = om + step_h * k_om[-1]
        th, om = _materialise((comb(th, k_th), comb(om, k_om)))
    angles = jnp.stack(stage_th)
    sin_all, cos_all = sincos(angles)  # vectorised (core.trig)
    # pass 2: x, y, vx, vy (eqs. 1, 2, 4, 5) with the stage headings' cos and sin
    for i in range(substeps):
        j = 4 * i
        kx, ky, kvx, kvy = [], [], [], []
        vx_s, vy_s = vx, vy  # a stage's x and y enter no slope: only vx and vy are carried
        for q in range(4):
            u1 = inputs[j + q][0]
            dl = deltas[j + q]
            kx.append(vx_s)  # (1)
            ky.append(vy_s)  # (2)
            kvx.append(-beta * vx_s + u1 * cos_all[j + q] + dl[0])  # (4)
            kvy.append(-beta * vy_s + u1 * sin_all[j + q] + dl[1])  # (5)
            if q < 3:
                step_h = h / 2 if q < 2 else h
                vx_s = vx + step_h * kvx[-1]
                vy_s = vy + step_h * kvy[-1]
        x, y, vx, vy = _materialise((comb(x, kx), comb(y, ky), comb(vx, kvx), comb(vy, kvy)))
    return jnp.stack([x, y, th, vx, vy, om])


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
    """Advance ``X`` over one zero-order-hold period ``Ts`` with ``substeps`` RK4 steps
    and inputs held at ``(u1, u2)``; ``delta_fn(t)`` gives the disturbance at each stage."""
    return integrate_inputs(X, lambda t: (u1, u2), delta_fn, vehicle, t0, Ts, substeps)
