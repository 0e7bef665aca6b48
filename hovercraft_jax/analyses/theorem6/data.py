"""Moved to :mod:`hovercraft_jax.analyses.theorem6.sweeps` (the sub-study sweeps: SweepData, run_sweeps,
load_sub_studies, ...); this path still imports, with a warning."""

from ...util.moved import moved_module

__getattr__ = moved_module(__name__, "hovercraft_jax.analyses.theorem6.sweeps")
