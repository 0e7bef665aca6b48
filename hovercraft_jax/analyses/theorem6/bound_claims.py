"""Moved to :mod:`hovercraft_jax.analyses.theorem6` (the registry entries of claims 1-4, now in claim1_boundedness
... claim4_smallness); this path still imports, with a warning."""

from ...util.moved import moved_module

__getattr__ = moved_module(__name__, "hovercraft_jax.analyses.theorem6")
