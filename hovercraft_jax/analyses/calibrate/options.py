"""What a calibration fits and holds: the user's mass and lever arm, ``--hold NAME=VALUE``,
the disturbance switch, the window length, the RK4 substeps and the camera-noise level;
the pre-registered identifiability thresholds."""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from scipy.stats import chi2

from ...core.params import VehicleParams
from .problem import DISTURBANCE_KEYS, VEHICLE_KEYS

__all__ = [
    "HOLDABLE",
    "LAG_DETECT",
    "LAG_BOUND",
    "TAU_MIN_PERIODS",
    "TAU_PROFILE_MAX",
    "PROFILE_BISECTIONS",
    "CORRELATION_LIMIT",
    "RELATIVE_STDERR_LIMIT",
    "WINDOW_S",
    "SUBSTEPS",
    "CalibrationOptions",
    "parse_hold",
]

#: names ``--hold`` accepts: the vehicle parameters and the disturbance components (every log)
HOLDABLE = (*VEHICLE_KEYS, *DISTURBANCE_KEYS)
#: a pair of fitted parameters with |correlation| at or above this is confounded (the issue's rule)
CORRELATION_LIMIT = 0.95
#: a fitted parameter whose standard error exceeds this multiple of |value| is not determined
RELATIVE_STDERR_LIMIT = 1.0
#: default multiple-shooting window [s]
WINDOW_S = 4.0
#: ``--fit-lag``: the lag is *detected* when the ideal-fans cost exceeds the fan-lag fit's by more
#: than this many variance factors (the likelihood-ratio statistic; chi2(1) at 95 %: one more unknown)
LAG_DETECT = float(chi2.ppf(0.95, 1))
#: ``--fit-lag`` without a detected lag: the bound is the tau where the profile cost (every other
#: unknown refitted) exceeds the lag family's least cost by this many variance factors (chi2(1) at
#: 90 %: a one-sided 95 % upper bound, as the likelihood ratio at the boundary tau = 0 is half chi2(0),
#: half chi2(1))
LAG_BOUND = float(chi2.ppf(0.90, 1))
#: the fan-lag fit keeps tau at least this many control periods (exp(-400) is 0 in any float: the
#: fans are settled within every stage, the lag family's limit tau -> 0+)
TAU_MIN_PERIODS = 0.0025
#: the bound search gives up above this fan time constant [s] (a lag of 1 s would be no fan)
TAU_PROFILE_MAX = 1.0
#: halvings of the bracketing factor 2 in the bound search (2^(1/64): the bound to about 1 %)
PROFILE_BISECTIONS = 6
#: default RK4 steps per control period of the fit (RK4's error at h = Ts = 0.04 s is far
#: below any camera's noise: a 60 s figure-eight fits to the same 5 digits with 1 and 4)
SUBSTEPS = 1


@dataclass(frozen=True)
class CalibrationOptions:
    """Options of one calibration.

    m: the weighed mass [kg]; l: the measured lever arm [m]; hold: values [SI] of
    parameters not to fit (vehicle keys; ``dx``, ``dy``, ``dtheta`` hold that component in
    every log); disturbance: fit a constant disturbance per log (else all are 0);
    window_s: multiple-shooting window [s]; substeps: RK4 steps per period; camera_noise:
    ``(sigma_xy [m], sigma_theta [rad])`` standard deviations of the camera's pose noise, or
    ``None`` to estimate them from the residuals; fit_lag: fit the fan time constant and
    choose the command delay (0 or 1 samples; else ideal fans, no delay).  ``nominal``: the
    values a parameter is held at when the logs cannot determine it (MODEL.md defaults,
    with the user's m and l).
    """

    m: float
    l: float
    hold: Mapping[str, float] = field(default_factory=dict)
    disturbance: bool = True
    window_s: float = WINDOW_S
    substeps: int = SUBSTEPS
    camera_noise: tuple[float, float] | None = None
    fit_lag: bool = False

    def __post_init__(self) -> None:
        VehicleParams(m=self.m, l=self.l)  # the parameters' own checks
        for name, value in self.hold.items():
            if name not in HOLDABLE:
                raise ValueError(f"--hold {name}: allowed names are {', '.join(HOLDABLE)}")
            if name in VEHICLE_KEYS:
                try:
                    VehicleParams(**{name: value})
                except ValueError as exc:
                    raise ValueError(f"--hold {name}={value!r}: {str(exc).partition(': ')[2]}") from None
            elif not math.isfinite(value):
                raise ValueError(f"--hold {name}={value!r}: allowed is a finite number")
        if not (self.window_s > 0 and math.isfinite(self.window_s)):
            raise ValueError(f"window = {self.window_s!r}: allowed is a positive number of seconds")
        if self.substeps < 1:
            raise ValueError(f"substeps = {self.substeps!r}: allowed is an integer >= 1")
        if self.camera_noise is not None and not all(s > 0 and math.isfinite(s) for s in self.camera_noise):
            raise ValueError(f"camera noise = {self.camera_noise!r}: allowed is two positive numbers")

    @property
    def nominal(self) -> VehicleParams:
        """MODEL.md's default vehicle with the user's m and l (and the held values)."""
        held = {k: v for k, v in self.hold.items() if k in VEHICLE_KEYS}
        return VehicleParams(m=self.m, l=self.l, **held)


def parse_hold(text: str) -> tuple[str, float]:
    """``NAME=VALUE`` of ``--hold`` (one line on error, with did-you-mean)."""
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep:
        raise ValueError(f"--hold {text!r}: allowed is NAME=VALUE, NAME one of {', '.join(HOLDABLE)}")
    if name not in HOLDABLE:
        close = difflib.get_close_matches(name, HOLDABLE, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise ValueError(f"--hold {name}{hint}: allowed names are {', '.join(HOLDABLE)}")
    try:
        v = float(value)
    except ValueError:
        raise ValueError(f"--hold {name}={value!r}: allowed is a number") from None
    return name, v
