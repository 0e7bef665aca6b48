"""Baseline controllers (``RunSettings.controller`` other than ``"paper"``).

Both evaluate a continuous boundary-layer law on the signals of the cascade
(11)-(27) (:func:`hovercraft_jax.core.controller.cascade_control`) and turn it into
fan commands: ``"nearest"`` rounds it to the nearest of the nine fan combinations,
``"continuous"`` applies ideal unquantised thrust.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from .controller import ControlOutput
from .feasibility import fan_forces_needed
from .params import Gains, VehicleParams
from .plant import fan_forces, normalised_inputs
from .reference import FlatReference
from .trig import cos

__all__ = [
    "BASELINE_MODES",
    "baseline_widths",
    "baseline_inputs",
    "nearest_action",
    "ideal_commands",
    "baseline_commands",
]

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
    ``U1 = min(F_fwd, F_rev)/m`` [m/s^2], ``U2`` = :attr:`VehicleParams.U2` [rad/s^2].
    """
    U1 = jnp.minimum(model.F_fwd, model.F_rev) / model.m
    return jnp.maximum(gains.eps, U1 * Ts), jnp.maximum(gains.eps_theta, model.U2 * Ts)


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
    ff1 = ref.u1r * cos(out.theta_d + out.theta_err - ref.theta_r)
    return ff1 + a1 * U1, ref.u2r + a2 * model.U2


def nearest_action(u1: Any, u2: Any, model: VehicleParams) -> tuple[jax.Array, jax.Array]:
    """Fan commands ``(cs, cp)`` in {-1, 0, 1} of the one of the nine fan combinations whose
    ``(u1, u2)`` [m/s^2, rad/s^2] is nearest to the given one in the normalised metric
    ``(du1/U1)^2 + (du2/U2)^2`` (``U1 = F_fwd/m``, ``U2 = F_fwd l/J``); ties go to the
    first of the candidates in the order cs, cp = -1, 0, 1 (row-major)."""
    u1 = jnp.asarray(u1)
    dtype = jnp.result_type(u1, jnp.asarray(u2), float)
    c = jnp.asarray([-1.0, 0.0, 1.0], dtype)
    cs = jnp.repeat(c, 3)
    cp = jnp.tile(c, 3)
    U1, U2 = model.U1_fwd, model.U2_fwd  # the axis scales of the metric
    a, b = normalised_inputs(*fan_forces(cs, cp, model), model)
    a, b = a / U1, b / U2
    d = (a - jnp.asarray(u1, dtype)[..., None] / U1) ** 2 + (b - jnp.asarray(u2, dtype)[..., None] / U2) ** 2
    j = jnp.argmin(d, axis=-1)
    return cs[j], cp[j]


def ideal_commands(u1: Any, u2: Any, model: VehicleParams) -> tuple[jax.Array, jax.Array]:
    """Fan commands in [-1, 1] whose forces produce ``(u1, u2)`` [m/s^2, rad/s^2] exactly
    on ``model`` (:func:`~hovercraft_jax.core.feasibility.fan_forces_needed`), each force
    clipped to ``[-F_rev, F_fwd]``; command ``F/F_fwd`` forward, ``F/F_rev`` reverse."""
    Fs, Fp = fan_forces_needed(u1, u2, model)
    Fs = jnp.clip(Fs, -model.F_rev, model.F_fwd)
    Fp = jnp.clip(Fp, -model.F_rev, model.F_fwd)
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

    ``Ts`` [s] sets the widths of :func:`baseline_widths` (:func:`hovercraft_jax.core.simulate.step`
    passes the run's control period).
    """
    u1, u2 = baseline_inputs(out, ref, gains, model, Ts)
    if mode == "nearest":
        return nearest_action(u1, u2, model)
    if mode == "continuous":
        return ideal_commands(u1, u2, model)
    raise ValueError(f"run.controller: got {mode!r}; allowed: paper, {', '.join(BASELINE_MODES)}")
