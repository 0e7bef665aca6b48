"""Replay a flight: is a real run typical of the model?  A log's tracking error and fan
switching against the distribution of a study cell's simulated runs started at the log's
first state, under each assumption the log cannot tell apart.

``variants`` (velocity estimate, fan lag, disturbance: the variants and which one a log
contradicts), ``simulate`` (the cell with its reference shifted to the log's start, the logged start state,
the vehicles' measured errors and command changes), ``compare`` (bands, percentiles and the
pre-registered verdict), ``run`` (the command's work and its files).
"""

from ...util.moved import renamed_names
from .compare import (
    CORRECTION,
    MIN_INSIDE,
    QUANTILES,
    SWITCH_WINDOW,
    TYPICAL_RANGE,
    LogComparison,
    LogVerdict,
    compare,
    corrected_range,
    error_quantiles,
    percentile_of,
    verdict,
    window_rates,
)
from .run import (
    CSV_COLUMNS,
    Replay,
    ReplayOptions,
    ReplayPlan,
    VariantReplay,
    plan_replay,
    replay,
    replay_inputs,
    replay_json,
    replay_rows,
    save_replay,
)
from .simulate import (
    START_FIT_ROWS,
    SimulatedRuns,
    check_period,
    command_changes,
    replay_cell,
    simulate_runs,
    start_state,
)
from .variants import AXES, AXIS_NAMES, VELOCITIES, ModelVariant, explain, own_variant, variant_config, variants_of

__all__ = [
    "CORRECTION",
    "corrected_range",
    "MIN_INSIDE",
    "QUANTILES",
    "SWITCH_WINDOW",
    "TYPICAL_RANGE",
    "LogComparison",
    "LogVerdict",
    "compare",
    "error_quantiles",
    "percentile_of",
    "verdict",
    "window_rates",
    "CSV_COLUMNS",
    "Replay",
    "ReplayOptions",
    "ReplayPlan",
    "VariantReplay",
    "plan_replay",
    "replay",
    "replay_inputs",
    "replay_json",
    "replay_rows",
    "save_replay",
    "START_FIT_ROWS",
    "SimulatedRuns",
    "check_period",
    "command_changes",
    "replay_cell",
    "simulate_runs",
    "start_state",
    "AXES",
    "AXIS_NAMES",
    "VELOCITIES",
    "ModelVariant",
    "explain",
    "own_variant",
    "variant_config",
    "variants_of",
]

#: names renamed for what they are: the old ones still import, with a warning
__getattr__ = renamed_names(
    __name__,
    {
        "Comparison": "LogComparison",
        "Verdict": "LogVerdict",
        "error_bands": "error_quantiles",
        "Variant": "ModelVariant",
    },
    globals(),
)
