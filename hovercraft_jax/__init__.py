"""hovercraft-jax: JAX-vectorised Monte Carlo robustness analyser for the discrete-input
cascade tracking law of Chaos et al. (2013).  See docs/model.md for the equations.

The user API of the core layer is re-exported here, and :func:`load_sweep` (a finished sweep
folder as an ``xarray.Dataset``; loaded on first use, so ``import hovercraft_jax`` does not load
the study layer and xarray); the layers themselves are
:mod:`hovercraft_jax.core` (pure JAX), :mod:`hovercraft_jax.mc` (Monte Carlo engine),
:mod:`hovercraft_jax.study`, :mod:`hovercraft_jax.analyses`, :mod:`hovercraft_jax.figures`,
:mod:`hovercraft_jax.cli` and :mod:`hovercraft_jax.util`.
"""

from typing import Any

from .core import (
    Circle,
    ControlOutput,
    Disturbance,
    FlatReference,
    FunctionReference,
    Gains,
    Lissajous,
    RunSettings,
    Scenario,
    SimState,
    Spline,
    StepOutput,
    VehicleParams,
    as_trajectory,
    cascade_control,
    d_feasibility_margin,
    derivatives,
    draw_disturbance,
    dynamics,
    feasibility_margin,
    flat_reference,
    hysteresis_sign,
    initial_state,
    rk4_step,
    rollout,
    simulate_batch,
    single_run,
    step,
    table2,
    wrap,
)
from .util.provenance import package_version

__version__ = package_version()

__all__ = [
    "Circle",
    "ControlOutput",
    "Disturbance",
    "FlatReference",
    "FunctionReference",
    "Gains",
    "Lissajous",
    "RunSettings",
    "Scenario",
    "SimState",
    "Spline",
    "StepOutput",
    "VehicleParams",
    "as_trajectory",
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
    "single_run",
    "step",
    "table2",
    "wrap",
    "load_sweep",
]


def __getattr__(name: str) -> Any:
    """``load_sweep``, imported on first use (PEP 562): the study layer and xarray take about a second
    to load, which every ``hovercraft-mc`` command would otherwise pay."""
    if name == "load_sweep":
        from .study.dataset import load_sweep  # noqa: PLC0415 - the deliberate lazy load described above

        return load_sweep
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
