"""Core layer: pure JAX (MODEL.md §1-7).

``checks`` (validators), ``params`` (vehicle, gains, run settings), ``reference``
(trajectories and the flat map (8)-(9)), ``feasibility`` (margins of (10)), ``plant``
(ODE (1)-(6), Table 2, RK4), ``controller`` (the cascade law (11)-(30)), ``baselines``
(continuous / nearest-action controllers), ``disturbances`` (noise and input
disturbances), ``keys`` (random streams), ``simulate`` (the sampled-data closed loop).
Imports only :mod:`hovercraft_jax.util`.
"""

from .baselines import (
    BASELINE_MODES,
    baseline_commands,
    baseline_inputs,
    baseline_widths,
    ideal_commands,
    nearest_action,
)
from .checks import Choice, Interval, Predicate, Vector, field_check, is_concrete, param, validate_fields
from .controller import ControlOutput, cascade_control, hysteresis_sign, velocity_estimate
from .disturbances import (
    DISTURBANCE_MODELS,
    Disturbance,
    disturbance_fn,
    draw_constant,
    draw_disturbance,
    draw_noise,
    parametric_disturbance,
)
from .feasibility import (
    d_feasibility_margin,
    d_feasibility_slack,
    fan_forces_needed,
    feasibility_margin,
    feasibility_slack,
    reference_inputs,
)
from .keys import STREAMS, stream, vehicle_key
from .params import CONTROLLERS, NONNEGATIVE, POSITIVE, REAL, VELOCITY_MODES, Gains, RunSettings, VehicleParams
from .plant import (
    Actuator,
    dynamics,
    fan_commands,
    fan_forces,
    integrate,
    integrate_inputs,
    normalised_inputs,
    rk4_step,
    table2,
)
from .reference import (
    Circle,
    FlatReference,
    FunctionReference,
    Lissajous,
    Spline,
    StackedReference,
    as_trajectory,
    derivatives,
    flat_reference,
    wrap,
)
from .simulate import (
    Scenario,
    SimState,
    StepOutput,
    broadcast_tree,
    initial_state,
    rollout,
    scenario_axes,
    simulate_batch,
    single_run,
    step,
)

__all__ = [
    "Interval",
    "Choice",
    "Vector",
    "Predicate",
    "param",
    "validate_fields",
    "is_concrete",
    "field_check",
    "VehicleParams",
    "Gains",
    "RunSettings",
    "POSITIVE",
    "NONNEGATIVE",
    "REAL",
    "VELOCITY_MODES",
    "CONTROLLERS",
    "Circle",
    "Lissajous",
    "Spline",
    "FunctionReference",
    "StackedReference",
    "as_trajectory",
    "FlatReference",
    "derivatives",
    "flat_reference",
    "wrap",
    "reference_inputs",
    "d_feasibility_slack",
    "feasibility_slack",
    "d_feasibility_margin",
    "feasibility_margin",
    "fan_forces_needed",
    "Actuator",
    "fan_commands",
    "fan_forces",
    "table2",
    "normalised_inputs",
    "dynamics",
    "rk4_step",
    "integrate",
    "integrate_inputs",
    "hysteresis_sign",
    "ControlOutput",
    "cascade_control",
    "velocity_estimate",
    "BASELINE_MODES",
    "baseline_widths",
    "baseline_inputs",
    "nearest_action",
    "ideal_commands",
    "baseline_commands",
    "DISTURBANCE_MODELS",
    "Disturbance",
    "draw_noise",
    "draw_constant",
    "draw_disturbance",
    "disturbance_fn",
    "parametric_disturbance",
    "STREAMS",
    "vehicle_key",
    "stream",
    "Scenario",
    "SimState",
    "StepOutput",
    "initial_state",
    "step",
    "rollout",
    "simulate_batch",
    "scenario_axes",
    "broadcast_tree",
    "single_run",
]
