"""Global sensitivity analysis of a study's Monte Carlo: first-order and total Sobol' indices
of the input groups (vehicle parameters, gains, fans, disturbance, start, measurement noise)
for each cell's ultimate bound, its exceedance of the cell's p90 and convergence, with
bootstrap intervals (the ``sensitivity`` command)."""

from .estimator import SobolEstimate, bootstrap_rng, sobol_groups
from .groups import DUMMY, FAMILIES, GROUP_NAMES, INPUT_GROUPS, drawn_groups, group_label, group_mask, resolve_groups
from .options import (
    OUTPUTS,
    SENSITIVITY_KEYS,
    SensitivityOptions,
    check_sensitivity_study,
    sensitivity_option_error,
    sensitivity_options,
)
from .output import (
    BarSeries,
    HeatSeries,
    bar_name,
    bar_series,
    heat_series,
    output_names,
    save_sensitivity,
    sensitivity_columns,
    sensitivity_document,
    sensitivity_rows,
)
from .run import CellSensitivity, design_outputs, design_rows, run_sensitivity, sensitivity_cell, study_groups

__all__ = [
    "SobolEstimate",
    "bootstrap_rng",
    "sobol_groups",
    "DUMMY",
    "FAMILIES",
    "GROUP_NAMES",
    "INPUT_GROUPS",
    "drawn_groups",
    "group_label",
    "group_mask",
    "resolve_groups",
    "OUTPUTS",
    "SENSITIVITY_KEYS",
    "SensitivityOptions",
    "check_sensitivity_study",
    "sensitivity_option_error",
    "sensitivity_options",
    "BarSeries",
    "HeatSeries",
    "bar_name",
    "bar_series",
    "heat_series",
    "output_names",
    "save_sensitivity",
    "sensitivity_columns",
    "sensitivity_document",
    "sensitivity_rows",
    "CellSensitivity",
    "design_outputs",
    "design_rows",
    "run_sensitivity",
    "sensitivity_cell",
    "study_groups",
]
