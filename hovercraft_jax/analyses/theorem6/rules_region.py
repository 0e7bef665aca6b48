"""Moved to :mod:`hovercraft_jax.analyses.theorem6` (the rules of claims 5 and 6, now in claim5_tradeoff and
claim6_dfeasibility); this path still imports, with a warning."""

from ...util.moved import moved_module

__getattr__ = moved_module(__name__, "hovercraft_jax.analyses.theorem6")
