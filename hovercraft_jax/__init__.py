"""hovercraft-jax: JAX-vectorised Monte Carlo robustness analyser for the discrete-input
cascade tracking law of Chaos et al. (2013).  See MODEL.md for the equations."""

from .controller import ControlOutput, cascade_control, hysteresis_sign
from .disturbances import Disturbance, draw_disturbance
from .feasibility import d_feasibility_margin, feasibility_margin
from .model import dynamics, rk4_step, table2
from .params import Gains, RunSettings, VehicleParams
from .reference import Circle, FlatReference, Lissajous, derivatives, flat_reference, wrap
from .simulate import Scenario, SimState, StepOutput, initial_state, rollout, simulate_batch, step

__version__ = "0.1.0"

__all__ = [
    "Circle", "ControlOutput", "Disturbance", "FlatReference", "Gains", "Lissajous", "RunSettings",
    "Scenario", "SimState", "StepOutput", "VehicleParams", "cascade_control", "d_feasibility_margin",
    "derivatives", "draw_disturbance", "dynamics", "feasibility_margin", "flat_reference",
    "hysteresis_sign", "initial_state", "rk4_step", "rollout", "simulate_batch", "step", "table2", "wrap",
]
