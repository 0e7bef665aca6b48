"""Calibrate your own craft: fit J, b_lin, b_rot, F_fwd, F_rev (and a constant disturbance per
log) to flight logs by least squares through the project's own plant.

``problem`` (multiple-shooting windows and their residuals, jitted and vmapped, forward-mode
Jacobians), ``fit`` (Levenberg-Marquardt on the block-arrow normal equations, Gauss-Newton
covariance), ``options`` (what is fitted or held; the identifiability thresholds), ``run``
(the whole calibration, identifiability rounds, the fan-lag test, :class:`Calibration`),
``quality`` (the pre-registered whiteness and noise checks of a fit), ``files``
(``vehicle.toml`` and ``calibration.json``, written through the run folder).
"""

from ...util.moved import renamed_names
from .fit import FitResult, Layout, Normal, covariance, layout, levenberg_marquardt, normal_equations
from .options import (
    CORRELATION_LIMIT,
    HOLDABLE,
    LAG_BOUND,
    LAG_DETECT,
    RELATIVE_STDERR_LIMIT,
    SUBSTEPS,
    WINDOW_S,
    CalibrationOptions,
    parse_hold,
)
from .problem import (
    DISTURBANCE_KEYS,
    PRE_ROWS,
    TAU0,
    VEHICLE_KEYS,
    ResidualSettings,
    Windows,
    applied_commands,
    check_logs,
    make_windows,
    open_loop_rollout,
    settled_force,
    shared_period,
    vehicle_from_fit,
    window_jacobians,
    window_terms,
)
from .quality import QUALITY_RULE, RMS_LIMIT, WHITENESS_LAGS, WHITENESS_P, Quality, Whiteness, judge, whiteness
from .run import INITIAL_SIGMA, Calibration, Held, LagTest, LogFit, calibrate, not_excited

__all__ = [
    "FitResult",
    "Layout",
    "covariance",
    "layout",
    "levenberg_marquardt",
    "ResidualSettings",
    "Normal",
    "normal_equations",
    "CORRELATION_LIMIT",
    "HOLDABLE",
    "LAG_BOUND",
    "LAG_DETECT",
    "RELATIVE_STDERR_LIMIT",
    "SUBSTEPS",
    "WINDOW_S",
    "CalibrationOptions",
    "parse_hold",
    "DISTURBANCE_KEYS",
    "VEHICLE_KEYS",
    "Windows",
    "PRE_ROWS",
    "TAU0",
    "applied_commands",
    "settled_force",
    "make_windows",
    "open_loop_rollout",
    "shared_period",
    "vehicle_from_fit",
    "window_jacobians",
    "window_terms",
    "QUALITY_RULE",
    "RMS_LIMIT",
    "WHITENESS_LAGS",
    "WHITENESS_P",
    "Quality",
    "Whiteness",
    "judge",
    "whiteness",
    "INITIAL_SIGMA",
    "Calibration",
    "Held",
    "LagTest",
    "LogFit",
    "calibrate",
    "check_logs",
    "not_excited",
]

#: names renamed for what they are: the old ones still import, with a warning
__getattr__ = renamed_names(__name__, {"replay": "open_loop_rollout", "vehicle_of": "vehicle_from_fit"}, globals())
