"""Reference trajectories and the flatness map (MODEL.md §2, eqs. 8-9).

A trajectory is any JAX-traceable function ``t -> (x_r, y_r)`` (shape ``(2,)``,
metres, t in seconds).  All time derivatives come from forward-mode autodiff
(nested ``jax.jvp``), never from hand-written formulas, so any smooth, four times
differentiable trajectory works.  :class:`Circle`, :class:`Lissajous` and
:class:`Spline` (a piecewise polynomial, e.g. a path through waypoints) are pytrees,
so their numbers are traced (no recompilation) and can be vmapped.  A plain Python
function, or one returning a tuple/list ``(x, y)``, is accepted too:
:func:`as_trajectory` wraps it (:class:`FunctionReference`, the function as static
metadata), and :func:`flat_reference`, ``single_run`` and the Monte Carlo engine call it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .checks import param, validate_fields
from .params import POSITIVE, REAL, VehicleParams
from .trig import wrap_angle

__all__ = [
    "Circle",
    "Lissajous",
    "Shifted",
    "Spline",
    "FunctionReference",
    "StackedReference",
    "as_trajectory",
    "FlatReference",
    "derivatives",
    "flat_reference",
    "wrap",
    "LISSAJOUS_MAX_HARMONIC",
    "lissajous_harmonics",
    "lissajous_period",
    "lissajous_mean_speed",
    "lissajous_at_mean_speed",
    "period",
    "speed_along",
    "SPEED_POINTS",
    "PathSpeeds",
    "path_speeds",
]

Trajectory = Callable[[Any], jax.Array]


def wrap(angle: Any) -> jax.Array:
    """Map an angle [rad] into (-pi, pi] (used by (22))."""
    return wrap_angle(angle)  # arithmetic only (core.trig)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Circle:
    """Counter-clockwise circle: ``c + R (cos(w t + phase), sin(w t + phase))``, ``w = v/R``.

    radius [m], speed [m/s], center (cx, cy) [m], phase [rad].

    ```pycon
    >>> import numpy as np
    >>> from hovercraft_jax import Circle
    >>> circle = Circle(radius=2.0, speed=0.5)  # one lap in 2 pi R / v = 8 pi s
    >>> [(np.round(np.asarray(circle(t), float), 6) + 0.0).tolist() for t in (0.0, 2 * np.pi)]
    [[2.0, 0.0], [0.0, 2.0]]

    ```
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


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Spline:
    """A piecewise polynomial curve ``p(t) = P(rate t + offset)`` [m] (t in seconds).

    ``P`` has ``n`` pieces: on ``[breaks[i], breaks[i+1])`` it is
    ``sum_j coefs[i, j] (s - breaks[i])^(K-j)`` (highest power first, ``coefs`` of shape
    ``(n, K+1, 2)``; scipy's ``PPoly`` layout with the piece axis first), evaluated by
    Horner's rule; outside ``[breaks[0], breaks[-1]]`` the end pieces extrapolate, unless
    ``closed``: then ``P`` repeats with period ``breaks[-1] - breaks[0]``.  ``rate`` scales
    the parameter per second (a path in arc length [m] traversed at ``rate`` = speed [m/s]
    is a constant-speed reference); ``offset`` is the parameter at ``t = 0``.  Smoothness
    is that of the coefficients (a quintic spline is C4, what the flat map (8)-(9) needs).
    """

    breaks: Any
    coefs: Any
    rate: Any = param(1.0, POSITIVE, doc="parameter units per second")
    offset: Any = param(0.0, REAL, doc="parameter at t = 0")
    closed: bool = param(False, None, static=True, doc="periodic over the breaks")

    def __post_init__(self) -> None:
        validate_fields(self, "reference")

    def parameter(self, t: Any) -> jax.Array:
        """The curve parameter ``rate t + offset``, wrapped into the base period if closed."""
        s = self.rate * t + self.offset
        if self.closed:
            b0 = self.breaks[0]
            s = b0 + jnp.mod(s - b0, self.breaks[-1] - b0)
        return s

    def __call__(self, t: Any) -> jax.Array:
        s = self.parameter(t)
        breaks = jnp.asarray(self.breaks)
        coefs = jnp.asarray(self.coefs)
        i = jnp.clip(jnp.searchsorted(breaks, s, side="right") - 1, 0, coefs.shape[0] - 1)
        x = s - breaks[i]
        c = coefs[i]
        y = c[0]
        for j in range(1, coefs.shape[1]):  # Horner
            y = y * x + c[j]
        return y


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class FunctionReference:
    """A plain Python function ``t -> (x, y)`` [m] as a trajectory: the function is static
    metadata (part of the compiled program, so a new function object compiles anew); its
    result, an array or a tuple/list of two scalars, is stacked into shape ``(2,)``."""

    fn: Any = param(None, None, static=True, doc="the function t -> (x, y)")

    def __call__(self, t: Any) -> jax.Array:
        return _stacked(self.fn(t))


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class StackedReference:
    """A trajectory pytree whose call returns a tuple/list ``(x, y)``: its leaves stay traced
    and its result is stacked into shape ``(2,)``."""

    inner: Any

    def __call__(self, t: Any) -> jax.Array:
        return _stacked(self.inner(t))


def _stacked(out: Any) -> jax.Array:
    if isinstance(out, (tuple, list)):
        return jnp.stack([jnp.asarray(o) for o in out])
    return jnp.asarray(out)


#: the trajectory pytrees of this module, each returning shape (2,)
_NATIVE = (Circle, Lissajous, Shifted, Spline, FunctionReference, StackedReference)


def as_trajectory(obj: Any) -> Any:
    """``obj`` as a trajectory pytree returning shape ``(2,)``: a trajectory of this module
    as it is; a plain function (a pytree leaf) as a :class:`FunctionReference`; another
    callable pytree whose result is not one array as a :class:`StackedReference`.
    Raises ``TypeError`` for a non-callable and ``ValueError`` when the result at ``t = 0``
    does not have shape ``(2,)`` (checked by tracing only)."""
    if isinstance(obj, _NATIVE):
        return obj
    if not callable(obj):
        raise TypeError(f"reference = {obj!r}: allowed is a callable t -> (x, y) (a function or a pytree)")
    leaf = jax.tree_util.treedef_is_leaf(jax.tree.structure(obj))
    traj = FunctionReference(fn=obj) if leaf else obj
    out = jax.eval_shape(lambda tr: _stacked(tr(jnp.zeros(()))), traj)
    if out.shape != (2,):
        raise ValueError(f"reference {obj!r}: returns shape {out.shape}; allowed is (x, y): shape (2,)")
    if leaf:
        return traj
    raw = jax.eval_shape(lambda tr: tr(jnp.zeros(())), traj)
    return obj if getattr(raw, "shape", None) == (2,) else StackedReference(inner=obj)


def _d(fun: Callable[[Any], Any]) -> Callable[[Any], Any]:
    """Time derivative of ``fun`` by forward-mode autodiff."""

    def dfun(t: Any) -> Any:
        return jax.jvp(fun, (t,), (jnp.ones_like(t),))[1]

    return dfun


def derivatives(traj: Trajectory, t: Any, order: int = 4) -> tuple[jax.Array, ...]:
    """``(p, p', ..., p^(order))`` of ``traj`` at ``t`` by nested ``jax.jvp``."""
    t = jnp.asarray(t)
    funs = [as_trajectory(traj)]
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

    On a circle the reference thrust ``u1r`` [N] is constant and the heading turns at the
    circle's rate ``v / R`` [rad/s]:

    ```pycon
    >>> from hovercraft_jax import Circle, VehicleParams, flat_reference
    >>> ref = flat_reference(Circle(radius=2.0, speed=0.5), 0.0, VehicleParams())
    >>> round(float(ref.u1r), 4), round(float(ref.dtheta_r), 4)
    (0.3953, 0.25)

    ```
    """
    beta, gamma = model.beta, model.gamma
    traj = as_trajectory(traj)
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


# ----------------------------------------------------------------------------- speeds

#: the largest integers ``p, q`` of a Lissajous rate ratio ``wx : wy = p : q`` taken as a
#: periodic path: the float ratio of two rates written with a few digits (0.3 / 0.7) is
#: recognised as its small fraction (3 : 7), and a path that needs more oscillations to close
#: has no useful one-period mean
LISSAJOUS_MAX_HARMONIC = 64
#: relative tolerance of ``wx / wy = p / q``
_RATIO_RTOL = 1e-9
#: samples per period and per harmonic of the Lissajous mean-speed quadrature: the rectangle
#: rule on a smooth periodic integrand converges faster than any power of the step (a path
#: that stops somewhere, where ``||p'||`` has a kink, still gets O(step^2) ~ 1e-8)
_SAMPLES_PER_HARMONIC = 4096
#: points of the grid on which :func:`path_speeds` samples ``||p'(t)||``
SPEED_POINTS = 4001


def lissajous_harmonics(ref: Lissajous) -> tuple[int, int] | None:
    """``(p, q)``, coprime, with ``wx : wy = p : q`` (relative tolerance 1e-9, ``p, q <=``
    :data:`LISSAJOUS_MAX_HARMONIC`): the x and y oscillations in one period of the path; None
    when the rates are no such ratio (the path does not close).  Host floats, not traced."""
    ratio = float(ref.wx) / float(ref.wy)
    if not math.isfinite(ratio):  # rates 1e300 : 1e-300
        return None
    f = Fraction(ratio).limit_denominator(LISSAJOUS_MAX_HARMONIC)
    p, q = f.numerator, f.denominator
    if p == 0 or p > LISSAJOUS_MAX_HARMONIC or abs(p / q - ratio) > _RATIO_RTOL * ratio:
        return None
    return p, q


def lissajous_period(ref: Lissajous) -> float | None:
    """The period [s] of a Lissajous path, ``T = 2 pi p / wx = 2 pi q / wy``
    (:func:`lissajous_harmonics`); None when it is not periodic."""
    pq = lissajous_harmonics(ref)
    return None if pq is None else 2 * math.pi * pq[0] / float(ref.wx)


@functools.lru_cache(maxsize=256)
def _lissajous_mean(ax: float, ay: float, wx: float, wy: float, px: float, py: float, p: int, q: int) -> float:
    n = _SAMPLES_PER_HARMONIC * max(p, q)
    phase = 2 * np.pi * np.arange(n) / n  # omega0 t over one period, omega0 = wx / p = wy / q
    vx = ax * wx * np.cos(p * phase + px)
    vy = ay * wy * np.cos(q * phase + py)
    return float(np.mean(np.hypot(vx, vy)))


def lissajous_mean_speed(ref: Lissajous) -> float:
    """The mean speed [m/s] of a periodic Lissajous path over one period,
    ``(1/T) int_0^T ||p'(t)|| dt`` (float64 quadrature on the host, whatever JAX's precision);
    ``ValueError`` when the path is not periodic (:func:`lissajous_harmonics`)."""
    pq = lissajous_harmonics(ref)
    if pq is None:
        raise ValueError(
            f"reference.wx = {float(ref.wx)!r}, reference.wy = {float(ref.wy)!r}: allowed is wx : wy a ratio "
            f"p : q of integers up to {LISSAJOUS_MAX_HARMONIC} (a periodic path) for a mean speed"
        )
    vals = (float(getattr(ref, n)) for n in ("ax", "ay", "wx", "wy", "px", "py"))
    return _lissajous_mean(*vals, *pq)


def lissajous_at_mean_speed(ref: Lissajous, speed: float) -> Lissajous:
    """``ref`` with ``wx`` and ``wy`` scaled by one common factor so that its mean speed over a
    period (:func:`lissajous_mean_speed`) is ``speed`` [m/s]: ``p_c(t) = p(c t)``, the same
    curve (the ratio ``wx : wy`` and the phases kept) traversed ``c`` times as fast."""
    c = float(speed) / lissajous_mean_speed(ref)
    return dataclasses.replace(ref, wx=float(ref.wx) * c, wy=float(ref.wy) * c)


def period(traj: Any) -> float | None:
    """The period [s] of a trajectory pytree with concrete numbers: a :class:`Circle`'s lap
    ``2 pi R / v``, a periodic :class:`Lissajous`'s (:func:`lissajous_period`), a closed
    :class:`Spline`'s ``(breaks[-1] - breaks[0]) / rate``, a :class:`Shifted` one's base's;
    None for an open path or a function (no period known)."""
    if isinstance(traj, Circle):
        return 2 * math.pi * float(traj.radius) / float(traj.speed)
    if isinstance(traj, Lissajous):
        return lissajous_period(traj)
    if isinstance(traj, Spline) and traj.closed:
        breaks = np.asarray(traj.breaks, float)
        return float(breaks[-1] - breaks[0]) / float(traj.rate)
    if isinstance(traj, Shifted):
        return period(traj.base)
    return None


def speed_along(traj: Trajectory, t: Any) -> jax.Array:
    """``||p'(t)||`` [m/s] of ``traj`` at each of the times ``t`` [s] (1-D), by forward-mode
    autodiff."""
    d1 = _d(as_trajectory(traj))
    return jax.vmap(lambda tt: jnp.sqrt(jnp.sum(d1(tt) ** 2)))(jnp.asarray(t))


@functools.partial(jax.jit, static_argnames=("n_points",))
def _mean_and_peak(traj: Any, span: Any, n_points: int) -> tuple[jax.Array, jax.Array]:
    t = jnp.linspace(0.0, span, n_points)
    s = speed_along(traj, t)
    return jnp.trapezoid(s, t) / span, jnp.max(s)


@dataclass(frozen=True)
class PathSpeeds:
    """The mean ``(1/span) int ||p'|| dt`` and the peak of ``||p'||`` [m/s] of a reference over
    ``[0, span]`` [s]: one period when ``periodic``, else the horizon it was asked for."""

    mean: float
    peak: float
    span: float
    periodic: bool


def path_speeds(traj: Trajectory, *, horizon: float, n_points: int = SPEED_POINTS) -> PathSpeeds:
    """The mean and peak speed of ``traj`` over one period (:func:`period`), or over
    ``[0, horizon]`` [s] when it has none: trapezoidal mean and sampled maximum of
    ``||p'(t)||`` on ``n_points`` equally spaced times (at JAX's precision)."""
    T = period(traj)
    span = float(horizon) if T is None else T
    mean, peak = _mean_and_peak(as_trajectory(traj), span, n_points=n_points)
    return PathSpeeds(mean=float(mean), peak=float(peak), span=span, periodic=T is not None)
