"""Monte Carlo layer: arrays in, arrays out.

``cell`` (a cell: what its vehicles share), ``draws`` (per-vehicle draws), ``inputs`` (a
vehicle's random inputs and their standard-normal representation), ``metrics`` (streaming
per-vehicle summaries), ``closed_loop`` (one batch's closed loop and metrics), ``engine``
(chunked, sharded runs), ``summary`` (cell summaries), ``stats`` (intervals and fits),
``breakdown`` (the breakdown level of a series of levels).  Imports only
:mod:`hovercraft_jax.core`.
"""

from .breakdown import BREAK_CONVERGED, Breakdown, breakdown_level, level_state
from .cell import DEFAULT_ANGLE_THRESHOLDS, DEFAULT_THRESHOLDS, GAIN_FIELDS, VEHICLE_FIELDS, Cell, DrawSpec
from .draws import cell_scenario, draw_actuators, draw_vehicles
from .engine import (
    VEHICLE_AXIS,
    compile_chunk,
    run_candidates,
    run_cell,
    run_chunk,
    run_inputs,
    run_mixed,
    simulate_vehicles,
    trace_count,
    vehicle_mesh,
    with_trajectory,
)
from .inputs import (
    INPUT_COLUMNS,
    NOISE_COLUMN,
    PIECE_COLUMN,
    VehicleInputs,
    input_dim,
    inputs_from_normal,
    key_inputs,
    mixed_inputs,
    uniform_columns,
)
from .metrics import Metrics, init_metrics, update_metrics
from .paired import PairedDifference, paired_quantile_diff
from .summary import (
    SUMMARY_COLUMNS,
    SUMMARY_CONF,
    CellHealth,
    CellSummary,
    cell_health,
    converged_mask,
    settling_times,
    summarise_cell,
)

__all__ = [
    "BREAK_CONVERGED",
    "Breakdown",
    "breakdown_level",
    "level_state",
    "converged_mask",
    "DEFAULT_ANGLE_THRESHOLDS",
    "DEFAULT_THRESHOLDS",
    "GAIN_FIELDS",
    "VEHICLE_FIELDS",
    "Cell",
    "DrawSpec",
    "cell_scenario",
    "draw_actuators",
    "draw_vehicles",
    "VehicleInputs",
    "input_dim",
    "inputs_from_normal",
    "INPUT_COLUMNS",
    "NOISE_COLUMN",
    "PIECE_COLUMN",
    "key_inputs",
    "mixed_inputs",
    "uniform_columns",
    "VEHICLE_AXIS",
    "compile_chunk",
    "run_candidates",
    "run_cell",
    "run_chunk",
    "with_trajectory",
    "run_inputs",
    "run_mixed",
    "simulate_vehicles",
    "trace_count",
    "vehicle_mesh",
    "Metrics",
    "init_metrics",
    "update_metrics",
    "SUMMARY_COLUMNS",
    "SUMMARY_CONF",
    "cell_health",
    "CellHealth",
    "CellSummary",
    "settling_times",
    "summarise_cell",
    "PairedDifference",
    "paired_quantile_diff",
]
