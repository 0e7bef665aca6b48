"""Feasible and D-feasible margins of a reference (MODEL.md §2, eq. 10).

Both margins are the smallest *relative* slack over a time grid of the horizon:
positive means the condition holds with that fraction to spare, negative means it
is violated somewhere.  Pure JAX, so they vmap over radius, speed or any
trajectory parameter.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

from .params import VehicleParams
from .reference import flat_reference

__all__ = [
    "reference_inputs",
    "d_feasibility_slack",
    "feasibility_slack",
    "d_feasibility_margin",
    "feasibility_margin",
    "fan_forces_needed",
]


def _grid(horizon: Any, n_points: int) -> jax.Array:
    return jnp.linspace(0.0, 1.0, n_points) * horizon


def reference_inputs(
    traj: Callable[[Any], jax.Array],
    vehicle: VehicleParams,
    *,
    horizon: Any = 60.0,
    n_points: int = 601,
    family: Any = 1.0,
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """``(t, u1r(t), u2r(t))`` on ``n_points`` times over ``[0, horizon]`` [s]: compiled once per
    reference type and grid size when ``traj`` is a pytree (the package's references; op by op
    the flat reference's derivatives are a few hundred dispatches, each a compilation the first
    time), op by op for a plain function (a user's ``reference.function``)."""
    return (_reference_inputs if _op_by_op(traj) else _reference_inputs_jit)(traj, vehicle, horizon, n_points, family)


def _op_by_op(traj: Any) -> bool:
    """Whether ``traj`` runs op by op: a plain function (a pytree leaf) cannot be a jit argument;
    a trajectory pytree (the package's references) is compiled."""
    return jax.tree_util.treedef_is_leaf(jax.tree_util.tree_structure(traj))


def _reference_inputs(
    traj: Callable[[Any], jax.Array], vehicle: VehicleParams, horizon: Any, n_points: int, family: Any
) -> tuple[jax.Array, jax.Array, jax.Array]:
    t = _grid(horizon, n_points)
    fr = jax.vmap(lambda tt: flat_reference(traj, tt, vehicle, family))(t)
    return t, fr.u1r, fr.u2r


_reference_inputs_jit = jax.jit(_reference_inputs, static_argnums=(3,))


def d_feasibility_slack(u1r: Any, u2r: Any, vehicle: VehicleParams) -> jax.Array:
    """Pointwise relative slack of (10): ``-F_rev/m < u1r < F_fwd/m``, ``|u2r| < min(F) l/J``."""
    U1f, U1r, U2 = vehicle.U1_fwd, vehicle.U1_rev, vehicle.U2
    return jnp.minimum(jnp.minimum((U1f - u1r) / U1f, (u1r + U1r) / U1r), (U2 - jnp.abs(u2r)) / U2)


def fan_forces_needed(u1r: Any, u2r: Any, vehicle: VehicleParams) -> tuple[jax.Array, jax.Array]:
    """Invert ``u1 = (Fs+Fp)/m``, ``u2 = (Fs-Fp) l/J`` for the fan forces [N]."""
    a = vehicle.m * u1r
    b = vehicle.J * u2r / vehicle.l
    return (a + b) / 2, (a - b) / 2


def feasibility_slack(u1r: Any, u2r: Any, vehicle: VehicleParams) -> jax.Array:
    """Pointwise relative slack of feasibility: both fan forces in ``[-F_rev, F_fwd]``."""
    Fs, Fp = fan_forces_needed(u1r, u2r, vehicle)

    def slack(F: jax.Array) -> jax.Array:
        return jnp.minimum((vehicle.F_fwd - F) / vehicle.F_fwd, (F + vehicle.F_rev) / vehicle.F_rev)

    return jnp.minimum(slack(Fs), slack(Fp))


def d_feasibility_margin(
    traj: Callable[[Any], jax.Array],
    vehicle: VehicleParams,
    *,
    horizon: Any = 60.0,
    n_points: int = 601,
    family: Any = 1.0,
) -> jax.Array:
    """Smallest relative slack of D-feasibility (10) over ``[0, horizon]``; > 0 means D-feasible.

    The radius study's circle (R = 2 m at 0.5 m/s) is D-feasible for the default vehicle, with
    less slack than plain feasibility (:func:`feasibility_margin`) leaves:

    ```pycon
    >>> from hovercraft_jax import Circle, VehicleParams, d_feasibility_margin
    >>> round(float(d_feasibility_margin(Circle(radius=2.0, speed=0.5), VehicleParams())), 3)
    0.209

    ```
    """
    return _smallest(d_feasibility_slack, traj, vehicle, horizon, n_points, family)


def feasibility_margin(
    traj: Callable[[Any], jax.Array],
    vehicle: VehicleParams,
    *,
    horizon: Any = 60.0,
    n_points: int = 601,
    family: Any = 1.0,
) -> jax.Array:
    """Smallest relative slack of feasibility over ``[0, horizon]``; > 0 means feasible.

    ```pycon
    >>> from hovercraft_jax import Circle, VehicleParams, feasibility_margin
    >>> round(float(feasibility_margin(Circle(radius=2.0, speed=0.5), VehicleParams())), 3)
    0.586

    ```
    """
    return _smallest(feasibility_slack, traj, vehicle, horizon, n_points, family)


def _smallest_eager(
    slack: Callable[..., jax.Array],
    traj: Callable[[Any], jax.Array],
    vehicle: VehicleParams,
    horizon: Any,
    n_points: int,
    family: Any,
) -> jax.Array:
    _, u1r, u2r = reference_inputs(traj, vehicle, horizon=horizon, n_points=n_points, family=family)
    return jnp.min(slack(u1r, u2r, vehicle))


_smallest_jit = jax.jit(_smallest_eager, static_argnums=(0, 4))


def _smallest(slack: Callable[..., jax.Array], traj: Callable[[Any], jax.Array], *grid: Any) -> jax.Array:
    """The smallest pointwise ``slack`` of the reference inputs on the horizon grid (``grid``:
    vehicle, horizon, n_points, family as :func:`_smallest_eager` takes them): compiled once per
    reference type and grid size when ``traj`` is a pytree (the package's references), op by op
    for a plain function (a user's ``reference.function``)."""
    return (_smallest_eager if _op_by_op(traj) else _smallest_jit)(slack, traj, *grid)
