"""Moved to :mod:`hovercraft_jax.analyses.theorem6` (the registry entries of claims 5-7, now in claim5_tradeoff ...
claim7_transient); this path still imports, with a warning."""

from ...util.moved import moved_module

__getattr__ = moved_module(__name__, "hovercraft_jax.analyses.theorem6")
