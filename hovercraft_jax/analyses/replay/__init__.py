"""Replay a flight: is a real run typical of the model?  A log's tracking error and fan
switching against the distribution of a study cell's simulated runs started at the log's
first state (issue #13, item 6).

``simulate`` (the cell with its reference shifted to the log's start, the logged start state,
the vehicles' measured errors and command changes), ``compare`` (bands, percentiles and the
pre-registered verdict), ``run`` (the command's work and its files).
"""

from .compare import (
    MIN_INSIDE,
    QUANTILES,
    SWITCH_WINDOW,
    TYPICAL_RANGE,
    Comparison,
    Verdict,
    compare,
    error_bands,
    percentile_of,
    verdict,
    window_rates,
)
from .run import CSV_COLUMNS, Replay, ReplayOptions, replay, replay_csv, replay_json, write_replay
from .simulate import (
    START_FIT_ROWS,
    SimulatedRuns,
    check_period,
    command_changes,
    replay_cell,
    simulate_runs,
    start_state,
)

__all__ = [
    "MIN_INSIDE",
    "QUANTILES",
    "SWITCH_WINDOW",
    "TYPICAL_RANGE",
    "Comparison",
    "Verdict",
    "compare",
    "error_bands",
    "percentile_of",
    "verdict",
    "window_rates",
    "CSV_COLUMNS",
    "Replay",
    "ReplayOptions",
    "replay",
    "replay_csv",
    "replay_json",
    "write_replay",
    "START_FIT_ROWS",
    "SimulatedRuns",
    "check_period",
    "command_changes",
    "replay_cell",
    "simulate_runs",
    "start_state",
]
