"""The commands the cascade law can give from a box of reduced states: the measurement is the state
plus any admissible noise, and the hysteresis memory is any sign (a free +-1, sound whatever the
past), so a box of states maps to a *set* of the four sign pairs of Table 2.

The law's signals in the reduced coordinates (``lambda = beta``; the measured ``sigma-hat``,
``psi-hat = theta-hat - theta_r``, ``omega-hat``), generic over floats and intervals:

    s1 = cos psi sigma_x + sin psi sigma_y,  s2 = -sin psi sigma_x + cos psi sigma_y        (15)
    theta_err = wrap(psi + sat(k s2, theta_max))                                       (20), (22)
    s2' = u1r sin psi - omega s1                                               (17), delta = 0
    theta_d' = w - k s2' 1{|k s2| < theta_max}                                               (21)
    s_theta = omega - theta_d' + lam_theta theta_err                                         (27)

and ``sign u1 = -sgn_eps(s1)`` (19), ``sign u2 = -sgn_eps_theta(s_theta)`` (30).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .interval import FloatInterval, icos, isin, isqr, isqrt
from .reduced import COMMANDS, ReducedCell

__all__ = ["law_signals", "noise_box", "command_set", "SIGNAL_SLACK"]

#: absolute widening [m/s, rad/s] of each switching signal before its sign is read: the command set
#: then holds the commands of the law evaluated in float64 (its signals are O(1), their rounding
#: O(1e-15)); a float32 evaluation rounds at O(1e-7) and is not covered
SIGNAL_SLACK = 1e-9


def _clip(x: Any, a: float) -> Any:
    if isinstance(x, FloatInterval):
        return FloatInterval(np.clip(x.lo, -a, a), np.clip(x.hi, -a, a))
    return np.clip(x, -a, a)


def _unsaturated(ks2: Any, a: float) -> Any:
    """``1{|k s2| < theta_max}``: of an interval, [0, 1] where it straddles the edge."""
    if not isinstance(ks2, FloatInterval):
        return (np.abs(ks2) < a).astype(float)
    inside = (ks2.lo > -a) & (ks2.hi < a)
    outside = (ks2.hi <= -a) | (ks2.lo >= a)
    return FloatInterval(np.where(inside, 1.0, 0.0), np.where(outside, 0.0, 1.0))


def _wrap(x: Any) -> Any:
    """wrap into (-pi, pi] (22): of an interval inside (-pi, pi) the identity, else [-pi, pi]."""
    if not isinstance(x, FloatInterval):
        return np.mod(x + np.pi, 2 * np.pi) - np.pi
    inside = (x.lo > -3.14159) & (x.hi < 3.14159)
    return FloatInterval(np.where(inside, x.lo, -np.pi), np.where(inside, x.hi, np.pi))


def law_signals(rc: ReducedCell, meas: tuple[Any, ...]) -> tuple[Any, Any]:
    """``(s1, s_theta)`` [m/s, rad/s] of the measured reduced state ``meas`` (floats or intervals)."""
    interval = any(isinstance(v, FloatInterval) for v in meas)
    cst = rc.constants(interval)
    sx, sy, psi, om = meas
    c, s = icos(psi), isin(psi)
    s1 = c * sx + s * sy  # (15)
    s2 = c * sy - s * sx  # (15)
    ks2 = rc.k * s2
    theta_err = _wrap(psi + _clip(ks2, rc.theta_max))  # (20), (22)
    ds2 = cst["u1r"] * s - om * s1  # (17) at delta = 0, lambda = beta
    dtheta_d = cst["w"] - rc.k * ds2 * _unsaturated(ks2, rc.theta_max)  # (21)
    s_theta = om - dtheta_d + rc.lam_theta * theta_err  # (27)
    return s1, s_theta


def noise_box(rc: ReducedCell, z: tuple[FloatInterval, ...]) -> tuple[FloatInterval, ...]:
    """The measured reduced states of the box ``z``: ``sigma-hat = sigma + R(-theta_r)(nu_v + lambda
    nu_p)`` (in the disk of radius ``sqrt(a_x^2 + a_y^2)``, ``a_i = nu_{v,i} + lambda nu_{p,i}``,
    over every rotation), ``psi-hat = psi + nu_theta``, ``omega-hat = omega + nu_omega``."""
    n = [FloatInterval.point(x) for x in rc.noise]
    beta = FloatInterval.point(rc.beta)
    ax, ay = n[3] + beta * n[0], n[4] + beta * n[1]
    r = isqrt(isqr(ax) + isqr(ay)).hi
    sym = [
        FloatInterval(-r, r),
        FloatInterval(-r, r),
        FloatInterval(-n[2].hi, n[2].hi),
        FloatInterval(-n[5].hi, n[5].hi),
    ]
    return tuple(zi + si for zi, si in zip(z, sym, strict=True))


def command_set(rc: ReducedCell, z: tuple[FloatInterval, ...]) -> np.ndarray:
    """Which of the four :data:`~.reduced.COMMANDS` the law may give from some state of each box of
    ``z`` under some admissible noise and some held sign: boolean, shape ``(4,) + box shape``.

    ``sgn_eps(s)`` may be +1 where ``s >= -eps`` somewhere (above ``eps`` it is; inside the band the
    held sign may be), and -1 where ``s <= eps`` somewhere."""
    s1, st = law_signals(rc, noise_box(rc, z))
    may = {}
    for name, sig, eps in (("1", s1, rc.eps), ("2", st, rc.eps_theta)):
        lo, hi = sig.lo - SIGNAL_SLACK, sig.hi + SIGNAL_SLACK
        may[name, 1] = hi >= -eps  # sgn_eps = +1 possible: sign u = -1
        may[name, -1] = lo <= eps  # sgn_eps = -1 possible: sign u = +1
    # sign u = -sgn_eps (19), (30)
    return np.stack([may["1", -su1] & may["2", -su2] for su1, su2 in COMMANDS])
