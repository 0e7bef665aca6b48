"""A sigma-delta tracking law: a continuous demand turned into fan commands in {-1, 0, +1}.

The demand is the ``continuous`` baseline's: the cascade's surfaces s1 (15) and s_theta (27)
(with the orientation reference (20)-(21)) through a boundary layer, plus the flat feedforward,

    u1 = u1r cos(theta - theta_r) - U1 sat(s1 / width1),   u2 = u2r - U2 sat(s_theta / width2),

turned into the two fans' force demands (the inverse of u1 = (Fs + Fp)/m, u2 = (Fs - Fp) l/J),
each as a command demand ``d`` in [-1, 1] (``F / F_fwd`` forward, ``F / F_rev`` reverse).  Each
fan's demand goes through a first-order sigma-delta (error-feedback) quantiser with three levels:

    v = d + a,   q = clip(round(v), -1, 1),   a' = clip(v - q, -1, 1),

so the running sum of ``q`` follows the running sum of ``d`` within one command: the applied
force equals the demand on average over a few samples.  The accumulators ``a`` (one per fan) are
the law's memory.  Each gain is a study key ``controller_gains.NAME``.  No smoothed variant: the
worst-case search's gradient method refuses it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import jax
import jax.numpy as jnp

from hovercraft_jax.core.checks import Interval, param, validate_fields
from hovercraft_jax.core.feasibility import fan_forces_needed
from hovercraft_jax.core.reference import wrap
from hovercraft_jax.core.trig import cos, sin, sincos

POSITIVE = Interval(0.0)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class SigmaDeltaGains:
    """Gains of the sigma-delta law: the cascade's lam [1/s], k [s/m], lam_theta [1/s] and
    theta_max [rad], and the boundary-layer widths of the demand width1 [m/s], width2 [rad/s]."""

    lam: Any = param(1.0, POSITIVE, doc="position-loop gain [1/s] (13)")
    k: Any = param(1.0, POSITIVE, doc="orientation-reference gain [s/m] (20)")
    lam_theta: Any = param(6.0, POSITIVE, doc="orientation-loop gain [1/s] (27)")
    width1: Any = param(0.05, POSITIVE, doc="boundary layer of s1 [m/s]")
    width2: Any = param(0.133, POSITIVE, doc="boundary layer of s_theta [rad/s]")
    theta_max: Any = param(math.pi / 2, Interval(0.0, math.pi / 2 + 1e-6), doc="saturation of (20) [rad]")

    def __post_init__(self) -> None:
        validate_fields(self, "controller_gains")


def sigma_delta(d: Any, a: Any) -> tuple[jax.Array, jax.Array]:
    """One step of the three-level error-feedback quantiser: commands in {-1, 0, 1}, accumulators."""
    v = d + a
    q = jnp.clip(jnp.round(v), -1.0, 1.0)
    return q, jnp.clip(v - q, -1.0, 1.0)


@dataclass(frozen=True)
class SigmaDelta:
    """The sigma-delta law (module docstring); memory: the two fans' accumulators (2,)."""

    name: ClassVar[str] = "sigma-delta"
    discrete: ClassVar[bool] = True
    gains_type: ClassVar[type] = SigmaDeltaGains

    def init_memory(self, dtype: Any) -> jax.Array:
        """Empty accumulators."""
        return jnp.zeros((2,), dtype)

    def control(self, measurement: Any, reference: Any, gains: SigmaDeltaGains, model: Any, memory: Any) -> Any:
        """Commands (2,) in {-1, 0, 1}, the accumulators and the demand as signals."""
        pose, vel = measurement.pose, measurement.vel
        th = pose[2]
        s, c = sincos(th)
        e = pose[0:2] - reference.p
        de = vel[0:2] - reference.dp
        sv = de + gains.lam * e
        s1 = c * sv[0] + s * sv[1]
        s2 = -s * sv[0] + c * sv[1]
        sgn = jnp.where(reference.u1r >= 0, 1.0, -1.0).astype(s1.dtype)
        ks2 = gains.k * s2
        theta_d = reference.theta_r - sgn * jnp.clip(ks2, -gains.theta_max, gains.theta_max)
        omega = vel[2]
        ds2 = reference.u1r * sin(th - reference.theta_r) + (gains.lam - model.beta) * (-s * de[0] + c * de[1])
        ds2 = ds2 - omega * s1
        unsat = (jnp.abs(ks2) < gains.theta_max).astype(s1.dtype)
        theta_err = wrap(th - theta_d)
        s_theta = (omega - (reference.dtheta_r - sgn * gains.k * ds2 * unsat)) + gains.lam_theta * theta_err
        a1 = -jnp.clip(s1 / gains.width1, -1.0, 1.0)
        a2 = -jnp.clip(s_theta / gains.width2, -1.0, 1.0)
        U1 = jnp.where(a1 > 0, model.U1_fwd, model.U1_rev)
        u1 = reference.u1r * cos(th - reference.theta_r) + a1 * U1
        u2 = reference.u2r + a2 * model.U2
        F = jnp.stack(fan_forces_needed(u1, u2, model))
        d = jnp.clip(jnp.where(F > 0, F / model.F_fwd, F / model.F_rev), -1.0, 1.0)
        cmd, acc = sigma_delta(d, memory)
        signals = {"theta_d": theta_d, "theta_err": theta_err, "demand_s": d[0], "demand_p": d[1]}
        return cmd, acc, signals


law = SigmaDelta()
