"""Parameter pytrees: vehicle, gains and run settings (MODEL.md §7).

Every numeric field is a pytree *leaf*, so a changed value never recompiles a
jitted function and a whole parameter set can be vmapped.  Fields that fix array
shapes or code paths (RK4 substeps, velocity-estimation mode, disturbance model)
are static metadata.

Validation runs in ``__post_init__`` on concrete values (Python or NumPy numbers
and arrays) and is skipped for tracers, so the dataclasses can be rebuilt inside
``jit``/``vmap``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import jax
import numpy as np

__all__ = [
    "VehicleParams",
    "Gains",
    "RunSettings",
    "check_range",
    "replace",
]


def _static(default: Any) -> Any:
    return field(default=default, metadata={"static": True})


def _is_concrete(value: Any) -> bool:
    return isinstance(value, (int, float, np.ndarray, np.number)) and not isinstance(value, bool)


def check_range(
    name: str,
    value: Any,
    *,
    low: float = -math.inf,
    high: float = math.inf,
    low_open: bool = True,
    high_open: bool = False,
) -> None:
    """Raise ``ValueError`` naming ``name`` unless every element of ``value`` is
    finite and inside the interval.  Tracers pass unchecked."""
    if not _is_concrete(value):
        return
    arr = np.asarray(value, dtype=float)
    lb = "(" if low_open else "["
    rb = ")" if high_open else "]"
    allowed = f"{lb}{low:g}, {high:g}{rb}"
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: got {value!r}; must be finite and in {allowed}")
    ok_low = arr > low if low_open else arr >= low
    ok_high = arr < high if high_open else arr <= high
    if not (np.all(ok_low) and np.all(ok_high)):
        raise ValueError(f"{name}: got {value!r}; allowed range is {allowed}")


replace = dataclasses.replace


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class VehicleParams:
    """Physical parameters of the RC-hovercraft, SI units (MODEL.md §1, §7).

    m: mass [kg]; J: yaw inertia [kg m^2]; l: fan lever arm [m];
    b_lin: linear drag [kg/s]; b_rot: yaw drag [kg m^2/s];
    F_fwd, F_rev: forward and reverse thrust of one fan [N].
    """

    m: Any = 0.80
    J: Any = 0.0090
    l: Any = 0.075
    b_lin: Any = 0.60
    b_rot: Any = 0.0045
    F_fwd: Any = 0.40
    F_rev: Any = 0.40

    def __post_init__(self) -> None:
        for name in ("m", "J", "l", "F_fwd", "F_rev"):
            check_range(f"vehicle.{name}", getattr(self, name), low=0.0)
        for name in ("b_lin", "b_rot"):
            check_range(f"vehicle.{name}", getattr(self, name), low=0.0, low_open=False)

    @property
    def beta(self) -> Any:
        """Normalised linear drag beta = b_lin/m [1/s]."""
        return self.b_lin / self.m

    @property
    def gamma(self) -> Any:
        """Normalised yaw drag gamma = b_rot/J [1/s]."""
        return self.b_rot / self.J

    @property
    def U1_fwd(self) -> Any:
        """Largest forward force per unit mass F_fwd/m [m/s^2]."""
        return self.F_fwd / self.m

    @property
    def U1_rev(self) -> Any:
        """Largest reverse force per unit mass F_rev/m [m/s^2]."""
        return self.F_rev / self.m

    @property
    def U2_fwd(self) -> Any:
        return self.F_fwd * self.l / self.J

    @property
    def U2_rev(self) -> Any:
        return self.F_rev * self.l / self.J


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Gains:
    """Controller gains (MODEL.md §3-4).

    lam: position-loop gain lambda [1/s] (13); k: orientation-reference gain [s/m] (20);
    lam_theta: orientation-loop gain [1/s] (27); eps, eps_theta: hysteresis half-widths
    of (19) [m/s] and (30) [rad/s]; theta_max: saturation of (20) [rad], in (0, pi/2].
    """

    lam: Any = 1.0
    k: Any = 1.0
    lam_theta: Any = 6.0
    eps: Any = 0.05
    eps_theta: Any = 0.05
    theta_max: Any = math.pi / 2

    def __post_init__(self) -> None:
        for name in ("lam", "k", "lam_theta"):
            check_range(f"gains.{name}", getattr(self, name), low=0.0)
        for name in ("eps", "eps_theta"):
            check_range(f"gains.{name}", getattr(self, name), low=0.0, low_open=False)
        # tolerate pi/2 computed in float32 or float64
        check_range("gains.theta_max", getattr(self, "theta_max"), low=0.0, high=math.pi / 2 + 1e-6)


VELOCITY_MODES = ("state", "fd")
CONTROLLERS = ("paper", "nearest", "continuous")


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class RunSettings:
    """Sampled-data run settings (MODEL.md §5, §7).

    Ts: control (camera) period [s]; substeps: RK4 steps per period (static);
    duration: simulated time [s]; velocity: ``"state"`` (velocities from the measured
    state) or ``"fd"`` (finite differences of measured position and angle), static;
    family: +1 forward, -1 backward reference family (8); controller: the control
    law (static): ``"paper"`` is (19)/(30) with Table 2.
    """

    Ts: Any = 0.04
    duration: Any = 80.0
    substeps: int = _static(4)
    velocity: str = _static("state")
    family: Any = 1.0
    controller: str = _static("paper")

    def __post_init__(self) -> None:
        check_range("run.Ts", self.Ts, low=0.0)
        check_range("run.duration", self.duration, low=0.0)
        if not isinstance(self.substeps, (int, np.integer)) or isinstance(self.substeps, bool) or self.substeps < 1:
            raise ValueError(f"run.substeps: got {self.substeps!r}; must be an integer >= 1")
        if self.velocity not in VELOCITY_MODES:
            raise ValueError(f"run.velocity: got {self.velocity!r}; allowed: {', '.join(VELOCITY_MODES)}")
        if self.controller not in CONTROLLERS:
            raise ValueError(f"run.controller: got {self.controller!r}; allowed: {', '.join(CONTROLLERS)}")
        if _is_concrete(self.family) and float(np.asarray(self.family)) not in (1.0, -1.0):
            raise ValueError(f"run.family: got {self.family!r}; allowed: +1 (forward) or -1 (backward)")

    def n_samples(self) -> int:
        """Number of control samples in ``duration`` (host-side, static)."""
        return int(round(float(self.duration) / float(self.Ts)))
