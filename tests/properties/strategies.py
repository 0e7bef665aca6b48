"""Hypothesis strategies for the property tests.

They build the package's own parameter dataclasses (``VehicleParams``, ``Gains``,
``Circle``, ``Lissajous``) from Python floats, so a drawn value's ``repr`` is a
pasteable constructor call.  Batches are fixed-size lists, so a test compiles its
jitted simulation once.
"""

from __future__ import annotations

import math
from typing import Any

import hypothesis.strategies as st
import numpy as np

from hovercraft_jax import Circle, Gains, Lissajous, VehicleParams

from .support import Case, reference_at

__all__ = [
    "unit",
    "factor",
    "vehicles",
    "gains_near_default",
    "circle_d_margin",
    "d_feasible_circles",
    "lissajous_candidates",
    "near_start",
    "near_cases",
    "noise_amplitudes",
    "constant_disturbances",
]

DEFAULT_VEHICLE = VehicleParams()
DEFAULT_GAINS = Gains()


def unit(lo: float = -1.0, hi: float = 1.0) -> st.SearchStrategy[float]:
    """Finite floats in ``[lo, hi]``, no subnormals (XLA on CPU flushes them to zero, so
    e.g. ``-1e-308 < 0`` is false inside jit: a platform artefact, not a property)."""
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False, allow_subnormal=False)


def factor(spread: float) -> st.SearchStrategy[float]:
    """A multiplicative factor in ``[1 - spread, 1 + spread]``."""
    return unit(1.0 - spread, 1.0 + spread)


@st.composite
def vehicles(draw: Any, spread: float = 0.5, thrust_spread: float | None = None) -> VehicleParams:
    """A vehicle whose every parameter is the default times a factor in ``1 ± spread``;
    forward and reverse thrust vary independently (``1 ± thrust_spread``)."""
    ts = spread if thrust_spread is None else thrust_spread
    d = DEFAULT_VEHICLE
    return VehicleParams(
        m=d.m * draw(factor(spread)),
        J=d.J * draw(factor(spread)),
        l=d.l * draw(factor(spread)),
        b_lin=d.b_lin * draw(factor(spread)),
        b_rot=d.b_rot * draw(factor(spread)),
        F_fwd=d.F_fwd * draw(factor(ts)),
        F_rev=d.F_rev * draw(factor(ts)),
    )


@st.composite
def gains_near_default(draw: Any, spread: float = 0.2) -> Gains:
    """Gains within ``± spread`` (relative) of the defaults; ``theta_max`` in
    ``[(1 - spread) pi/2, pi/2]`` (it may not exceed pi/2)."""
    d = DEFAULT_GAINS
    return Gains(
        lam=d.lam * draw(factor(spread)),
        k=d.k * draw(factor(spread)),
        lam_theta=d.lam_theta * draw(factor(spread)),
        eps=d.eps * draw(factor(spread)),
        eps_theta=d.eps_theta * draw(factor(spread)),
        theta_max=(math.pi / 2) * draw(unit(1.0 - spread, 1.0)),
    )


def circle_d_margin(R: float, v: float, veh: VehicleParams = DEFAULT_VEHICLE) -> float:
    """Closed-form D-feasibility margin of a circle (MODEL.md §2): ``u1r = v sqrt(w^2 + beta^2)``,
    ``u2r = gamma w`` with ``w = v / R``."""
    w = v / R
    u1r, u2r = v * math.hypot(w, veh.beta), veh.gamma * w
    U1f, U1r = veh.F_fwd / veh.m, veh.F_rev / veh.m
    U2 = min(veh.F_fwd, veh.F_rev) * veh.l / veh.J
    return min(1 - u1r / U1f, 1 + u1r / U1r, 1 - u2r / U2)


def _circle_vmax(R: float, veh: VehicleParams, margin: float) -> float:
    """Largest speed at radius R with closed-form margin >= ``margin`` (bisection)."""
    lo, hi = 0.0, 10.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if circle_d_margin(R, mid, veh) >= margin else (lo, mid)
    return lo


@st.composite
def d_feasible_circles(
    draw: Any,
    veh: VehicleParams = DEFAULT_VEHICLE,
    margin: float = 0.1,
    radius: tuple[float, float] = (0.8, 4.0),
    min_speed: float = 0.1,
) -> Circle:
    """Circles with closed-form D-feasibility margin >= ``margin`` + 0.005, built directly
    (no rejection): draw the radius, then a speed below the largest one allowed."""
    R = draw(unit(*radius))
    vmax = _circle_vmax(R, veh, margin + 0.005)
    v = draw(unit(min(min_speed, vmax), vmax))
    return Circle(
        radius=R, speed=v, cx=draw(unit(-3.0, 3.0)), cy=draw(unit(-3.0, 3.0)), phase=draw(unit(-math.pi, math.pi))
    )


@st.composite
def lissajous_candidates(draw: Any) -> Lissajous:
    """Lissajous curves of small amplitude and rate: ellipses (``wy = wx``, phase lag
    near pi/2, so ``||f_r||`` never vanishes) and figure-eights (``wy = 2 wx``).
    Not all are D-feasible: the tests ``assume`` the margin they need."""
    kind = draw(st.sampled_from(["ellipse", "eight"]))
    ax, ay = draw(unit(0.5, 3.0)), draw(unit(0.5, 3.0))
    px = draw(unit(-math.pi, math.pi))
    cx, cy = draw(unit(-2.0, 2.0)), draw(unit(-2.0, 2.0))
    if kind == "ellipse":
        wx = draw(unit(0.05, 0.4))
        lag = draw(st.sampled_from([1.0, -1.0])) * (math.pi / 2 + draw(unit(-0.6, 0.6)))
        return Lissajous(ax=ax, ay=ay, wx=wx, wy=wx, px=px, py=px + lag, cx=cx, cy=cy)
    wx = draw(unit(0.05, 0.25))
    return Lissajous(ax=ax, ay=ay, wx=wx, wy=2 * wx, px=px, py=draw(unit(-math.pi, math.pi)), cx=cx, cy=cy)


def noise_amplitudes(level: float) -> st.SearchStrategy[tuple]:
    """(6,) noise amplitudes, each in ``[0, level]``."""
    return st.tuples(*[unit(0.0, level)] * 6)


def constant_disturbances(level: float) -> st.SearchStrategy[tuple]:
    """(3,) constant disturbance values, each in ``[-level, level]`` (``||delta||_inf <= level``)."""
    return st.tuples(*[unit(-level, level)] * 3)


@st.composite
def near_start(
    draw: Any,
    reference: Any,
    model: VehicleParams = DEFAULT_VEHICLE,
    r: float = 0.5,
    dth: float = 0.5,
    family: float = 1.0,
) -> tuple:
    """An initial state within ``r`` [m] of ``p_r(0)`` and ``dth`` [rad] of ``theta_r(0)``
    (the flat reference's heading at t = 0), with velocities ``alpha`` times the
    reference's (``alpha`` in [0, 1]: from rest to on-speed)."""
    fr = reference_at(reference, 0.0, model, family)
    rho, psi = draw(unit(0.0, r)), draw(unit(-math.pi, math.pi))
    alpha = draw(unit(0.0, 1.0))
    p, dp = np.asarray(fr.p), np.asarray(fr.dp)
    return (
        float(p[0] + rho * math.cos(psi)),
        float(p[1] + rho * math.sin(psi)),
        float(fr.theta_r) + draw(unit(-dth, dth)),
        float(alpha * dp[0]),
        float(alpha * dp[1]),
        float(alpha * fr.dtheta_r),
    )


@st.composite
def near_cases(
    draw: Any,
    reference: Any,
    *,
    gain_spread: float = 0.2,
    level: float = 0.02,
    vehicle: VehicleParams = DEFAULT_VEHICLE,
) -> Case:
    """A closed-loop :class:`Case` on ``reference`` started near it, gains near the
    defaults, noise amplitudes and constant disturbance components up to ``level``."""
    return Case(
        reference=reference,
        X0=draw(near_start(reference, vehicle)),
        vehicle=vehicle,
        gains=draw(gains_near_default(gain_spread)),
        noise=draw(noise_amplitudes(level)),
        disturbance=draw(constant_disturbances(level)),
        seed=draw(st.integers(0, 2**31 - 1)),
    )
