"""Reference trajectories and the flatness map (MODEL.md §2, eqs. 8-9).

A trajectory is any JAX-traceable function ``t -> (x_r, y_r)`` (shape ``(2,)``,
metres, t in seconds).  All time derivatives come from forward-mode autodiff
(nested ``jax.jvp``), never from hand-written formulas, so any smooth, four times
differentiable trajectory works.  :class:`Circle` and :class:`Lissajous` are
pytrees, so their numbers are traced (no recompilation) and can be vmapped.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp

from .checks import param, validate_fields
from .params import POSITIVE, REAL, VehicleParams

__all__ = [
    "Circle",
    "Lissajous",
    "Shifted",
    "FlatReference",
    "derivatives",
    "flat_reference",
    "wrap",
]

Trajectory = Callable[[Any], jax.Array]


def wrap(angle: Any) -> jax.Array:
    """Map an angle [rad] into (-pi, pi] (used by (22))."""
    a = jnp.asarray(angle)
    pi = jnp.asarray(jnp.pi, a.dtype)
    w = jnp.remainder(a + pi, 2 * pi) - pi  # in [-pi, pi)
    return jnp.where(w == -pi, pi, w)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Circle:
    """Counter-clockwise circle: ``c + R (cos(w t + phase), sin(w t + phase))``, ``w = v/R``.

    radius [m], speed [m/s], center (cx, cy) [m], phase [rad].
    """

    radius: Any = param(2.0, POSITIVE, doc="circle radius [m]")
    speed: Any = param(0.5, POSITIVE, doc="speed along the circle [m/s]")
    cx: Any = param(0.0, REAL, doc="centre x [m]")
    cy: Any = param(0.0, REAL, doc="centre y [m]")
    phase: Any = param(0.0, REAL, doc="angle at t = 0 [rad]")

    def __post_init__(self) -> None:
        validate_fields(self, "reference")

    def __call__(self, t: Any) -> jax.Array:
        a = self.speed / self.radius * t + self.phase
        return jnp.stack([self.cx + self.radius * jnp.cos(a), self.cy + self.radius * jnp.sin(a)])


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Lissajous:
    """Lissajous / figure-eight: ``x = cx + ax sin(wx t + px)``, ``y = cy + ay sin(wy t + py)``.

    The default is the figure-eight of MODEL.md §2 (Sec. 7.1.3): ``2 sin(0.25 t), sin(0.5 t)``.
    Amplitudes in m, angular rates in rad/s, phases in rad.
    """

    ax: Any = param(2.0, POSITIVE, doc="x amplitude [m]")
    ay: Any = param(1.0, POSITIVE, doc="y amplitude [m]")
    wx: Any = param(0.25, POSITIVE, doc="x angular rate [rad/s]")
    wy: Any = param(0.5, POSITIVE, doc="y angular rate [rad/s]")
    px: Any = param(0.0, REAL, doc="x phase [rad]")
    py: Any = param(0.0, REAL, doc="y phase [rad]")
    cx: Any = param(0.0, REAL, doc="centre x [m]")
    cy: Any = param(0.0, REAL, doc="centre y [m]")

    def __post_init__(self) -> None:
        validate_fields(self, "reference")

    def __call__(self, t: Any) -> jax.Array:
        return jnp.stack(
            [self.cx + self.ax * jnp.sin(self.wx * t + self.px), self.cy + self.ay * jnp.sin(self.wy * t + self.py)]
        )


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Shifted:
    """A trajectory read ``offset`` seconds later: ``t -> base(t + offset)`` (a pytree; ``base``
    any trajectory pytree, ``offset`` [s] traced).  A replayed log's sample ``t`` is the
    reference's ``t + offset``."""

    base: Any
    offset: Any = 0.0

    def __call__(self, t: Any) -> jax.Array:
        return self.base(t + self.offset)


def _d(fun: Callable[[Any], Any]) -> Callable[[Any], Any]:
    """Time derivative of ``fun`` by forward-mode autodiff."""

    def dfun(t: Any) -> Any:
        return jax.jvp(fun, (t,), (jnp.ones_like(t),))[1]

    return dfun


def derivatives(traj: Trajectory, t: Any, order: int = 4) -> tuple[jax.Array, ...]:
    """``(p, p', ..., p^(order))`` of ``traj`` at ``t`` by nested ``jax.jvp``."""
    t = jnp.asarray(t)
    funs = [traj]
    for _ in range(order):
        funs.append(_d(funs[-1]))
    return tuple(f(t) for f in funs)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class FlatReference:
    """The flat reference at one time (MODEL.md (8)-(9)).

    p, dp, ddp: position [m], velocity [m/s], acceleration [m/s^2] of the reference;
    f: f_r = p'' + beta p' [m/s^2]; u1r [m/s^2]; theta_r [rad]; dtheta_r [rad/s];
    ddtheta_r [rad/s^2]; u2r [rad/s^2].
    """

    p: jax.Array
    dp: jax.Array
    ddp: jax.Array
    f: jax.Array
    u1r: jax.Array
    theta_r: jax.Array
    dtheta_r: jax.Array
    ddtheta_r: jax.Array
    u2r: jax.Array


def flat_reference(traj: Trajectory, t: Any, model: VehicleParams, family: Any = 1.0) -> FlatReference:
    """Flatness map (8)-(9) of ``traj`` at time ``t`` [s] for the drag of ``model``.

    ``family`` = +1 gives the forward family (u1r > 0), -1 the backward one
    (u1r < 0, theta_r shifted by pi).  theta_r is undefined where ||f_r|| = 0.
    """
    beta, gamma = model.beta, model.gamma
    t = jnp.asarray(t)
    d1, d2, d3 = _d(traj), _d(_d(traj)), _d(_d(_d(traj)))

    def f_and_df(tt: Any) -> tuple[jax.Array, jax.Array]:
        v, a, j = d1(tt), d2(tt), d3(tt)
        return a + beta * v, j + beta * a  # f_r and its derivative

    def dtheta(tt: Any) -> jax.Array:
        f, df = f_and_df(tt)
        return (f[0] * df[1] - f[1] * df[0]) / (f[0] ** 2 + f[1] ** 2)  # (9)

    p, dp, ddp = traj(t), d1(t), d2(t)
    f = ddp + beta * dp
    fam = jnp.asarray(family, f.dtype)
    norm = jnp.sqrt(f[0] ** 2 + f[1] ** 2)
    u1r = fam * norm  # (8)
    theta_r = wrap(jnp.arctan2(f[1], f[0]) + jnp.where(fam < 0, jnp.pi, 0.0).astype(f.dtype))  # (8)
    dth, ddth = jax.jvp(dtheta, (t,), (jnp.ones_like(t),))
    u2r = ddth + gamma * dth  # (9)
    return FlatReference(p=p, dp=dp, ddp=ddp, f=f, u1r=u1r, theta_r=theta_r, dtheta_r=dth, ddtheta_r=ddth, u2r=u2r)
