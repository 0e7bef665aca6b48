"""hovercraft-jax: JAX-vectorised Monte Carlo robustness analyser for the discrete-input
cascade tracking law of Chaos et al. (2013).  See MODEL.md for the equations."""

from .core.controller import ControlOutput, cascade_control, hysteresis_sign
from .core.disturbances import Disturbance, draw_disturbance
from .core.feasibility import d_feasibility_margin, feasibility_margin
from .core.params import Gains, RunSettings, VehicleParams
from .core.plant import dynamics, rk4_step, table2
from .core.reference import Circle, FlatReference, Lissajous, derivatives, flat_reference, wrap
from .core.simulate import Scenario, SimState, StepOutput, initial_state, rollout, simulate_batch, step
from .util.provenance import package_version

__version__ = package_version()

__all__ = [
    "Circle",
    "ControlOutput",
    "Disturbance",
    "FlatReference",
    "Gains",
    "Lissajous",
    "RunSettings",
    "Scenario",
    "SimState",
    "StepOutput",
    "VehicleParams",
    "cascade_control",
    "d_feasibility_margin",
    "derivatives",
    "draw_disturbance",
    "dynamics",
    "feasibility_margin",
    "flat_reference",
    "hysteresis_sign",
    "initial_state",
    "rk4_step",
    "rollout",
    "simulate_batch",
    "step",
    "table2",
    "wrap",
]
