"""Moved to :mod:`hovercraft_jax.study.trajectories` (reference
trajectories: waypoints, CSV samples, a Python function);
this path still imports, with a warning."""

from ..util.moved import moved_module

__getattr__ = moved_module(__name__, "hovercraft_jax.study.trajectories")
