"""A sweep's figures: ultimate bound vs the swept value, error bands, sample paths.

Data in, PNG out: :func:`study_figures` draws a sweep's figure data (built by
:func:`hovercraft_jax.study.sweep_figures.sweep_figure_data`; read here by attribute, so this module
needs nothing from the study layer) and simulates nothing.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Protocol

import numpy as np

from . import common as plots
from .common import UltimateData

__all__ = ["UltimateData", "SweepFigures", "study_figures"]


class SweepFigures(Protocol):
    """A sweep's figure data (see ``hovercraft_jax.study.sweep.SweepFigureData``)."""

    @property
    def name(self) -> str: ...
    @property
    def vehicles(self) -> int: ...
    @property
    def ultimate(self) -> UltimateData | None: ...
    @property
    def trace_t(self) -> np.ndarray | None: ...
    @property
    def traces(self) -> Mapping[str, np.ndarray]: ...
    @property
    def paths(self) -> Mapping[str, tuple[np.ndarray, np.ndarray]]: ...


def study_figures(data: SweepFigures, out: str | Path) -> list[Path]:
    """Write the figures ``data`` holds into folder ``out`` (``NAME_ultimate.png``,
    ``NAME_bands.png``, ``NAME_paths.png``, each only when it has data); returns their paths."""
    out = Path(out)
    name = data.name
    written: list[Path] = []
    u = data.ultimate
    if u is not None:
        written.append(
            plots.ultimate_vs_axis(
                u,
                out / f"{name}_ultimate.png",
                title=f"{name}: ultimate error bound ({data.vehicles} vehicles per cell)",
            )
        )
    if data.traces and data.trace_t is not None:
        written.append(
            plots.error_bands(
                data.trace_t,
                data.traces,
                out / f"{name}_bands.png",
                title=f"{name}: ||e(t)|| across vehicles (Fig. 10 style)",
            )
        )
    if data.paths:
        written.append(
            plots.sample_paths(data.paths, out / f"{name}_paths.png", title=f"{name}: sample paths (Fig. 9 style)")
        )
    return written
