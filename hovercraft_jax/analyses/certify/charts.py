"""Coordinates for the grid of the invariance check, generic over floats and intervals.

``state``: the reduced state ``z = (sigma_x, sigma_y, psi, omega)`` itself.  ``law``: the law's own
signals ``y = (s1, s2, theta_err, omega)`` of the true state (15), (20), (22): ``s = R(psi) (s1,
s2)`` turns with the vehicle, and ``theta_err = psi + sat(k s2)``, so the slow loop (``s2`` pulled
back through the heading) and the fast one (``theta_err``) lie along grid axes instead of turning
across them.  The map between them is one-to-one where ``|k s2| < theta_max`` (the chart's domain).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .interval import FloatInterval, icos, isin

__all__ = ["Chart", "CHARTS"]


def _sat(x: Any, a: float) -> Any:
    if isinstance(x, FloatInterval):
        return FloatInterval(np.clip(x.lo, -a, a), np.clip(x.hi, -a, a))
    return np.clip(x, -a, a)


@dataclass(frozen=True)
class Chart:
    """``name``: ``"state"`` or ``"law"``; ``k`` [s/m] and ``theta_max`` [rad]: the gains of (20)."""

    name: str
    k: float = 1.0
    theta_max: float = np.pi / 2

    def to_state(self, y: tuple[Any, ...]) -> tuple[Any, ...]:
        """Chart coordinates -> ``z`` (an enclosure for intervals)."""
        if self.name == "state":
            return tuple(y)
        s1, s2, te, om = y
        psi = te - _sat(self.k * s2, self.theta_max)
        c, s = icos(psi), isin(psi)
        return c * s1 - s * s2, s * s1 + c * s2, psi, om

    def to_chart(self, z: tuple[Any, ...]) -> tuple[Any, ...]:
        """``z`` -> chart coordinates (an enclosure for intervals)."""
        if self.name == "state":
            return tuple(z)
        sx, sy, psi, om = z
        c, s = icos(psi), isin(psi)
        s1, s2 = c * sx + s * sy, c * sy - s * sx  # (15)
        return s1, s2, psi + _sat(self.k * s2, self.theta_max), om  # (20), (22)


CHARTS = ("state", "law")
