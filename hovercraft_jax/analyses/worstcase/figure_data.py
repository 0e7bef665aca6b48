"""Moved to :mod:`hovercraft_jax.analyses.worstcase.run_figure_data` (a worst-case run folder
read into the figures' data); this path still imports, with a warning."""

from ...util.moved import moved_module

__getattr__ = moved_module(
    __name__, "hovercraft_jax.analyses.worstcase.run_figure_data", {"figure_data": "worstcase_figure_data"}
)
