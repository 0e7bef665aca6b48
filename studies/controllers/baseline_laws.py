"""The two baselines (``nearest``, ``continuous``) as plugins, on the public baseline helpers.

Each is the built-in baseline's law written against the controller interface: the cascade's
surfaces (from the paper-law plugin of this folder), the boundary-layer demand
:func:`~hovercraft_jax.core.baselines.baseline_inputs`, and the nearest of the nine fan
combinations or the ideal commands.  ``controller = "baseline_laws:nearest"`` gives the bytes of
``controller = "nearest"`` (and ``continuous`` likewise; the tests check it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import jax.numpy as jnp

from hovercraft_jax.core.baselines import baseline_widths, ideal_commands, nearest_action
from hovercraft_jax.core.params import Gains
from hovercraft_jax.core.reference import wrap
from hovercraft_jax.core.trig import cos, sin, sincos

from .paper_law import hysteresis


def surfaces(measurement: Any, reference: Any, gains: Gains, model: Any, memory: Any) -> dict[str, Any]:
    """s1, s_theta, theta_d, theta_err and the hysteresis signs of the cascade (11)-(30)."""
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
    ds2 = reference.u1r * sin(th - reference.theta_r) + (gains.lam - model.beta) * (-s * de[0] + c * de[1]) - omega * s1
    unsat = (jnp.abs(ks2) < gains.theta_max).astype(s1.dtype)
    dtheta_d = reference.dtheta_r - sgn_u1r * gains.k * ds2 * unsat
    theta_err = wrap(th - theta_d)
    s_theta = (omega - dtheta_d) + gains.lam_theta * theta_err
    sig2 = hysteresis(s_theta, gains.eps_theta, memory[1])
    return {"s1": s1, "s_theta": s_theta, "theta_d": theta_d, "theta_err": theta_err, "sig1": sig1, "sig2": sig2}


def demand(out: dict[str, Any], reference: Any, gains: Gains, model: Any, Ts: Any) -> tuple[Any, Any]:
    """The boundary-layer law with the flat feedforward [m/s^2, rad/s^2]."""
    eps1, eps2 = baseline_widths(gains, model, Ts)
    a1 = -jnp.clip(out["s1"] / eps1, -1.0, 1.0)
    a2 = -jnp.clip(out["s_theta"] / eps2, -1.0, 1.0)
    U1 = jnp.where(a1 > 0, model.U1_fwd, model.U1_rev)
    ff1 = reference.u1r * cos(out["theta_d"] + out["theta_err"] - reference.theta_r)
    return ff1 + a1 * U1, reference.u2r + a2 * model.U2


@dataclass(frozen=True)
class BaselineLaw:
    """``nearest`` (discrete) or ``continuous`` commands for the boundary-layer demand."""

    mode: str
    gains_type: ClassVar[type] = Gains

    @property
    def discrete(self) -> bool:
        return self.mode == "nearest"

    def init_memory(self, dtype: Any) -> tuple[Any, Any]:
        zero = jnp.zeros((), dtype)
        return (zero, zero)

    def control(self, measurement: Any, reference: Any, gains: Gains, model: Any, memory: Any) -> Any:
        out = surfaces(measurement, reference, gains, model, memory)
        u1, u2 = demand(out, reference, gains, model, measurement.Ts)
        pick = nearest_action if self.mode == "nearest" else ideal_commands
        cmd = jnp.stack(pick(u1, u2, model))
        signals = {"sign_u1": -out["sig1"], "sign_u2": -out["sig2"], "theta_d": out["theta_d"]}
        signals["theta_err"] = out["theta_err"]
        return cmd, (out["sig1"], out["sig2"]), signals


nearest = BaselineLaw("nearest")
continuous = BaselineLaw("continuous")
