"""Moved to :mod:`hovercraft_jax.study.run_cost` (the cost estimate of a run);
this path still imports, with a warning."""

from ..util.moved import moved_module

__getattr__ = moved_module(
    __name__, "hovercraft_jax.study.run_cost", {"Cost": "WorkCost", "combine": "combine_estimates"}
)
