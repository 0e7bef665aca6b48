"""The ``feasibility`` command's work: the feasibility and D-feasibility margins (MODEL.md §2) and
the mean and peak path speed of a circle, or of a study cell's reference."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..core.feasibility import d_feasibility_margin, feasibility_margin
from ..core.params import VehicleParams
from ..core.reference import Circle, PathSpeeds, path_speeds
from ..study.build import (
    cell_feasibility_margin,
    cell_margin,
    cell_speeds,
    cell_warning,
    check_references,
    plant_of,
)
from ..study.parse import Study

__all__ = ["Feasibility", "circle_feasibility", "cell_feasibility"]


@dataclass(frozen=True)
class Feasibility:
    """The margins of one reference: ``what`` it is, in words; ``subject``: what was judged (a
    circle's ``radius`` [m] and ``speed`` [m/s], or a study's path, ``cell``, ``horizon`` [s] and
    ``for``: its nominal ``plant`` or ``vehicle``); the D-feasibility and feasibility margins (the
    smallest relative slack over the horizon, positive = the condition holds); the path's
    ``speeds``; ``warning``: the D-feasibility warning line (a study cell that is not D-feasible)."""

    what: str
    subject: Mapping[str, Any]
    d_margin: float
    margin: float
    speeds: PathSpeeds
    warning: str | None = None

    def record(self) -> dict[str, Any]:
        """The JSON document ``--json`` prints: the subject, the margins and verdicts, the speeds."""
        s = self.speeds
        return {
            **self.subject,
            "d_feasibility_margin": self.d_margin,
            "feasibility_margin": self.margin,
            "d_feasible": self.d_margin > 0,
            "feasible": self.margin > 0,
            "mean_speed": s.mean,
            "peak_speed": s.peak,
            "speed_span": s.span,
            "periodic": s.periodic,
        }


def circle_feasibility(radius: float, speed: float) -> Feasibility:
    """The margins of a circle of ``radius`` [m] at ``speed`` [m/s] for the default vehicle over one lap."""
    ref = Circle(radius=radius, speed=speed)
    veh = VehicleParams()
    horizon = 2 * math.pi * radius / speed  # one lap
    return Feasibility(
        what=f"R = {radius:g} m, v = {speed:g} m/s",
        subject={"radius": radius, "speed": speed},
        d_margin=float(d_feasibility_margin(ref, veh, horizon=horizon)),
        margin=float(feasibility_margin(ref, veh, horizon=horizon)),
        speeds=path_speeds(ref, horizon=horizon),
    )


def cell_feasibility(study: Study, i: int) -> Feasibility:
    """The margins of cell ``i``'s reference for its nominal true plant (``plant.*``, else
    ``vehicle.*``) over ``[0, study.duration]`` (the margins sweep writes), after the study's
    reference check (:func:`~hovercraft_jax.study.build.check_references`)."""
    check_references(study)
    cfg = study.cells()[i]
    duration = study.settings.duration
    vehicle = "plant" if plant_of(cfg) is not None else "vehicle"
    return Feasibility(
        what=f"{study.path}: {study.cell_label(i)}, [0, {duration:g}] s, for its nominal {vehicle}",
        subject={"study": study.path, "cell": i, "horizon": float(duration), "for": vehicle},
        d_margin=cell_margin(cfg, study.settings),
        margin=cell_feasibility_margin(cfg, study.settings),
        speeds=cell_speeds(cfg, study.settings),
        warning=cell_warning(study, i),
    )
