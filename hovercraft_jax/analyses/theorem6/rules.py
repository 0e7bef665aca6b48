"""Moved to :mod:`hovercraft_jax.analyses.theorem6` (the shared :class:`Verdict` and its helpers, now in
``verdict``; the rules of claims 1, 2 and 7, now in their claims' modules); this path still imports, with a
warning."""

from ...util.moved import moved_module

__getattr__ = moved_module(__name__, "hovercraft_jax.analyses.theorem6")
