"""The discrete cascade controller (MODEL.md §3-5, eqs. 11-34).

The position loop decides the sign of the force u1 from s1 (19); the orientation
loop the sign of the torque u2 from s_theta (30).  Both signs go through a
hysteresis ``sgn_eps`` whose held value is controller memory carried in the
simulation state.  The controller evaluates everything on the *measured* state and
on its own model of the vehicle (the nominal parameters), not on the true plant.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp

from .params import Gains, VehicleParams
from .reference import FlatReference, wrap

__all__ = [
    "hysteresis_sign",
    "ControlOutput",
    "cascade_control",
    "velocity_estimate",
    "BASELINE_MODES",
    "baseline_widths",
    "baseline_inputs",
    "nearest_action",
    "ideal_commands",
    "baseline_commands",
]


def hysteresis_sign(s: Any, eps: Any, held: Any) -> jax.Array:
    """``sgn_eps(s)`` of (19)/(30): +1 if s > eps, -1 if s < -eps, else the held sign.

    A held value of 0 means "no decision yet" (first sample): inside the band the
    plain sign of ``s`` is taken (+1 at s = 0).
    """
    one = jnp.ones_like(s)
    inside = jnp.where(held == 0, jnp.where(s >= 0, one, -one), held)
    return jnp.where(s > eps, one, jnp.where(s < -eps, -one, inside))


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
) -> ControlOutput:
    """Evaluate (11)-(30) on the measured pose ``(x, y, theta)`` and velocity ``(vx, vy, omega)``."""
    th = pose[2]
    c, s = jnp.cos(th), jnp.sin(th)
    e = pose[0:2] - ref.p  # (11)
    de = vel[0:2] - ref.dp  # (11)
    sv = de + gains.lam * e  # (13)
    s1 = c * sv[0] + s * sv[1]  # (15)
    s2 = -s * sv[0] + c * sv[1]  # (15)
    sig1 = hysteresis_sign(s1, gains.eps, held1)  # (19): u1 = -U1 sgn_eps(s1)

    sgn_u1r = jnp.where(ref.u1r >= 0, 1.0, -1.0).astype(s1.dtype)
    ks2 = gains.k * s2
    theta_d = ref.theta_r - sgn_u1r * jnp.clip(ks2, -gains.theta_max, gains.theta_max)  # (20)
    omega = vel[2]
    ds2 = (
        ref.u1r * jnp.sin(th - ref.theta_r) + (gains.lam - model.beta) * (-s * de[0] + c * de[1]) - omega * s1
    )  # (17), delta = 0
    unsat = (jnp.abs(ks2) < gains.theta_max).astype(s1.dtype)
    dtheta_d = ref.dtheta_r - sgn_u1r * gains.k * ds2 * unsat  # (21)
    theta_err = wrap(th - theta_d)  # (22)
    s_theta = (omega - dtheta_d) + gains.lam_theta * theta_err  # (27)
    sig2 = hysteresis_sign(s_theta, gains.eps_theta, held2)  # (30): u2 = -U2 sgn_eps(s_theta)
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


# ----------------------------------------------------------------------------- baselines

#: the baseline controllers (``RunSettings.controller`` other than ``"paper"``)
BASELINE_MODES = ("nearest", "continuous")


def _mag(sign_pos: Any, fwd: Any, rev: Any) -> jax.Array:
    return jnp.where(sign_pos, fwd, rev)


def baseline_widths(gains: Gains, model: VehicleParams, Ts: Any = 0.04) -> tuple[jax.Array, jax.Array]:
    """Boundary-layer widths ``(eps1, eps2)`` of the continuous law [m/s, rad/s].

    ``eps1 = max(eps, U1 Ts)``, ``eps2 = max(eps_theta, U2 Ts)``: the hysteresis
    half-widths of (19)/(30), widened where needed so that the sampled linear zone is
    stable.  Inside the layer ``s' ~ u = -(U/eps) s`` is (nearly) an integrator, whose
    zero-order-hold loop has the pole ``1 - (U/eps) Ts``; ``eps >= U Ts`` keeps it in
    [0, 1) (deadbeat at equality).  At the defaults ``eps1 = 0.05`` (U1 Ts = 0.02) and
    ``eps2 = U2 Ts = 0.133`` (eps_theta = 0.05 would give the pole -1.67: a limit cycle).
    """
    U1 = jnp.minimum(model.F_fwd, model.F_rev) / model.m
    U2 = jnp.minimum(model.F_fwd, model.F_rev) * model.l / model.J
    return jnp.maximum(gains.eps, U1 * Ts), jnp.maximum(gains.eps_theta, U2 * Ts)


def baseline_inputs(
    out: ControlOutput, ref: FlatReference, gains: Gains, model: VehicleParams, Ts: Any = 0.04
) -> tuple[jax.Array, jax.Array]:
    """The continuous counterpart of (19) and (30) [m/s^2, rad/s^2]:

    ``u1 = u1r cos(theta - theta_r) - U1 sat(s1/eps1)``,  ``u2 = u2r - U2 sat(s_theta/eps2)``,
    ``sat(z) = clip(z, -1, 1)``: the boundary-layer version of the sliding-mode sign
    laws plus the flat reference inputs (8)-(9) as feedforward (the equivalent control
    that the paper's chattering sign supplies on average; without it the linear layer
    leaves an offset ``s1 ~ eps1 u1r/U1``).  ``U1 = F_fwd/m`` pushing forward and
    ``F_rev/m`` backward, ``U2 = min(F_fwd, F_rev) l/J`` (the Table 2 magnitudes);
    widths from :func:`baseline_widths`.  theta is rebuilt as ``theta_d + theta_err``.
    """
    eps1, eps2 = baseline_widths(gains, model, Ts)
    a1 = -jnp.clip(out.s1 / eps1, -1.0, 1.0)
    a2 = -jnp.clip(out.s_theta / eps2, -1.0, 1.0)
    U1 = _mag(a1 > 0, model.U1_fwd, model.U1_rev)
    U2 = jnp.minimum(model.F_fwd, model.F_rev) * model.l / model.J
    ff1 = ref.u1r * jnp.cos(out.theta_d + out.theta_err - ref.theta_r)
    return ff1 + a1 * U1, ref.u2r + a2 * U2


def _norm_scales(model: VehicleParams) -> tuple[jax.Array, jax.Array]:
    """Axis scales of the "nearest" metric: ``U1 = F_fwd/m``, ``U2 = F_fwd l/J``."""
    return model.F_fwd / model.m, model.F_fwd * model.l / model.J


def nearest_action(u1: Any, u2: Any, model: VehicleParams) -> tuple[jax.Array, jax.Array]:
    """Fan commands ``(cs, cp)`` in {-1, 0, 1} of the one of the nine fan combinations whose
    ``(u1, u2)`` is nearest to the given one in the normalised metric
    ``(du1/U1)^2 + (du2/U2)^2`` (``U1 = F_fwd/m``, ``U2 = F_fwd l/J``); ties go to the
    first of the candidates in the order cs, cp = -1, 0, 1 (row-major)."""
    u1 = jnp.asarray(u1)
    dtype = jnp.result_type(u1, jnp.asarray(u2), float)
    c = jnp.asarray([-1.0, 0.0, 1.0], dtype)
    cs = jnp.repeat(c, 3)
    cp = jnp.tile(c, 3)
    Fs = jnp.where(cs > 0, cs * model.F_fwd, cs * model.F_rev)
    Fp = jnp.where(cp > 0, cp * model.F_fwd, cp * model.F_rev)
    U1, U2 = _norm_scales(model)
    a = (Fs + Fp) / model.m / U1
    b = (Fs - Fp) * model.l / model.J / U2
    d = (a - jnp.asarray(u1, dtype)[..., None] / U1) ** 2 + (b - jnp.asarray(u2, dtype)[..., None] / U2) ** 2
    j = jnp.argmin(d, axis=-1)
    return cs[j], cp[j]


def ideal_commands(u1: Any, u2: Any, model: VehicleParams) -> tuple[jax.Array, jax.Array]:
    """Fan commands in [-1, 1] whose forces produce ``(u1, u2)`` exactly on ``model``
    (``Fs = (m u1 + J u2/l)/2``, ``Fp = (m u1 - J u2/l)/2``), each force clipped to
    ``[-F_rev, F_fwd]``; command ``F/F_fwd`` forward, ``F/F_rev`` reverse."""
    a = model.m * u1
    b = model.J * u2 / model.l
    Fs = jnp.clip((a + b) / 2, -model.F_rev, model.F_fwd)
    Fp = jnp.clip((a - b) / 2, -model.F_rev, model.F_fwd)
    cs = jnp.where(Fs > 0, Fs / model.F_fwd, Fs / model.F_rev)
    cp = jnp.where(Fp > 0, Fp / model.F_fwd, Fp / model.F_rev)
    return cs, cp


def baseline_commands(
    out: ControlOutput, ref: FlatReference, gains: Gains, model: VehicleParams, mode: str, Ts: Any = 0.04
) -> tuple[jax.Array, jax.Array]:
    """Fan commands ``(cs, cp)`` in [-1, 1] of a baseline controller (see
    :func:`baseline_inputs` for the law, evaluated on the s1, s_theta, theta_d of the
    cascade (11)-(27) and on the flat reference ``ref``):

    - ``"nearest"``: the nearest of the nine fan combinations (:func:`nearest_action`),
      the strategy of the paper's refs. [22, 23]: cs, cp in {-1, 0, 1};
    - ``"continuous"``: ideal unquantised thrust (:func:`ideal_commands`), the upper reference.

    ``Ts`` [s] sets the widths of :func:`baseline_widths` (:func:`hovercraft_jax.simulate.step`
    passes the run's control period).
    """
    u1, u2 = baseline_inputs(out, ref, gains, model, Ts)
    if mode == "nearest":
        return nearest_action(u1, u2, model)
    if mode == "continuous":
        return ideal_commands(u1, u2, model)
    raise ValueError(f"run.controller: got {mode!r}; allowed: paper, {', '.join(BASELINE_MODES)}")
