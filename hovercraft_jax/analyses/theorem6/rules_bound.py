"""Moved to :mod:`hovercraft_jax.analyses.theorem6` (the rules of claims 3 and 4, now in claim3_floor and
claim4_smallness); this path still imports, with a warning."""

from ...util.moved import moved_module

__getattr__ = moved_module(__name__, "hovercraft_jax.analyses.theorem6")
