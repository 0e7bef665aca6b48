"""The ``simulate`` command's work: one vehicle's run (a circle, or the nominal vehicle of a study
cell) and its file ``trajectory.csv``.

Each value of the CSV is the shortest text that reads back to it in its own dtype (``0.04`` of a
float32, not ``0.0399999991``): the run folder's one CSV writer
(:func:`~hovercraft_jax.study.run_folder.csv_text`) writes a NumPy float32 by ``str`` and a
float64 (a Python ``float``) by ``repr``, both the shortest round-trip text.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core.params import RunSettings, VehicleParams, is_multiple
from ..core.reference import Circle
from ..core.simulate import single_run
from ..study.build import cell_warning, d_feasibility_warning, nominal_run, reference_margin
from ..study.parse import Study, input_files
from ..study.run_folder import RunFolder

__all__ = [
    "COLUMNS",
    "CircleRun",
    "VehicleRun",
    "circle_run",
    "cell_run",
    "cell_inputs",
    "trajectory_rows",
    "save_trajectory",
]

#: the columns of ``trajectory.csv``: one row per control sample
COLUMNS = ("t", "x", "y", "theta", "vx", "vy", "omega", "x_ref", "y_ref", "theta_d", "Fs", "Fp")


@dataclass(frozen=True)
class CircleRun:
    """One vehicle (the default craft, MODEL.md) on a circle: ``radius`` R [m], reference ``speed``
    v [m/s], ``duration`` [s] (a whole multiple of the control period), measurement-noise
    amplitude ``noise`` (every state component: m, rad, m/s, rad/s), constant input
    ``disturbance`` level (m/s^2, rad/s^2), the controller's ``velocity`` (``"state"`` or
    ``"fd"``), the ``start`` position [m] and heading [rad] (at rest) and the random ``seed``."""

    radius: float = 2.0
    speed: float = 0.5
    duration: float = 60.0
    noise: float = 0.0
    disturbance: float = 0.0
    velocity: str = "state"
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    seed: int = 0

    def __post_init__(self) -> None:
        Ts = RunSettings().Ts
        if not is_multiple(self.duration, Ts):  # the rule of RunSettings and of the study check
            raise ValueError(f"--duration = {self.duration!r}: allowed is a positive multiple of run.Ts = {Ts!r} s")

    @classmethod
    def given(cls, **options: Any) -> CircleRun:
        """The run of the ``options`` given (a None takes the default)."""
        return cls(**{k: v for k, v in options.items() if v is not None})


@dataclass(frozen=True)
class VehicleRun:
    """One vehicle's run: ``columns`` (:func:`~hovercraft_jax.core.simulate.single_run`'s, 1-D
    arrays per sample: :data:`COLUMNS` and ``vx_ref, vy_ref, theta_r, theta_err``), a ``title``
    naming it for the figures, and ``warning``: the D-feasibility warning line of its reference
    (None when D-feasible)."""

    columns: Mapping[str, np.ndarray]
    title: str
    warning: str | None

    @property
    def error(self) -> np.ndarray:
        """The position error ``||p - p_r||`` [m] per sample."""
        c = self.columns
        return np.hypot(c["x"] - c["x_ref"], c["y"] - c["y_ref"])

    @property
    def final_error(self) -> float:
        """The position error at the last sample [m]."""
        return float(self.error[-1])

    @property
    def second_half_max_error(self) -> float:
        """The largest position error over the run's second half [m]."""
        t = self.columns["t"]
        return float(self.error[t >= t[-1] / 2].max())


def circle_run(c: CircleRun) -> VehicleRun:
    """Simulate the default craft on the circle of ``c`` (JAX's precision: set x64 before)."""
    run_settings = RunSettings(duration=c.duration, velocity=c.velocity)
    ref = Circle(radius=c.radius, speed=c.speed)
    warning = d_feasibility_warning(
        f"--radius {c.radius:g} --speed {c.speed:g}",
        reference_margin(ref, VehicleParams(), duration=c.duration, family=run_settings.family),
    )
    cols = single_run(
        reference=ref,
        X0=[*c.start, 0.0, 0.0, 0.0],
        seed=c.seed,
        run=run_settings,
        noise=c.noise,
        disturbance=c.disturbance,
    )
    return VehicleRun(cols, f"(R = {c.radius:g} m, v = {c.speed:g} m/s)", warning)


def cell_run(study: Study, i: int, start: tuple[float, float, float] | None = None) -> VehicleRun:
    """Simulate the nominal vehicle of cell ``i`` of ``study`` (no spreads; its seed), from ``start``
    (position [m] and heading [rad], at rest; None: the reference's start state)."""
    X0 = None if start is None else [*start, 0.0, 0.0, 0.0]
    warning = cell_warning(study, i)
    cols = nominal_run(study.cells()[i], study.settings, seed=study.settings.seed, X0=X0)
    return VehicleRun(cols, f"({Path(study.path).name}, {study.cell_label(i)})", warning)


def cell_inputs(study: Study) -> dict[str, Path]:
    """The files a run of a study cell read (label: the path as given -> file), for ``meta.json``'s
    ``inputs``: the study file and the files it reads."""
    return {study.path: Path(study.path), **input_files(study)}


def trajectory_rows(columns: Mapping[str, Any]) -> Iterator[tuple[Any, ...]]:
    """The rows of ``trajectory.csv`` (columns :data:`COLUMNS`): one per sample, each value a NumPy
    scalar of its column's dtype (the CSV writer writes the shortest text of that dtype)."""
    return zip(*(np.asarray(columns[c]) for c in COLUMNS), strict=True)


def save_trajectory(run: RunFolder, r: VehicleRun) -> Path:
    """Write ``trajectory.csv`` (:func:`trajectory_rows`) into the open run folder ``run``; returns its path."""
    return run.write_csv("trajectory.csv", COLUMNS, trajectory_rows(r.columns))
