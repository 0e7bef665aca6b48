"""The paper's cascade law (11)-(30) written as a plugin, from public helpers only.

It imports nothing from ``hovercraft_jax.core.controller``: the sliding surfaces (13)-(15), the
orientation reference (20)-(21), the orientation surface (27), the hysteresis signs (19)/(30)
and Table 2 are written out here on the public trigonometry, angle wrap and fan-table helpers,
in the same floating-point operations as the built-in law, so a sweep with
``controller = "paper_law:law"`` gives the bytes of ``controller = "paper"`` (the tests check it).
It uses the paper's :class:`~hovercraft_jax.core.params.Gains`, so it takes the ``gains.*`` keys.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import jax
import jax.numpy as jnp

from hovercraft_jax.core.params import Gains
from hovercraft_jax.core.plant import fan_commands
from hovercraft_jax.core.reference import wrap
from hovercraft_jax.core.trig import sin, sincos


def hysteresis(s: Any, eps: Any, held: Any) -> jax.Array:
    """+1 above ``eps``, -1 below ``-eps``, else the held sign (its plain sign before any)."""
    one = jnp.ones_like(s)
    inside = jnp.where(held == 0, jnp.where(s >= 0, one, -one), held)
    return jnp.where(s > eps, one, jnp.where(s < -eps, -one, inside))


@dataclass(frozen=True)
class PaperLaw:
    """Signs of force and torque from the cascade's surfaces; memory: the held signs."""

    name: ClassVar[str] = "paper (plugin)"
    discrete: ClassVar[bool] = True
    gains_type: ClassVar[type] = Gains

    def init_memory(self, dtype: Any) -> tuple[jax.Array, jax.Array]:
        """Both held signs 0: no decision yet."""
        zero = jnp.zeros((), dtype)
        return (zero, zero)

    def control(self, measurement: Any, reference: Any, gains: Gains, model: Any, memory: Any) -> Any:
        """One sample of (11)-(30) and Table 2: commands (2,), the held signs, the signals."""
        pose, vel = measurement.pose, measurement.vel
        th = pose[2]
        s, c = sincos(th)
        e = pose[0:2] - reference.p
        de = vel[0:2] - reference.dp
        sv = de + gains.lam * e
        s1 = c * sv[0] + s * sv[1]
        s2 = -s * sv[0] + c * sv[1]
        sig1 = hysteresis(s1, gains.eps, memory[0])
        sgn_u1r = jnp.where(reference.u1r >= 0, 1.0, -1.0).astype(s1.dtype)
        ks2 = gains.k * s2
        theta_d = reference.theta_r - sgn_u1r * jnp.clip(ks2, -gains.theta_max, gains.theta_max)
        omega = vel[2]
        ds2 = (
            reference.u1r * sin(th - reference.theta_r)
            + (gains.lam - model.beta) * (-s * de[0] + c * de[1])
            - omega * s1
        )
        unsat = (jnp.abs(ks2) < gains.theta_max).astype(s1.dtype)
        dtheta_d = reference.dtheta_r - sgn_u1r * gains.k * ds2 * unsat
        theta_err = wrap(th - theta_d)
        s_theta = (omega - dtheta_d) + gains.lam_theta * theta_err
        sig2 = hysteresis(s_theta, gains.eps_theta, memory[1])
        cmd = jnp.stack(fan_commands(-sig1, -sig2))
        signals = {"sign_u1": -sig1, "sign_u2": -sig2, "theta_d": theta_d, "theta_err": theta_err}
        return cmd, (sig1, sig2), signals


law = PaperLaw()
