"""Independent NumPy implementation of the closed loop (MODEL.md §1-5): test oracle
and benchmark baseline.

Everything here is plain NumPy in float64, vectorised over a batch of ``N`` vehicles
(one ``(N,)`` array per state component), and written from MODEL.md rather than from
the JAX code -- but it performs the same operations in the same order as the JAX
package, so that the two agree to rounding and a whole run agrees sample by sample
until a hysteresis decision flips on a last-bit difference.

Differences of approach from the JAX package, on purpose:

- the reference derivatives ``(p, p', p'', p''', p'''')`` come from a caller-supplied
  function ``t -> tuple`` instead of autodiff; :func:`circle_derivatives` and
  :func:`lissajous_derivatives` give them in closed form (the independent check of
  the nested ``jax.jvp`` in :mod:`hovercraft_jax.core.reference`);
- theta_r'' of (9) is the closed-form quotient rule, not a jvp;
- measurement noise is an *input* (``(n_samples, N, 6)``), never drawn here.
  :func:`noise_sequence` / :func:`noise_at` produce exactly the sequence the JAX
  step draws (``fold_in(key, k)`` per sample); they use ``jax.random`` only to
  generate the numbers and are meant to run outside any timed loop.  The
  ``piecewise`` disturbance likewise takes its random pieces from ``jax.random``
  (precomputed before the loop in :func:`oracle_rollout`).

Vehicle parameters, gains and the run's ``family`` may be scalars or per-vehicle
``(N,)`` arrays (they broadcast); ``Ts``, ``substeps`` and ``velocity`` are shared.
Scope: the paper's law (``run.controller == "paper"``) with ideal fans (a
:class:`~hovercraft_jax.core.simulate.Scenario` with ``actuator=None``); no fan lag,
thrust error or command delay.

The module imports nothing from the package: parameter objects are read by their
field names (any object with ``m, J, l, ...``; ``None`` or a missing field takes the
MODEL.md §7 default of :data:`VEHICLE_DEFAULTS`, :data:`GAINS_DEFAULTS`,
:data:`RUN_DEFAULTS`), a reference is recognised by its fields (``radius, speed``: a
circle; ``ax, ay, wx, wy``: a Lissajous curve), a disturbance by ``model``/``level``/...
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "VEHICLE_DEFAULTS",
    "GAINS_DEFAULTS",
    "RUN_DEFAULTS",
    "Derivatives",
    "OracleDisturbance",
    "OracleState",
    "circle_derivatives",
    "lissajous_derivatives",
    "reference_derivatives",
    "np_wrap",
    "np_flat_reference",
    "np_hysteresis_sign",
    "np_table2",
    "np_dynamics",
    "np_integrate",
    "oracle_disturbance",
    "oracle_initial_state",
    "oracle_step",
    "oracle_rollout",
    "noise_at",
    "noise_sequence",
]

F64 = np.float64
Array = np.ndarray
#: ``t -> (p, p', p'', p''', p'''')``, each of shape ``t.shape + (2,)`` (last axis: x, y).
Derivatives = Callable[[Any], Sequence[Array]]

#: MODEL.md §7 nominal vehicle [kg, kg m^2, m, kg/s, kg m^2/s, N, N]
VEHICLE_DEFAULTS: Mapping[str, float] = {
    "m": 0.80,
    "J": 0.0090,
    "l": 0.075,
    "b_lin": 0.60,
    "b_rot": 0.0045,
    "F_fwd": 0.40,
    "F_rev": 0.40,
}
#: MODEL.md §7 nominal gains [1/s, s/m, 1/s, m/s, rad/s, rad]
GAINS_DEFAULTS: Mapping[str, float] = {
    "lam": 1.0,
    "k": 1.0,
    "lam_theta": 6.0,
    "eps": 0.05,
    "eps_theta": 0.05,
    "theta_max": math.pi / 2,
}
#: MODEL.md §7 run settings: Ts [s], duration [s], RK4 substeps, velocity mode, family, law
RUN_DEFAULTS: Mapping[str, Any] = {
    "Ts": 0.04,
    "duration": 80.0,
    "substeps": 4,
    "velocity": "state",
    "family": 1.0,
    "controller": "paper",
}


# --------------------------------------------------------------------------- helpers


def _f(a: Any) -> Array:
    """``a`` as a float64 NumPy array (accepts Python, NumPy and JAX numbers)."""
    return np.asarray(a, dtype=F64)


def _field(obj: Any, name: str, defaults: Mapping[str, Any]) -> Any:
    """Field ``name`` of a parameter object, its default where the object or field is None/missing."""
    value = getattr(obj, name, None) if obj is not None else None
    return defaults[name] if value is None else value


def np_wrap(angle: Any) -> Array:
    """Map an angle [rad] into (-pi, pi] (22): ``remainder(a + pi, 2 pi) - pi``, with -pi -> pi."""
    a = _f(angle)
    w = np.remainder(a + math.pi, 2 * math.pi) - math.pi
    return np.where(w == -math.pi, math.pi, w)


@dataclass(frozen=True)
class _Vehicle:
    """NumPy view of a vehicle's parameters; every field scalar or ``(N,)``."""

    m: Array
    J: Array
    l: Array
    F_fwd: Array
    F_rev: Array
    beta: Array  # b_lin / m
    gamma: Array  # b_rot / J


def _vehicle(v: Any) -> _Vehicle:
    """Read a vehicle (e.g. ``VehicleParams``; None: the defaults) by its field names."""
    f = {name: _f(_field(v, name, VEHICLE_DEFAULTS)) for name in VEHICLE_DEFAULTS}
    m, J = f["m"], f["J"]
    return _Vehicle(m=m, J=J, l=f["l"], F_fwd=f["F_fwd"], F_rev=f["F_rev"], beta=f["b_lin"] / m, gamma=f["b_rot"] / J)


@dataclass(frozen=True)
class _Gains:
    lam: Array
    k: Array
    lam_theta: Array
    eps: Array
    eps_theta: Array
    theta_max: Array


def _gains(g: Any) -> _Gains:
    """Read gains (e.g. ``Gains``; None: the defaults) by their field names."""
    return _Gains(**{name: _f(_field(g, name, GAINS_DEFAULTS)) for name in GAINS_DEFAULTS})


# ------------------------------------------------------------ reference derivatives


def circle_derivatives(ref: Any, t: Any) -> tuple[Array, ...]:
    """Closed-form ``(p, p', p'', p''', p'''')`` of ``c + R (cos a, sin a)``,
    ``a = w t + phase``, ``w = v/R``; each of shape ``t.shape + (2,)`` [m, m/s, ...]."""
    t = _f(t)
    R, w = _f(ref.radius), _f(ref.speed) / _f(ref.radius)
    a = w * t + _f(ref.phase)
    c, s = np.cos(a), np.sin(a)
    p = np.stack([_f(ref.cx) + R * c, _f(ref.cy) + R * s], axis=-1)
    d1 = np.stack([-R * w * s, R * w * c], axis=-1)
    d2 = np.stack([-R * w**2 * c, -R * w**2 * s], axis=-1)
    d3 = np.stack([R * w**3 * s, -R * w**3 * c], axis=-1)
    d4 = np.stack([R * w**4 * c, R * w**4 * s], axis=-1)
    return p, d1, d2, d3, d4


def lissajous_derivatives(ref: Any, t: Any) -> tuple[Array, ...]:
    """Closed-form ``(p, p', p'', p''', p'''')`` of ``x = cx + ax sin(wx t + px)``,
    ``y = cy + ay sin(wy t + py)``; each of shape ``t.shape + (2,)``."""
    t = _f(t)
    ax, ay, wx, wy = _f(ref.ax), _f(ref.ay), _f(ref.wx), _f(ref.wy)
    ux, uy = wx * t + _f(ref.px), wy * t + _f(ref.py)
    sx, cx, sy, cy = np.sin(ux), np.cos(ux), np.sin(uy), np.cos(uy)
    p = np.stack([_f(ref.cx) + ax * sx, _f(ref.cy) + ay * sy], axis=-1)
    d1 = np.stack([ax * wx * cx, ay * wy * cy], axis=-1)
    d2 = np.stack([-ax * wx**2 * sx, -ay * wy**2 * sy], axis=-1)
    d3 = np.stack([-ax * wx**3 * cx, -ay * wy**3 * cy], axis=-1)
    d4 = np.stack([ax * wx**4 * sx, ay * wy**4 * sy], axis=-1)
    return p, d1, d2, d3, d4


def reference_derivatives(reference: Any) -> Derivatives:
    """The closed-form derivative function of a circle (an object with fields ``radius,
    speed, cx, cy, phase``, e.g. ``Circle``) or a Lissajous curve (``ax, ay, wx, wy, px,
    py, cx, cy``, e.g. ``Lissajous``); another callable is returned unchanged (it must
    follow :data:`Derivatives`)."""
    if all(hasattr(reference, name) for name in ("radius", "speed")):
        return lambda t: circle_derivatives(reference, t)
    if all(hasattr(reference, name) for name in ("ax", "ay", "wx", "wy")):
        return lambda t: lissajous_derivatives(reference, t)
    if callable(reference):
        return reference
    raise TypeError(f"reference: got {type(reference).__name__}; need Circle, Lissajous or a derivatives callable")


# ------------------------------------------------------------------ flat map (8)-(9)


def np_flat_reference(derivs: Sequence[Array], beta: Any, gamma: Any, family: Any = 1.0) -> dict[str, Array]:
    """Flatness map (8)-(9) from ``(p, p', p'', p''', p'''')`` (last axis x, y) for the
    model drag ``beta``, ``gamma`` and family +1 / -1.

    Returns ``p`` (x, y tuple), ``dp``, ``f``, ``u1r``, ``theta_r``, ``dtheta_r``,
    ``ddtheta_r``, ``u2r``; theta_r'' by the quotient rule on
    ``theta_r' = (f_x f'_y - f_y f'_x) / |f|^2``.
    """
    p, d1, d2, d3, d4 = (_f(d) for d in derivs)
    beta, gamma, fam = _f(beta), _f(gamma), _f(family)
    fx, fy = d2[..., 0] + beta * d1[..., 0], d2[..., 1] + beta * d1[..., 1]  # f_r = p'' + beta p'
    gx, gy = d3[..., 0] + beta * d2[..., 0], d3[..., 1] + beta * d2[..., 1]  # f_r'
    hx, hy = d4[..., 0] + beta * d3[..., 0], d4[..., 1] + beta * d3[..., 1]  # f_r''
    norm2 = fx**2 + fy**2
    u1r = fam * np.sqrt(norm2)  # (8)
    theta_r = np_wrap(np.arctan2(fy, fx) + np.where(fam < 0, math.pi, 0.0))  # (8)
    num = fx * gy - fy * gx
    dth = num / norm2  # (9)
    dnum = fx * hy - fy * hx  # the f'_x f'_y terms cancel
    dnorm2 = 2 * (fx * gx + fy * gy)
    ddth = (dnum - dth * dnorm2) / norm2  # (9): d/dt theta_r'
    u2r = ddth + gamma * dth  # (9)
    return {
        "p": (p[..., 0], p[..., 1]),
        "dp": (d1[..., 0], d1[..., 1]),
        "f": (fx, fy),
        "u1r": u1r,
        "theta_r": theta_r,
        "dtheta_r": dth,
        "ddtheta_r": ddth,
        "u2r": u2r,
    }


def _index_ref(ref: Mapping[str, Any], k: int) -> dict[str, Any]:
    """Sample ``k`` of a flat reference evaluated on a leading sample axis."""
    return {name: (tuple(c[k] for c in val) if isinstance(val, tuple) else val[k]) for name, val in ref.items()}


# --------------------------------------------------------------- controller (11)-(30)


def np_hysteresis_sign(s: Array, eps: Any, held: Array) -> Array:
    """``sgn_eps(s)`` of (19)/(30): +1 above eps, -1 below -eps, the held sign inside the
    band; held 0 ("no decision yet") -> plain sign, +1 at s = 0."""
    inside = np.where(held == 0, np.where(s >= 0, 1.0, -1.0), held)
    return np.where(s > eps, 1.0, np.where(s < -eps, -1.0, inside))


def _control(
    pose: Sequence[Array],
    vel: Sequence[Array],
    ref: Mapping[str, Any],
    g: _Gains,
    model: _Vehicle,
    held1: Array,
    held2: Array,
) -> dict[str, Array]:
    """Cascade law (11)-(30) on the measured pose and velocity estimate."""
    x, y, th = pose
    vx, vy, om = vel
    (pxr, pyr), (dpxr, dpyr) = ref["p"], ref["dp"]
    c, s = np.cos(th), np.sin(th)
    ex, ey = x - pxr, y - pyr  # (11)
    dex, dey = vx - dpxr, vy - dpyr  # (11)
    sx, sy = dex + g.lam * ex, dey + g.lam * ey  # (13)
    s1 = c * sx + s * sy  # (15)
    s2 = -s * sx + c * sy  # (15)
    sig1 = np_hysteresis_sign(s1, g.eps, held1)  # (19): u1 = -U1 sgn_eps(s1)
    u1r, theta_r = ref["u1r"], ref["theta_r"]
    sgn_u1r = np.where(u1r >= 0, 1.0, -1.0)
    ks2 = g.k * s2
    theta_d = theta_r - sgn_u1r * np.clip(ks2, -g.theta_max, g.theta_max)  # (20)
    ds2 = u1r * np.sin(th - theta_r) + (g.lam - model.beta) * (-s * dex + c * dey) - om * s1  # (17), delta = 0
    unsat = (np.abs(ks2) < g.theta_max).astype(F64)
    dtheta_d = ref["dtheta_r"] - sgn_u1r * g.k * ds2 * unsat  # (21)
    theta_err = np_wrap(th - theta_d)  # (22)
    s_theta = (om - dtheta_d) + g.lam_theta * theta_err  # (27)
    sig2 = np_hysteresis_sign(s_theta, g.eps_theta, held2)  # (30)
    return {
        "sig1": sig1,
        "sig2": sig2,
        "sign_u1": -sig1,
        "sign_u2": -sig2,
        "s1": s1,
        "s2": s2,
        "s_theta": s_theta,
        "theta_d": theta_d,
        "dtheta_d": dtheta_d,
        "theta_err": theta_err,
    }


# -------------------------------------------------------------- plant (1)-(6), Table 2


def np_table2(sign_u1: Array, sign_u2: Array, F_fwd: Any, F_rev: Any) -> tuple[Array, Array]:
    """Fan forces ``(Fs, Fp)`` [N] of Table 2 (one fan at a time)."""
    pos1, pos2 = sign_u1 > 0, sign_u2 > 0
    F_fwd, F_rev = _f(F_fwd), _f(F_rev)
    Fs = np.where(pos1, np.where(pos2, F_fwd, 0.0), np.where(pos2, 0.0, -F_rev))
    Fp = np.where(pos1, np.where(pos2, 0.0, F_fwd), np.where(pos2, -F_rev, 0.0))
    return Fs, Fp


def np_dynamics(
    X: Sequence[Array], u1: Array, u2: Array, delta: Sequence[Array], beta: Any, gamma: Any
) -> tuple[Array, ...]:
    """Right-hand side of (1)-(6) on the components ``X = (x, y, theta, vx, vy, omega)``."""
    _, _, th, vx, vy, om = X
    return (
        vx,  # (1)
        vy,  # (2)
        om,  # (3)
        -beta * vx + u1 * np.cos(th) + delta[0],  # (4)
        -beta * vy + u1 * np.sin(th) + delta[1],  # (5)
        -gamma * om + u2 + delta[2],  # (6)
    )


DeltaFn = Callable[[Any], Sequence[Array]]


def np_integrate(
    X: Sequence[Array], u1: Array, u2: Array, delta_fn: DeltaFn, beta: Any, gamma: Any, t0: Any, Ts: Any, substeps: int
) -> tuple[Array, ...]:
    """``substeps`` classical RK4 steps of ``Ts/substeps`` over one zero-order-hold period;
    ``delta_fn(t)`` is evaluated at every RK4 stage time."""
    h = Ts / substeps
    X = tuple(X)
    for i in range(substeps):
        t = t0 + i * h
        k1 = np_dynamics(X, u1, u2, delta_fn(t), beta, gamma)
        x2 = tuple(a + (h / 2) * b for a, b in zip(X, k1, strict=True))
        k2 = np_dynamics(x2, u1, u2, delta_fn(t + h / 2), beta, gamma)
        x3 = tuple(a + (h / 2) * b for a, b in zip(X, k2, strict=True))
        k3 = np_dynamics(x3, u1, u2, delta_fn(t + h / 2), beta, gamma)
        x4 = tuple(a + h * b for a, b in zip(X, k3, strict=True))
        k4 = np_dynamics(x4, u1, u2, delta_fn(t + h), beta, gamma)
        X = tuple(
            a + (h / 6) * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(X, k1, k2, k3, k4, strict=True)
        )
    return X


# ---------------------------------------------------------------------- disturbances


@dataclass(frozen=True)
class OracleDisturbance:
    """NumPy form of a batch of disturbance realisations (see :mod:`hovercraft_jax.core.disturbances`).

    model: ``none`` | ``constant`` | ``sinusoid`` | ``piecewise`` | ``held``;
    value (N, 3) constant value; level, freq [Hz], phase [rad]: (N, 3) for ``sinusoid``
    (``level * sin(2 pi freq t + phase)``) and ``piecewise``; hold (N,) [s] and key
    (N, 2) raw key data for ``piecewise``; samples (n, N, 3): per-sample values held
    over each period (``held``).
    """

    model: str = "none"
    value: Array | None = None
    level: Array | None = None
    freq: Array | None = None
    phase: Array | None = None
    hold: Array | None = None
    key: Array | None = None
    samples: Array | None = None

    def period_fn(self, k: Any, t_sample: Any) -> DeltaFn:
        """The disturbance over the period that starts at sample ``k`` (time ``t_sample``),
        as a function of the RK4 stage time."""
        if self.model == "none":
            return lambda t: (0.0, 0.0, 0.0)
        if self.model == "constant":
            v = self.value
            comps = (v[..., 0], v[..., 1], v[..., 2])
            return lambda t: comps
        if self.model == "held":
            v = self.samples[k] if np.ndim(k) == 0 else self.samples[np.asarray(k), np.arange(np.size(k))]
            comps = (v[..., 0], v[..., 1], v[..., 2])
            return lambda t: comps
        if self.model == "piecewise":
            v = _piecewise_values(self, t_sample, per_vehicle=np.ndim(t_sample) == 1)
            comps = (v[..., 0], v[..., 1], v[..., 2])
            return lambda t: comps
        if self.model == "sinusoid":
            lv, fr, ph = self.level, self.freq, self.phase
            two_pi = 2 * math.pi

            def fn(t: Any) -> tuple[Array, ...]:
                return tuple(lv[..., i] * np.sin(two_pi * fr[..., i] * t + ph[..., i]) for i in range(3))

            return fn
        raise ValueError(f"disturbance.model: got {self.model!r}")

    def precomputed(self, t_samples: Array) -> OracleDisturbance:
        """A ``piecewise`` disturbance turned into ``held`` per-sample values at
        ``t_samples`` (n,) (random draws made once, before a timed loop)."""
        if self.model != "piecewise":
            return self
        return OracleDisturbance(model="held", samples=_piecewise_values(self, np.asarray(t_samples)))


@functools.cache
def _piecewise_uniforms(n_sample_axes: int) -> Callable[..., Any]:
    """Jitted ``(key data (N, 2), pieces (..., N)) -> (angle, yaw)`` uniforms of the
    constant draw, vmapped over vehicles and ``n_sample_axes`` sample axes."""

    def uniforms(kd: Any, pc: Any) -> tuple[Any, Any]:
        key = jax.random.fold_in(jax.random.wrap_key_data(kd), pc)
        ka, kb = jax.random.split(key)
        ang = jax.random.uniform(ka, (), jnp.float64, 0.0, 2 * jnp.pi)
        yaw = jax.random.uniform(kb, (), jnp.float64, -1.0, 1.0)
        return ang, yaw

    fn = jax.vmap(uniforms)  # over vehicles
    for _ in range(n_sample_axes):  # over samples
        fn = jax.vmap(fn, in_axes=(None, 0))
    return jax.jit(fn)


def _piecewise_values(d: OracleDisturbance, t_sample: Any, per_vehicle: bool = False) -> Array:
    """``piecewise`` values (..., N, 3) for the periods starting at ``t_sample`` (scalar
    or (n,); with ``per_vehicle`` one time (N,) per vehicle): the constant draw of
    MODEL.md §7 from ``fold_in(key, floor(t/hold + 1e-6))``.  Uses ``jax.random`` only
    to generate the two uniforms of each draw."""
    _require_x64()
    level = d.level
    t = _f(t_sample) if per_vehicle else _f(t_sample)[..., None]  # (..., 1) against the (N,) vehicles
    piece = np.floor(t / d.hold + 1e-6).astype(np.int32)
    piece = np.broadcast_to(piece, t.shape[:-1] + level.shape[:1])
    ang, yaw = _piecewise_uniforms(piece.ndim - 1)(jnp.asarray(d.key), jnp.asarray(piece))
    ang, yaw = np.asarray(ang, F64), np.asarray(yaw, F64)
    return np.stack([level[:, 0] * np.cos(ang), level[:, 1] * np.sin(ang), level[:, 2] * yaw], axis=-1)


#: the fields by which :func:`oracle_disturbance` recognises a JAX ``Disturbance``
_DISTURBANCE_FIELDS = ("model", "level", "value", "freq", "phase", "key", "hold")


def oracle_disturbance(d: Any, n_vehicles: int) -> OracleDisturbance:
    """Normalise a disturbance argument for ``n_vehicles`` vehicles.

    ``None`` -> zero; an array ``(N, 3)`` or ``(3,)`` -> constant value; ``(n, N, 3)``
    -> per-sample held values; a (batched, leading axis N) JAX
    :class:`~hovercraft_jax.core.disturbances.Disturbance` (recognised by its fields
    ``model, level, value, freq, phase, key, hold``) -> its model and fields;
    an :class:`OracleDisturbance` -> unchanged.
    """
    if d is None:
        return OracleDisturbance("none")
    if isinstance(d, OracleDisturbance):
        return d
    if all(hasattr(d, name) for name in _DISTURBANCE_FIELDS):

        def b3(a: Any) -> Array:
            return np.broadcast_to(_f(a), (n_vehicles, 3))

        if d.model == "none":
            return OracleDisturbance("none")
        if d.model == "constant":
            return OracleDisturbance("constant", value=b3(d.value))
        if d.model == "sinusoid":
            return OracleDisturbance("sinusoid", level=b3(d.level), freq=b3(d.freq), phase=b3(d.phase))
        if d.model == "piecewise":
            key = np.broadcast_to(np.asarray(d.key), (n_vehicles,) + np.shape(d.key)[-1:])
            return OracleDisturbance(
                "piecewise", level=b3(d.level), key=key, hold=np.broadcast_to(_f(d.hold), (n_vehicles,))
            )
        raise ValueError(f"disturbance.model: got {d.model!r}")
    a = _f(d)
    if a.ndim == 3:
        return OracleDisturbance("held", samples=a)
    return OracleDisturbance("constant", value=np.broadcast_to(a, (n_vehicles, 3)))


# ----------------------------------------------------------------------- closed loop


@dataclass(frozen=True)
class OracleState:
    """Per-vehicle loop state: true plant state X (N, 6); hysteresis memory of (19),
    (30) (N,), 0 before the first decision; previous measured pose (N, 3)."""

    X: Array
    held1: Array
    held2: Array
    prev_pose: Array


def oracle_initial_state(X0: Any) -> OracleState:
    """Start state from ``X0`` (N, 6): no hysteresis decision yet, ``prev_pose = X0[:, :3]``."""
    X0 = np.array(X0, dtype=F64, ndmin=2)
    n = X0.shape[0]
    return OracleState(X=X0, held1=np.zeros(n), held2=np.zeros(n), prev_pose=X0[:, :3].copy())


def _step_components(
    X: Sequence[Array],
    held1: Array,
    held2: Array,
    prev: Sequence[Array],
    k: Any,
    t: Any,
    ref: Mapping[str, Any],
    nu: Array | None,
    veh: _Vehicle,
    mdl: _Vehicle,
    g: _Gains,
    Ts: Any,
    substeps: int,
    velocity: str,
    dist: OracleDisturbance,
) -> tuple[tuple[Array, ...], dict[str, Array], tuple[Array, ...], tuple[Array, Array]]:
    """One control sample on component arrays; returns (X_next, control outputs,
    measured pose, (Fs, Fp)).

    It takes more than ten parameters on purpose: the oracle spells out, as plain NumPy
    arguments, every input of a step that the simulator bundles into pytrees, so that it
    shares no structure (and no bug) with the code it checks."""
    meas = tuple(X) if nu is None else tuple(X[i] + nu[..., i] for i in range(6))  # X-hat = X + nu
    first = np.asarray(k) == 0
    prv = tuple(np.where(first, meas[i], prev[i]) for i in range(3))
    if velocity == "state":
        vel = meas[3:6]
    elif velocity == "fd":  # v = (p_k - p_{k-1})/Ts, omega = wrap(theta_k - theta_{k-1})/Ts
        vel = ((meas[0] - prv[0]) / Ts, (meas[1] - prv[1]) / Ts, np_wrap(meas[2] - prv[2]) / Ts)
    else:
        raise ValueError(f"run.velocity: got {velocity!r}")
    out = _control(meas[0:3], vel, ref, g, mdl, held1, held2)
    Fs, Fp = np_table2(out["sign_u1"], out["sign_u2"], veh.F_fwd, veh.F_rev)
    u1, u2 = (Fs + Fp) / veh.m, (Fs - Fp) * veh.l / veh.J  # normalised inputs (MODEL.md §1)
    X_next = np_integrate(X, u1, u2, dist.period_fn(k, t), veh.beta, veh.gamma, t, Ts, substeps)
    return X_next, out, meas[0:3], (Fs, Fp)


def _settings(run: Any) -> tuple[Array, int, str, Array]:
    """``(Ts, substeps, velocity, family)`` of run settings (e.g. ``RunSettings``; None: the defaults)."""
    controller = _field(run, "controller", RUN_DEFAULTS)
    if controller != "paper":
        raise NotImplementedError(f"run.controller: the oracle implements the paper's law only, got {controller!r}")
    return (
        _f(_field(run, "Ts", RUN_DEFAULTS)),
        int(_field(run, "substeps", RUN_DEFAULTS)),
        str(_field(run, "velocity", RUN_DEFAULTS)),
        _f(_field(run, "family", RUN_DEFAULTS)),
    )


def _n_samples(run: Any) -> int:
    """Control samples in the run's duration: ``round(duration / Ts)``."""
    return int(round(float(_field(run, "duration", RUN_DEFAULTS)) / float(_field(run, "Ts", RUN_DEFAULTS))))


def _bcast(a: Any, n: int) -> Array:
    return np.broadcast_to(_f(a), (n,)).copy()


def oracle_step(
    state: OracleState,
    k: Any,
    *,
    reference: Any,
    vehicle: Any = None,
    model: Any = None,
    gains: Any = None,
    run: Any = None,
    noise: Any = None,
    disturbance: Any = None,
) -> tuple[OracleState, dict[str, Array]]:
    """One control sample ``k`` (int or (N,) ints; ``t_k = k Ts``) of a batch of vehicles.

    reference: Circle, Lissajous or a :data:`Derivatives` callable; vehicle: the true
    plant; model: the controller's nominal model (default: ``vehicle``); noise: this
    sample's ``nu`` (N, 6) or None; disturbance: see :func:`oracle_disturbance`.
    Returns the new state and the sample's outputs (``t, X, p_ref, theta_r, theta_d,
    theta_err, Fs, Fp, sign_u1, sign_u2, s1, s2, s_theta, dtheta_d, u1r, u2r``), as
    :class:`~hovercraft_jax.core.simulate.StepOutput` does.
    """
    X = _f(state.X)
    n = X.shape[0]
    veh = _vehicle(vehicle)
    mdl = _vehicle(model) if model is not None else veh
    g = _gains(gains)
    Ts, substeps, velocity, family = _settings(run)
    dist = oracle_disturbance(disturbance, n)
    t = np.asarray(k).astype(F64) * Ts
    ref = np_flat_reference(reference_derivatives(reference)(t), mdl.beta, mdl.gamma, family)
    nu = None if noise is None else _f(noise)
    comps = tuple(X[:, i] for i in range(6))
    prev = tuple(_f(state.prev_pose)[:, i] for i in range(3))
    Xn, out, pose, (Fs, Fp) = _step_components(
        comps, _f(state.held1), _f(state.held2), prev, k, t, ref, nu, veh, mdl, g, Ts, substeps, velocity, dist
    )
    new = OracleState(
        X=np.stack([_bcast(c, n) for c in Xn], axis=-1),
        held1=out["sig1"],
        held2=out["sig2"],
        prev_pose=np.stack([_bcast(c, n) for c in pose], axis=-1),
    )
    rec = {
        "t": np.broadcast_to(t, (n,)).copy(),
        "X": X.copy(),
        "p_ref": np.stack([_bcast(c, n) for c in ref["p"]], axis=-1),
        "theta_r": _bcast(ref["theta_r"], n),
        "u1r": _bcast(ref["u1r"], n),
        "u2r": _bcast(ref["u2r"], n),
        "Fs": _bcast(Fs, n),
        "Fp": _bcast(Fp, n),
    }
    rec.update(
        {
            name: _bcast(out[name], n)
            for name in ("theta_d", "theta_err", "sign_u1", "sign_u2", "s1", "s2", "s_theta", "dtheta_d")
        }
    )
    return new, rec


#: per-sample (N,) outputs recorded by :func:`oracle_rollout`
_RECORDED = ("theta_r", "theta_d", "theta_err", "Fs", "Fp", "sign_u1", "sign_u2", "s1", "s2", "s_theta", "dtheta_d")


def oracle_rollout(
    X0: Any,
    noise: Any = None,
    *,
    reference: Any,
    n_samples: int | None = None,
    vehicle: Any = None,
    model: Any = None,
    gains: Any = None,
    run: Any = None,
    disturbance: Any = None,
) -> dict[str, Array]:
    """Closed-loop run of ``N`` vehicles from ``X0`` (N, 6) over ``n_samples`` samples
    (default ``run.n_samples()``).

    noise: ``nu`` for every sample (n_samples, N, 6) (e.g. :func:`noise_sequence`) or
    None; disturbance: see :func:`oracle_disturbance` (``piecewise`` draws are made
    before the loop).  The flat reference of every sample is also evaluated before the
    loop (it depends on no vehicle state).

    Returns arrays with leading axes (vehicle, sample), as
    :func:`~hovercraft_jax.core.simulate.simulate_batch`: ``t`` (n,), ``X`` (N, n, 6) (state
    *at* t_k), ``p_ref`` (N, n, 2), and (N, n) ``theta_r, theta_d, theta_err, Fs, Fp,
    sign_u1, sign_u2, s1, s2, s_theta, dtheta_d``; plus the final state ``X_final``
    (N, 6), ``held1``, ``held2`` (N,).
    """
    X0 = np.array(X0, dtype=F64, ndmin=2)
    N = X0.shape[0]
    veh = _vehicle(vehicle)
    mdl = _vehicle(model) if model is not None else veh
    g = _gains(gains)
    n = _n_samples(run) if n_samples is None else int(n_samples)
    Ts, substeps, velocity, family = _settings(run)
    nu_all = None if noise is None else _f(noise)
    if nu_all is not None and nu_all.shape[:2] != (n, N):
        raise ValueError(f"noise: got shape {nu_all.shape}; need ({n}, {N}, 6)")
    if np.ndim(Ts) != 0:
        raise ValueError("run.Ts: the rollout needs one shared sampling period")
    t_all = np.arange(n).astype(F64) * Ts  # t_k = k Ts
    # (n, 1) or (n, N) per component (per-vehicle model parameters broadcast)
    ref_all = np_flat_reference(reference_derivatives(reference)(t_all[:, None]), mdl.beta, mdl.gamma, family)
    dist = oracle_disturbance(disturbance, N).precomputed(t_all)

    Xrec = np.empty((n, N, 6))
    rec = {name: np.empty((n, N)) for name in _RECORDED}
    X = tuple(X0[:, i].copy() for i in range(6))
    prev = tuple(X0[:, i].copy() for i in range(3))
    held1, held2 = np.zeros(N), np.zeros(N)
    for k in range(n):
        for i in range(6):
            Xrec[k, :, i] = X[i]
        ref = _index_ref(ref_all, k)
        X, out, prev, (Fs, Fp) = _step_components(
            X,
            held1,
            held2,
            prev,
            k,
            t_all[k],
            ref,
            None if nu_all is None else nu_all[k],
            veh,
            mdl,
            g,
            Ts,
            substeps,
            velocity,
            dist,
        )
        held1, held2 = out["sig1"], out["sig2"]
        out["theta_r"], out["Fs"], out["Fp"] = ref["theta_r"], Fs, Fp
        for name in _RECORDED:
            rec[name][k] = out[name]
    p_ref = np.stack([np.broadcast_to(c, (n, N)) for c in ref_all["p"]], axis=-1)
    result: dict[str, Array] = {
        "t": t_all,
        "X": np.ascontiguousarray(np.swapaxes(Xrec, 0, 1)),
        "p_ref": np.ascontiguousarray(np.swapaxes(p_ref, 0, 1)),
    }
    result.update({name: np.ascontiguousarray(a.T) for name, a in rec.items()})
    result["X_final"] = np.stack([_bcast(c, N) for c in X], axis=-1)
    result["held1"], result["held2"] = _bcast(held1, N), _bcast(held2, N)
    return result


# ----------------------------------------------------------------- noise (JAX numbers)


def _require_x64() -> None:
    if not jax.config.jax_enable_x64:
        raise RuntimeError("the oracle's noise helpers need jax_enable_x64 (float64 draws, as the JAX runs it checks)")


@functools.cache
def _noise_fns() -> tuple[Callable[..., Any], Callable[..., Any]]:
    """Jitted ``(keys (N,), amp (N, 6), k (N,)) -> (N, 6)`` and
    ``(keys (N,), amp (N, 6), ks (n,)) -> (n, N, 6)``, built once: ``nu = a U(-1, 1)^6``
    from ``fold_in(key, k)``, the draw of ``core.disturbances.draw_noise`` that
    ``core.simulate.step`` makes."""

    def one(key: Any, a: Any, k: Any) -> Any:
        return jnp.asarray(a, jnp.float64) * jax.random.uniform(
            jax.random.fold_in(key, k), (6,), jnp.float64, -1.0, 1.0
        )

    at = jax.jit(jax.vmap(one))
    seq = jax.jit(jax.vmap(jax.vmap(one, in_axes=(0, 0, None)), in_axes=(None, None, 0)))
    return at, seq


def _noise_args(keys: Any, amplitude: Any) -> tuple[Any, Any]:
    _require_x64()
    keys = jnp.asarray(keys)
    amp = jnp.broadcast_to(jnp.asarray(amplitude, jnp.float64), (keys.shape[0], 6))
    return keys, amp


def noise_at(keys: Any, amplitude: Any, k: Any) -> Array:
    """``nu`` (N, 6) that :func:`hovercraft_jax.core.simulate.step` draws at sample ``k``
    (scalar or (N,)) for each vehicle key (``keys``: (N,) typed or (N, 2) raw):
    ``draw_noise(fold_in(key, k), amplitude)``; amplitude scalar, (6,) or (N, 6)."""
    keys, amp = _noise_args(keys, amplitude)
    kk = jnp.broadcast_to(jnp.asarray(k), (keys.shape[0],))
    return np.asarray(_noise_fns()[0](keys, amp, kk), dtype=F64)


def noise_sequence(keys: Any, amplitude: Any, n_samples: int) -> Array:
    """The whole noise sequence ``(n_samples, N, 6)`` of a JAX run with these vehicle
    keys (sample ``k`` from ``fold_in(key, k)``); generate it once, outside timing."""
    keys, amp = _noise_args(keys, amplitude)
    return np.asarray(_noise_fns()[1](keys, amp, jnp.arange(n_samples)), dtype=F64)
