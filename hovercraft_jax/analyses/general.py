"""The data of the general-trajectory figures and of the study comparison figure.

:func:`general_data`: the figure-eight of MODEL.md §2 (``Lissajous()`` defaults): its
reference inputs (u1r, u2r) over one period, its feasibility margins, the inputs of two
circles for comparison, the feasible and D-feasible regions of the default vehicle,
and the noise-free run of each controller from the origin at rest.
:func:`compare_series`: the ultimate-bound quantiles against a swept value, read from several
sweep folders' summary.csv (through :func:`~hovercraft_jax.study.run_folder.load_run`).  Nothing
here draws (see :mod:`hovercraft_jax.figures.general` and :mod:`hovercraft_jax.figures.compare`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from ..core.feasibility import d_feasibility_margin, feasibility_margin, reference_inputs
from ..core.params import CONTROLLERS, RunSettings, VehicleParams
from ..core.plant import normalised_inputs
from ..core.reference import Circle, Lissajous
from ..core.simulate import single_run
from ..study.run_folder import RunFolderError, load_run

__all__ = [
    "CIRCLE_RADII",
    "CIRCLE_SPEED",
    "InputRegions",
    "GeneralData",
    "FamilySeries",
    "input_regions",
    "general_data",
    "summary_rows",
    "compare_series",
]

#: the circles drawn beside the figure-eight's inputs: radii [m] at CIRCLE_SPEED [m/s]
CIRCLE_RADII = (0.8, 2.0)
CIRCLE_SPEED = 0.5

#: a closed polygon or a point set in the (u1 [m/s^2], u2 [rad/s^2]) plane
Polygon = tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True)
class InputRegions:
    """The vehicle's input regions in the (u1 [m/s^2], u2 [rad/s^2]) plane.

    feasible: the closed outline of the fan forces in [-F_rev, F_fwd]^2 (a rotated square);
    d_feasible: the closed outline of the D-feasible box (10); actions: the nine fan actions
    (each fan reverse, off or forward)."""

    feasible: Polygon
    d_feasible: Polygon
    actions: Polygon


@dataclass(frozen=True)
class GeneralData:
    """What the general-trajectory figures draw.

    eight_inputs: the figure-eight's (u1r, u2r) over one period; feasibility_margin,
    d_feasibility_margin: its margins over that period (relative slack, > 0 holds);
    circle_inputs: radius [m] -> the (u1r, u2r) of a circle at ``circle_speed`` [m/s];
    regions: the default vehicle's input regions; tracking: the paper law's run (the
    columns of :func:`~hovercraft_jax.core.simulate.single_run`); errors: controller ->
    (t [s], ||e(t)|| [m]); tail_max: controller -> max ||e|| [m] over t >= duration/2;
    duration: the runs' length [s]."""

    eight_inputs: Polygon
    feasibility_margin: float
    d_feasibility_margin: float
    circle_inputs: dict[float, Polygon]
    circle_speed: float
    regions: InputRegions
    tracking: dict[str, np.ndarray]
    errors: dict[str, tuple[np.ndarray, np.ndarray]]
    tail_max: dict[str, float]
    duration: float


@dataclass(frozen=True)
class FamilySeries:
    """One sweep folder's ultimate bound [m] (p50, p90, max over vehicles) against the swept value ``x``
    (ascending)."""

    x: np.ndarray
    p50: np.ndarray
    p90: np.ndarray
    max: np.ndarray


def input_regions(vehicle: VehicleParams) -> InputRegions:
    """The feasible set, the D-feasible box (10) and the nine fan actions of ``vehicle`` in the
    (u1, u2) plane (concrete parameters; float64)."""
    m, J, l = float(vehicle.m), float(vehicle.J), float(vehicle.l)
    Ff, Fr = float(vehicle.F_fwd), float(vehicle.F_rev)
    vf = VehicleParams(m=m, J=J, l=l, F_fwd=Ff, F_rev=Fr)  # Python floats: the formulas stay in float64
    corners = np.asarray([(Ff, Ff), (Ff, -Fr), (-Fr, -Fr), (-Fr, Ff), (Ff, Ff)])
    feasible = normalised_inputs(corners[:, 0], corners[:, 1], vf)
    U1f, U1r = vf.U1_fwd, vf.U1_rev
    U2 = min(vf.U2_fwd, vf.U2_rev)  # = min(F_fwd, F_rev) l/J
    box = (np.asarray([-U1r, U1f, U1f, -U1r, -U1r]), np.asarray([-U2, -U2, U2, U2, -U2]))
    cs = np.repeat([-1, 0, 1], 3)
    cp = np.tile([-1, 0, 1], 3)
    Fs = np.where(cs > 0, cs * Ff, cs * Fr)
    Fp = np.where(cp > 0, cp * Ff, cp * Fr)
    return InputRegions(feasible=feasible, d_feasible=box, actions=normalised_inputs(Fs, Fp, vf))


def general_data(*, duration: float = 80.0) -> GeneralData:
    """The figure-eight's inputs and margins over one period (1001 points), the circles'
    inputs (R in :data:`CIRCLE_RADII` at :data:`CIRCLE_SPEED`, 10 s, 11 points), the
    default vehicle's input regions, and each controller's noise-free run of ``duration``
    [s] from the origin at rest, heading 0 (current JAX precision)."""
    veh = VehicleParams()
    ref = Lissajous()
    horizon = 2 * np.pi / 0.25  # one full period of the figure-eight
    _, u1, u2 = reference_inputs(ref, veh, horizon=horizon, n_points=1001)
    dm = float(d_feasibility_margin(ref, veh, horizon=horizon, n_points=1001))
    fm = float(feasibility_margin(ref, veh, horizon=horizon, n_points=1001))
    circles = {}
    for R in CIRCLE_RADII:
        _, c1, c2 = reference_inputs(Circle(radius=R, speed=CIRCLE_SPEED), veh, horizon=10.0, n_points=11)
        circles[R] = (np.asarray(c1), np.asarray(c2))
    X0 = jnp.zeros(6)
    errors, tail_max, tracking = {}, {}, {}
    for c in CONTROLLERS:
        cols = single_run(reference=ref, X0=X0, run=RunSettings(duration=duration, controller=c))
        t, e = cols["t"], np.hypot(cols["x"] - cols["x_ref"], cols["y"] - cols["y_ref"])
        errors[c] = (t, e)
        tail_max[c] = float(e[t >= duration / 2].max())
        if c == "paper":
            tracking = cols
    return GeneralData(
        eight_inputs=(np.asarray(u1), np.asarray(u2)),
        feasibility_margin=fm,
        d_feasibility_margin=dm,
        circle_inputs=circles,
        circle_speed=CIRCLE_SPEED,
        regions=input_regions(veh),
        tracking=tracking,
        errors=errors,
        tail_max=tail_max,
        duration=float(duration),
    )


def summary_rows(folder: str | Path) -> list[dict[str, str]]:
    """The rows of the sweep folder ``folder``'s summary.csv (column -> text); a folder that is not
    a sweep's raises :class:`RunFolderError` in one line."""
    run = load_run(folder)
    if run.kind != "sweep":
        raise RunFolderError(f"{folder}: a {run.kind} run folder; allowed is the --out folder of hovercraft-mc sweep")
    return run.table("summary.csv")


def compare_series(
    folders: Sequence[str | Path], labels: Sequence[str], *, x: str, where: Mapping[str, str] | None = None
) -> dict[str, FamilySeries]:
    """label -> the ultimate bound of that sweep folder against column ``x``, read from its
    summary.csv; ``where`` keeps only rows with these column values (compared as text).  A folder
    that is not a sweep's, or whose summary.csv has no column ``x``, raises ``ValueError`` in one line."""
    series = {}
    for folder, label in zip(folders, labels, strict=False):
        rows = summary_rows(folder)
        if rows and x not in rows[0]:
            raise ValueError(f"X = {x!r}: not a column of {folder}/summary.csv; allowed: {', '.join(rows[0])}")
        rows = [r for r in rows if all(r.get(k) == v for k, v in (where or {}).items())]
        rows.sort(key=lambda r: float(r[x]))
        q = {name: np.asarray([float(r[f"ultimate_{name}"]) for r in rows]) for name in ("p50", "p90", "max")}
        series[label] = FamilySeries(x=np.asarray([float(r[x]) for r in rows]), **q)
    return series
