"""hovercraft-jax: JAX-vectorised Monte Carlo robustness analyser for the discrete-input
cascade tracking law of Chaos et al. (2013).  See docs/model.md for the equations.

The user API of the core layer is re-exported here, and :func:`load_sweep` (a finished sweep
folder as an ``xarray.Dataset``), each loaded on first use, so ``import hovercraft_jax`` loads
neither JAX nor the study layer and xarray; the layers themselves are
:mod:`hovercraft_jax.core` (pure JAX), :mod:`hovercraft_jax.mc` (Monte Carlo engine),
:mod:`hovercraft_jax.study`, :mod:`hovercraft_jax.analyses`, :mod:`hovercraft_jax.figures`,
:mod:`hovercraft_jax.cli` and :mod:`hovercraft_jax.util`.
"""

import importlib
from typing import Any

from .util.provenance import package_version

__version__ = package_version()

#: the core layer's user API, imported on first use (PEP 562): ``import hovercraft_jax`` (and so
#: ``hovercraft-mc --help``) loads neither JAX nor the study layer until a name is used
_CORE = (
    "Circle",
    "ControlOutput",
    "Disturbance",
    "DisturbanceSettings",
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
)
_LAZY = {name: "hovercraft_jax.core" for name in _CORE} | {"load_sweep": "hovercraft_jax.study.dataset"}

__all__ = [*_CORE, "load_sweep"]


def __getattr__(name: str) -> Any:
    """A name of :data:`_LAZY`, imported from its module on first use."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])
