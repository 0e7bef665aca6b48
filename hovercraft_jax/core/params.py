"""Parameter pytrees: vehicle, gains and run settings (MODEL.md §7).

Every numeric field is a pytree *leaf*, so a changed value never recompiles a
jitted function and a whole parameter set can be vmapped.  Fields that fix array
shapes or code paths (RK4 substeps, velocity-estimation mode, disturbance model)
are static metadata.

Validation runs in ``__post_init__`` on concrete values (Python or NumPy numbers
and arrays; ``RunSettings`` also asks for a duration that is a whole multiple of ``Ts``,
:func:`is_multiple`, the rule the study check uses) and is skipped for tracers, so the dataclasses can be rebuilt inside
``jit``/``vmap``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import jax
import numpy as np

from .checks import Choice, Interval, Predicate, is_concrete, param, validate_fields

__all__ = [
    "VehicleParams",
    "Gains",
    "RunSettings",
    "POSITIVE",
    "NONNEGATIVE",
    "REAL",
    "VELOCITY_MODES",
    "CONTROLLERS",
    "PLUGIN_SPEC",
    "CONTROLLER_CHECK",
    "MULTIPLE_RTOL",
    "is_multiple",
]

#: the intervals the parameters use
POSITIVE = Interval(0.0)
NONNEGATIVE = Interval(0.0, low_open=False)
REAL = Interval()

#: relative tolerance of :func:`is_multiple` (float32 run.Ts values pass)
MULTIPLE_RTOL = 1e-6


def is_multiple(x: float, step: float) -> bool:
    """Whether ``x`` is a positive whole multiple of ``step`` (``x / step`` within
    ``MULTIPLE_RTOL`` relative of an integer >= 1): the one rule for durations, trace
    periods and holds against ``run.Ts``, used by :class:`RunSettings` and the study check."""
    m = float(x) / float(step)
    if not math.isfinite(m):
        return False
    return round(m) >= 1 and abs(m - round(m)) <= MULTIPLE_RTOL * max(1.0, m)


VELOCITY_MODES = ("state", "fd")
#: the built-in control laws (:mod:`~hovercraft_jax.core.control_law`)
CONTROLLERS = ("paper", "nearest", "continuous")
#: a plugin law: ``module:attr`` (dotted names), optionally ``@/absolute/study.toml`` (the study
#: whose folder holds the module)
PLUGIN_SPEC = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*(\.[A-Za-z_]\w*)*(@/.+)?$")
#: a controller name: a built-in law or a plugin spec
CONTROLLER_CHECK = Predicate(
    lambda v: isinstance(v, str) and (v in CONTROLLERS or bool(PLUGIN_SPEC.match(v))),
    f"one of {', '.join(repr(c) for c in CONTROLLERS)} or a plugin 'module:attr'",
)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class VehicleParams:
    """Physical parameters of the RC-hovercraft, SI units (MODEL.md §1, §7).

    m: mass [kg]; J: yaw inertia [kg m^2]; l: fan lever arm [m];
    b_lin: linear drag [kg/s]; b_rot: yaw drag [kg m^2/s];
    F_fwd, F_rev: forward and reverse thrust of one fan [N].
    """

    m: Any = param(0.80, POSITIVE, doc="mass [kg]")
    J: Any = param(0.0090, POSITIVE, doc="yaw inertia [kg m^2]")
    l: Any = param(0.075, POSITIVE, doc="fan lever arm [m]")
    b_lin: Any = param(0.60, NONNEGATIVE, doc="linear drag [kg/s]")
    b_rot: Any = param(0.0045, NONNEGATIVE, doc="yaw drag [kg m^2/s]")
    F_fwd: Any = param(0.40, POSITIVE, doc="forward thrust of one fan [N]")
    F_rev: Any = param(0.40, POSITIVE, doc="reverse thrust of one fan [N]")

    def __post_init__(self) -> None:
        validate_fields(self, "vehicle")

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
        """Yaw acceleration of one fan forward, F_fwd l/J [rad/s^2]."""
        return self.F_fwd * self.l / self.J

    @property
    def U2_rev(self) -> Any:
        """Yaw acceleration of one fan in reverse, F_rev l/J [rad/s^2]."""
        return self.F_rev * self.l / self.J

    @property
    def U2(self) -> Any:
        """Torque authority of Table 2 and (10), min(F_fwd, F_rev) l/J [rad/s^2]."""
        return jax.numpy.minimum(self.F_fwd, self.F_rev) * self.l / self.J


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Gains:
    """Controller gains (MODEL.md §3-4).

    lam: position-loop gain lambda [1/s] (13); k: orientation-reference gain [s/m] (20);
    lam_theta: orientation-loop gain [1/s] (27); eps, eps_theta: hysteresis half-widths
    of (19) [m/s] and (30) [rad/s]; theta_max: saturation of (20) [rad], in (0, pi/2].
    """

    lam: Any = param(1.0, POSITIVE, doc="position-loop gain lambda [1/s] (13)")
    k: Any = param(1.0, POSITIVE, doc="orientation-reference gain [s/m] (20)")
    lam_theta: Any = param(6.0, POSITIVE, doc="orientation-loop gain [1/s] (27)")
    eps: Any = param(0.05, NONNEGATIVE, doc="hysteresis half-width of (19) [m/s]")
    eps_theta: Any = param(0.05, NONNEGATIVE, doc="hysteresis half-width of (30) [rad/s]")
    # pi/2 computed in float32 or float64 is tolerated
    theta_max: Any = param(math.pi / 2, Interval(0.0, math.pi / 2 + 1e-6), doc="saturation of (20) [rad]")

    def __post_init__(self) -> None:
        validate_fields(self, "gains")


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class RunSettings:
    """Sampled-data run settings (MODEL.md §5, §7).

    Ts: control (camera) period [s]; substeps: RK4 steps per period (static);
    duration: simulated time [s]; velocity: ``"state"`` (velocities from the measured
    state) or ``"fd"`` (finite differences of measured position and angle), static;
    family: +1 forward, -1 backward reference family (8); controller: the control
    law (static): ``"paper"`` is (19)/(30) with Table 2, ``"nearest"`` and ``"continuous"`` the
    baselines, ``"module:attr@STUDY"`` a plugin (:func:`~.control_law.law_of`).
    """

    Ts: Any = param(0.04, POSITIVE, doc="control (camera) period [s]")
    duration: Any = param(80.0, POSITIVE, doc="simulated time [s]")
    substeps: int = param(4, Interval(0, 1000, integer=True), static=True, doc="RK4 steps per control period")
    velocity: str = param("state", Choice(VELOCITY_MODES), static=True, doc="velocity estimate")
    family: Any = param(1.0, Choice((1, -1)), doc="reference family: +1 forward, -1 backward (8)")
    controller: str = param("paper", CONTROLLER_CHECK, static=True, doc="control law")

    def __post_init__(self) -> None:
        validate_fields(self, "run")
        if is_concrete(self.Ts) and is_concrete(self.duration):  # tracers pass unchecked
            pairs = np.broadcast(np.asarray(self.duration, float), np.asarray(self.Ts, float))
            if not all(is_multiple(d, ts) for d, ts in pairs):
                raise ValueError(
                    f"run.duration = {self.duration!r}: allowed is a positive multiple of run.Ts = {self.Ts!r}"
                )

    def n_samples(self) -> int:
        """Number of control samples in ``duration`` (host-side, static)."""
        return int(round(float(self.duration) / float(self.Ts)))
