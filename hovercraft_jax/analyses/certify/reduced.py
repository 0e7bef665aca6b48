"""The reduced cell: a circle at constant speed with ``lambda = beta`` in coordinates that rotate
with the reference, where the closed loop over one sampling period is the same map at every sample.

With ``lambda = beta`` the term ``(lambda - beta) e'`` of (14), (16), (17) and (21) drops out, and
``s = e' + lambda e`` (13) obeys ``s' = u1 (cos theta, sin theta) - u1r (cos theta_r, sin theta_r)
+ delta`` (14).  On a circle at constant speed ``theta_r`` turns at the constant rate ``w = v / R``
and ``u1r`` is constant, so in the frame of the reference force the state

    z = (sigma_x, sigma_y, psi, omega),   sigma = R(-theta_r) s,   psi = theta - theta_r,

obeys, for a held command ``(u1, u2)`` and a disturbance ``d = R(-theta_r) delta_xy``,

    sigma' = u1 (cos psi, sin psi) - u1r (1, 0) + w (sigma_y, -sigma_x) + d       (14) rotated
    psi'   = omega - w                                                            (3)
    omega' = -gamma omega + u2 + delta_theta                                      (6)

a closed 4-D system whose one-period map does not depend on the sample (the admissible noise and
disturbance boxes rotate with the frame: every set below is taken over all rotations).  The error
then obeys ``e' = -lambda e + s``, so ``sup ||e|| <= sup ||s|| / lambda`` ultimately.

Two maps are given, both generic over floats and :class:`~.interval.FloatInterval`:

* :func:`rk4_map`: the project's sampled plant (``substeps`` RK4 steps of (1)-(6)) written in ``z``:
  RK4 commutes with the linear map ``S = v + lambda (p - c)``, whose dynamics
  ``S' = u1 (cos theta, sin theta) + delta`` close (tested equal to ``core.simulate.step``);
* :func:`exact_flow`: an enclosure of the exact flow for *every* measurable disturbance within its
  bound over the period (variation of constants; only interval arithmetic), at the period's end or
  over any time interval within it (the within-sample states).

Parameters are the float64 numbers the simulator uses (``beta = b_lin / m`` as computed, and so on);
the circle's derived constants (``w``, ``u1r``, the offset ``g``) are enclosed from them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...core.reference import Circle
from ...mc.cell import Cell
from .interval import FloatInterval, icos, iexp, isin, isqr, isqrt

__all__ = ["ReducedCell", "reduced_cell", "COMMANDS", "command_inputs", "rk4_map", "exact_flow", "disturbance_box"]

#: the four sign pairs ``(sign u1, sign u2)`` of Table 2, in this order (index = command)
COMMANDS = ((1, 1), (1, -1), (-1, 1), (-1, -1))


@dataclass(frozen=True)
class ReducedCell:
    """The constants of the reduced loop (SI units; floats the simulator uses).

    Ts [s], substeps; beta (= lambda), gamma [1/s]; k [s/m], lam_theta [1/s], eps [m/s],
    eps_theta [rad/s], theta_max [rad]; radius [m], speed [m/s]; fan forces per mass and yaw
    accelerations of Table 2: u1_fwd, u1_rev [m/s^2], u2_fwd, u2_rev [rad/s^2]; noise (6,): the
    amplitudes of nu [m, m, rad, m/s, m/s, rad/s]; disturbance (3,): the levels of delta
    [m/s^2, m/s^2, rad/s^2]; bound: ``"box"`` (``|delta_i| <= level_i``, Theorem 6's set) or
    ``"disk"`` (the planar part in the disk of radius ``level_x``, the Monte Carlo draws').
    """

    Ts: float
    substeps: int
    beta: float
    gamma: float
    k: float
    lam_theta: float
    eps: float
    eps_theta: float
    theta_max: float
    radius: float
    speed: float
    u1_fwd: float
    u1_rev: float
    u2_fwd: float
    u2_rev: float
    noise: tuple[float, ...]
    disturbance: tuple[float, ...]
    bound: str = "box"

    @property
    def w(self) -> float:
        """The reference's turn rate ``v / R`` [rad/s] (float)."""
        return self.speed / self.radius

    def constants(self, interval: bool) -> dict[str, Any]:
        """``w``, ``u1r = R w sqrt(w^2 + beta^2)`` and ``g = (0, -R sqrt(w^2 + beta^2))`` (the offset
        ``R(-theta_r)(p_r' + lambda (p_r - c))`` of ``S`` from ``sigma``), as floats or enclosures."""
        lift = FloatInterval.point if interval else float
        R, v, beta = lift(self.radius), lift(self.speed), lift(self.beta)
        w = v / R
        n = isqrt(isqr(w) + isqr(beta))
        return {"w": w, "u1r": R * w * n, "g": (0.0 * n, -(R * n))}


def reduced_cell(cell: Cell, *, bound: str = "box") -> ReducedCell:
    """The reduced loop of a Monte Carlo cell, or ``ValueError`` naming what it lacks: a circle at
    constant speed, the paper's law, ``velocity = "state"``, the forward family, ideal fans, no
    spread, the plant equal to the model and ``lambda = beta``."""
    problems = []
    if not isinstance(cell.reference, Circle):
        problems.append("reference.kind = circle")
    if cell.run.controller != "paper" or cell.run.velocity != "state" or float(cell.run.family) != 1.0:
        problems.append('controller = "paper", run.velocity = "state", run.family = 1')
    if cell.actuator is not None or (cell.plant is not None and cell.plant != cell.vehicle):
        problems.append("ideal fans and the plant equal to the model")
    d = cell.draws
    spreads = [np.asarray(d.gains, float), np.asarray(d.vehicle, float), [d.rev_ratio, d.fan_tau, d.fan_gain]]
    if any(np.any(np.asarray(s, float) != 0) for s in spreads) or d.dist_offset is not None:
        problems.append("no spread and no pinned disturbance")
    veh, gains = cell.vehicle, cell.gains
    beta = float(veh.beta)
    if float(gains.lam) != beta:  # exactly: then (lambda - beta) e' is 0 in the simulator too
        problems.append(f"gains.lam = b_lin / m exactly, {beta!r} in float64 (here {float(gains.lam)!r})")
    if problems:
        raise ValueError("certify: the reduced cell needs " + "; ".join(problems))
    if bound not in ("box", "disk"):
        raise ValueError(f"certify: bound = {bound!r}: allowed is 'box' or 'disk'")
    return ReducedCell(
        Ts=float(cell.run.Ts),
        substeps=int(cell.run.substeps),
        beta=beta,
        gamma=float(veh.gamma),
        k=float(gains.k),
        lam_theta=float(gains.lam_theta),
        eps=float(gains.eps),
        eps_theta=float(gains.eps_theta),
        theta_max=float(gains.theta_max),
        radius=float(cell.reference.radius),
        speed=float(cell.reference.speed),
        u1_fwd=float(veh.U1_fwd),
        u1_rev=float(veh.U1_rev),
        u2_fwd=float(veh.U2_fwd),
        u2_rev=float(veh.U2_rev),
        noise=tuple(float(x) for x in np.asarray(d.noise, float)),
        disturbance=tuple(float(x) for x in np.asarray(d.dist_level, float)),
        bound=bound,
    )


def command_inputs(rc: ReducedCell, command: int, interval: bool = False) -> tuple[Any, Any]:
    """``(u1, u2)`` [m/s^2, rad/s^2] of a command index of :data:`COMMANDS` (Table 2: one fan at a
    time, forward for a positive force, reverse for a negative one)."""
    su1, su2 = COMMANDS[command]
    u1 = rc.u1_fwd if su1 > 0 else -rc.u1_rev
    u2 = (rc.u2_fwd if su1 > 0 else rc.u2_rev) * su2
    return (FloatInterval.point(u1), FloatInterval.point(u2)) if interval else (u1, u2)


def disturbance_box(rc: ReducedCell) -> tuple[FloatInterval, FloatInterval, FloatInterval]:
    """The disturbance in the rotating frame, over every rotation: ``(d_x, d_y, delta_theta)``.

    The box ``|delta_i| <= level_i`` rotated by any angle lies in the disk of radius
    ``sqrt(level_x^2 + level_y^2)``; the disk bound is its own rotation.  Each planar component is
    enclosed by the disk's radius (rounded up)."""
    lx, ly, lt = (FloatInterval.point(x) for x in rc.disturbance)
    r = lx if rc.bound == "disk" else isqrt(isqr(lx) + isqr(ly))
    return FloatInterval(-r.hi, r.hi), FloatInterval(-r.hi, r.hi), FloatInterval(-lt.hi, lt.hi)


def _rotate(c: Any, s: Any, x: Any, y: Any) -> tuple[Any, Any]:
    """``R(-a) (x, y)`` for ``c = cos a``, ``s = sin a``."""
    return c * x + s * y, c * y - s * x


def rk4_map(rc: ReducedCell, z: tuple[Any, ...], command: int, deltas: Any) -> tuple[Any, ...]:
    """The project's sampled plant over one period, in ``z = (sigma_x, sigma_y, psi, omega)``.

    ``deltas``: the disturbance at each of the ``4 substeps`` RK4 stages, a sequence of triples
    ``(d_x, d_y, delta_theta)`` in the frame of ``theta_r`` at the period's start (floats, or
    intervals: every stage value in them), or one triple for all.  Floats in, floats out (equal to
    :func:`hovercraft_jax.core.simulate.step` to rounding); intervals in, an enclosure out."""
    interval = any(isinstance(v, FloatInterval) for v in z)
    cst = rc.constants(interval)
    w, (gx, gy) = cst["w"], cst["g"]
    u1, u2 = command_inputs(rc, command, interval)
    n_stages = 4 * rc.substeps
    if len(deltas) == 3 and not isinstance(deltas[0], (tuple, list)):
        deltas = [deltas] * n_stages
    h = rc.Ts / rc.substeps
    Sx, Sy, th, om = z[0] + gx, z[1] + gy, z[2], z[3]
    for i in range(rc.substeps):
        kS, kth, kom = [], [], []
        th_s, om_s = th, om  # a stage's S enters no slope: only theta and omega are carried
        for q in range(4):
            dx, dy, dt = deltas[4 * i + q]
            kS.append((u1 * icos(th_s) + dx, u1 * isin(th_s) + dy))  # S' = u1 (cos, sin) + delta
            kth.append(om_s)  # (3)
            kom.append(-rc.gamma * om_s + u2 + dt)  # (6)
            if q < 3:
                a = h / 2 if q < 2 else h
                th_s, om_s = th + a * kth[-1], om + a * kom[-1]
        Sx = Sx + (h / 6) * (kS[0][0] + 2 * kS[1][0] + 2 * kS[2][0] + kS[3][0])
        Sy = Sy + (h / 6) * (kS[0][1] + 2 * kS[1][1] + 2 * kS[2][1] + kS[3][1])
        th = th + (h / 6) * (kth[0] + 2 * kth[1] + 2 * kth[2] + kth[3])
        om = om + (h / 6) * (kom[0] + 2 * kom[1] + 2 * kom[2] + kom[3])
    turn = w * rc.Ts
    sx, sy = _rotate(icos(turn), isin(turn), Sx, Sy)
    return sx - gx, sy - gy, th - turn, om


def _integrals(rc: ReducedCell, tau: FloatInterval) -> dict[str, FloatInterval]:
    """The closed forms of the yaw loop at time(s) ``tau`` after the sample: ``decay = e^{-gamma
    tau}``, ``e = (1 - decay) / gamma`` and ``q = (tau - e) / gamma``."""
    gamma = FloatInterval.point(rc.gamma)
    decay = iexp(-(gamma * tau))
    e = (1.0 - decay) / gamma
    e = FloatInterval(np.maximum(e.lo, 0.0), np.minimum(e.hi, tau.hi))  # 0 <= e <= tau
    q = (tau - e) / gamma
    q = FloatInterval(np.maximum(q.lo, 0.0), q.hi)  # tau >= e
    return {"decay": decay, "e": e, "q": q}


def exact_flow(
    rc: ReducedCell, z: tuple[FloatInterval, ...], command: int, tau: FloatInterval
) -> tuple[FloatInterval, ...]:
    """An enclosure of the exact solution of the reduced system at every time in ``tau`` (within
    ``[0, Ts]``) from every state of the box ``z`` under a held ``command``, for every measurable
    disturbance in :func:`disturbance_box`.

    Variation of constants: ``omega(t) = omega_0 e^{-gamma t} + u2 e(t) + D_omega``,
    ``psi(t) = psi_0 - w t + omega_0 e(t) + u2 q(t) + D_psi`` (``|D_omega| <= dbar e``,
    ``|D_psi| <= dbar q``; each initial value appears once, so a box's width is not doubled), and
    ``sigma(t) = R(-w t) sigma_0 + u1 I(t) - u1r (sin(w t) / w,
    -2 sin^2(w t / 2) / w) + D_sigma`` with ``I(t) = int_0^t (cos chi, sin chi)``, ``chi(r) = psi_0
    - w t + int_0^r omega``: the integrand's change is bounded by the range of omega over the period
    (a second-order remainder), and ``D_sigma = R(-theta_r(t)) int delta`` lies in the disk of
    radius ``t`` times the planar bound."""
    cst = rc.constants(True)
    w, u1r = cst["w"], cst["u1r"]
    u1, u2 = command_inputs(rc, command, True)
    dx, _, dth = disturbance_box(rc)
    sx0, sy0, psi0, om0 = z
    c = _integrals(rc, tau)
    decay = c["decay"]  # omega_0 once: omega_0 - gamma omega_0 e = omega_0 e^{-gamma t}
    om = om0 * decay + u2 * c["e"] + dth * c["e"]
    psi = psi0 - w * tau + om0 * c["e"] + u2 * c["q"] + dth * c["q"]  # t - gamma q = e
    span = FloatInterval(np.zeros_like(c["e"].lo), c["e"].hi)  # e(r) for r in [0, t]
    fading = FloatInterval(np.minimum(decay.lo, 1.0), np.ones_like(decay.hi))  # e^{-gamma r}, r in [0, t]
    Om = om0 * fading + u2 * span + dth * span  # omega over [0, t]
    chi0 = psi0 - w * tau
    X = chi0 + FloatInterval(np.zeros_like(tau.lo), tau.hi) * Om
    half_t2 = isqr(tau) * 0.5
    Ic = tau * icos(chi0) - half_t2 * (isin(X) * Om)
    Is = tau * isin(chi0) + half_t2 * (icos(X) * Om)
    wt = w * tau
    sx, sy = _rotate(icos(wt), isin(wt), sx0, sy0)
    sin_half = isin(wt * 0.5)
    ref_x = u1r * (isin(wt) / w)
    ref_y = u1r * (-2.0 * isqr(sin_half) / w)
    return sx + u1 * Ic - ref_x + dx * tau, sy + u1 * Is - ref_y + dx * tau, psi, om
