"""Moved to :mod:`hovercraft_jax.analyses.worstcase.rerun` (re-running a stored worst case);
this path still imports, with a warning."""

from ...util.moved import moved_module

__getattr__ = moved_module(
    __name__, "hovercraft_jax.analyses.worstcase.rerun", {"replay": "rerun_stored", "oracle_replay": "oracle_rerun"}
)
