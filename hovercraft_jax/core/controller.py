"""The discrete cascade controller (MODEL.md §3-5, eqs. 11-34).

The position loop decides the sign of the force u1 from s1 (19); the orientation
loop the sign of the torque u2 from s_theta (30).  Both signs go through a
hysteresis ``sgn_eps`` whose held value is controller memory carried in the
simulation state.  The controller evaluates everything on the *measured* state and
on its own model of the vehicle (the nominal parameters), not on the true plant.
The baseline (continuous / nearest-action) controllers built on its signals are in
:mod:`hovercraft_jax.core.baselines`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp

from .params import Gains, VehicleParams
from .reference import FlatReference, wrap
from .trig import sin, sincos

__all__ = [
    "hysteresis_sign",
    "smooth_hysteresis_sign",
    "ControlOutput",
    "cascade_control",
    "velocity_estimate",
]


def hysteresis_sign(s: Any, eps: Any, held: Any) -> jax.Array:
    """``sgn_eps(s)`` of (19)/(30): +1 if s > eps, -1 if s < -eps, else the held sign.

    A held value of 0 means "no decision yet" (first sample): inside the band the
    plain sign of ``s`` is taken (+1 at s = 0).

    Outside the band ``|s| <= eps`` the sign of ``s``; inside it the held sign:

    ```pycon
    >>> import jax.numpy as jnp
    >>> from hovercraft_jax import hysteresis_sign
    >>> s = jnp.asarray([0.3, 0.05, -0.05, -0.3])
    >>> hysteresis_sign(s, 0.1, jnp.ones_like(s)).tolist(), hysteresis_sign(s, 0.1, -jnp.ones_like(s)).tolist()
    ([1.0, 1.0, 1.0, -1.0], [1.0, -1.0, -1.0, -1.0])

    ```
    """
    one = jnp.ones_like(s)
    inside = jnp.where(held == 0, jnp.where(s >= 0, one, -one), held)
    return jnp.where(s > eps, one, jnp.where(s < -eps, -one, inside))


def smooth_hysteresis_sign(s: Any, eps: Any, held: Any, width: Any) -> jax.Array:
    """The smoothed ``sgn_eps`` of the surrogate loop: ``tanh((s + eps held) / width)``.

    For a held sign ``h = +-1`` the hysteresis of (19)/(30) is ``sign(s + eps h)`` (it leaves
    ``h`` only once ``s`` crosses ``-eps h``), and for ``h = 0`` it is ``sign(s)``; so as
    ``width -> 0`` this tends to :func:`hysteresis_sign` wherever ``s != -eps h``.  ``held``
    may be any value in [-1, 1] (the smoothed memory); ``width`` [units of s] > 0.
    """
    return jnp.tanh((s + eps * held) / width)


def velocity_estimate(meas: jax.Array, prev_pose: jax.Array, Ts: Any, mode: str) -> jax.Array:
    """Velocities used by the controller [m/s, m/s, rad/s].

    ``"state"``: the measured velocities of X-hat.  ``"fd"``: finite differences of
    measured pose, ``v = (p_k - p_{k-1})/Ts``, ``omega = wrap(theta_k - theta_{k-1})/Ts``.
    """
    if mode == "state":
        return meas[3:6]
    dp = (meas[0:2] - prev_pose[0:2]) / Ts
    dth = wrap(meas[2] - prev_pose[2]) / Ts
    return jnp.concatenate([dp, dth[None]])


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ControlOutput:
    """Signs chosen at one sample and the internal signals that led to them.

    sig1 = sgn_eps(s1) and sig2 = sgn_eps_theta(s_theta) (memory for the next sample);
    sign_u1 = -sig1 (19), sign_u2 = -sig2 (30); s1, s2 [m/s]; s_theta [rad/s];
    theta_d [rad], dtheta_d [rad/s] (20)-(21); theta_err = wrap(theta - theta_d) (22).
    """

    sig1: jax.Array
    sig2: jax.Array
    sign_u1: jax.Array
    sign_u2: jax.Array
    s1: jax.Array
    s2: jax.Array
    s_theta: jax.Array
    theta_d: jax.Array
    dtheta_d: jax.Array
    theta_err: jax.Array


def cascade_control(
    pose: jax.Array,
    vel: jax.Array,
    ref: FlatReference,
    gains: Gains,
    model: VehicleParams,
    held1: Any,
    held2: Any,
    width: Any = None,
) -> ControlOutput:
    """Evaluate (11)-(30) on the measured pose ``(x, y, theta)`` and velocity ``(vx, vy, omega)``.

    ``width`` (``None``: the true law): the smoothed surrogate of the worst-case search,
    each hysteresis sign replaced by :func:`smooth_hysteresis_sign` and the indicator
    ``|k s2| < theta_max`` of (21) by ``sigmoid((theta_max - |k s2|) / width)``."""
    th = pose[2]
    s, c = sincos(th)
    e = pose[0:2] - ref.p  # (11)
    de = vel[0:2] - ref.dp  # (11)
    sv = de + gains.lam * e  # (13)
    s1 = c * sv[0] + s * sv[1]  # (15)
    s2 = -s * sv[0] + c * sv[1]  # (15)
    if width is None:
        sig1 = hysteresis_sign(s1, gains.eps, held1)  # (19): u1 = -U1 sgn_eps(s1)
    else:
        sig1 = smooth_hysteresis_sign(s1, gains.eps, held1, width)

    sgn_u1r = jnp.where(ref.u1r >= 0, 1.0, -1.0).astype(s1.dtype)
    ks2 = gains.k * s2
    theta_d = ref.theta_r - sgn_u1r * jnp.clip(ks2, -gains.theta_max, gains.theta_max)  # (20)
    omega = vel[2]
    ds2 = (
        ref.u1r * sin(th - ref.theta_r) + (gains.lam - model.beta) * (-s * de[0] + c * de[1]) - omega * s1
    )  # (17), delta = 0
    if width is None:
        unsat = (jnp.abs(ks2) < gains.theta_max).astype(s1.dtype)
    else:
        unsat = jax.nn.sigmoid((gains.theta_max - jnp.abs(ks2)) / width)
    dtheta_d = ref.dtheta_r - sgn_u1r * gains.k * ds2 * unsat  # (21)
    theta_err = wrap(th - theta_d)  # (22)
    s_theta = (omega - dtheta_d) + gains.lam_theta * theta_err  # (27)
    if width is None:
        sig2 = hysteresis_sign(s_theta, gains.eps_theta, held2)  # (30): u2 = -U2 sgn_eps(s_theta)
    else:
        sig2 = smooth_hysteresis_sign(s_theta, gains.eps_theta, held2, width)
    return ControlOutput(
        sig1=sig1,
        sig2=sig2,
        sign_u1=-sig1,
        sign_u2=-sig2,
        s1=s1,
        s2=s2,
        s_theta=s_theta,
        theta_d=theta_d,
        dtheta_d=dtheta_d,
        theta_err=theta_err,
    )
