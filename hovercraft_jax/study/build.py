"""Building cells: a typed cell config -> the reference pytree, the Monte Carlo
:class:`~hovercraft_jax.mc.Cell`, and the checks of the reference on the horizon grid."""

from __future__ import annotations

import dataclasses
import functools
import warnings
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ..core.control_law import is_built_in, law_of
from ..core.disturbances import DisturbanceSettings
from ..core.feasibility import d_feasibility_margin, feasibility_margin, reference_inputs
from ..core.law_check import validation_problem
from ..core.params import RunSettings, VehicleParams
from ..core.plant import Actuator
from ..core.reference import (
    Circle,
    Lissajous,
    PathSpeeds,
    as_trajectory,
    flat_reference,
    lissajous_at_mean_speed,
    path_speeds,
)
from ..core.simulate import single_run
from ..mc import (
    DEFAULT_ANGLE_THRESHOLDS,
    DEFAULT_THRESHOLDS,
    GAIN_FIELDS,
    VEHICLE_FIELDS,
    Cell,
    CellSummary,
    DrawSpec,
    summarise_cell,
)
from .laws import law_gains, law_study
from .parse import Study
from .schema import PARAMETERS, CellConfig, StudyError, StudySettings
from .trajectories import at_mean_speed, csv_path, largest_feasible_speed, load_function, waypoint_path

__all__ = [
    "FR_TOL",
    "horizon_points",
    "reference_from",
    "fitted_speed",
    "reference_note",
    "vehicle_of",
    "plant_of",
    "build_cell",
    "reference_start",
    "nominal_run",
    "cell_margin",
    "reference_margin",
    "d_feasibility_warning",
    "cell_warning",
    "cell_feasibility_margin",
    "check_references",
    "StudyWarning",
    "NOISE_EXTENT_FRACTION",
    "DISTURBANCE_FAN_FRACTION",
    "reference_extent",
    "plausibility_warnings",
    "cell_speeds",
    "cell_summary",
    "check_law",
]

#: smallest ||f_r|| [m/s^2] accepted on the horizon grid (theta_r is undefined where it vanishes)
FR_TOL = 1e-6


def horizon_points(duration: float) -> int:
    """Points of the horizon grid over ``[0, duration]`` [s] on which the feasibility margins
    and the reference check are evaluated: 20 per second, 201 to 4001."""
    return int(min(4001, max(201, duration / 0.05)))


def vehicle_of(cfg: CellConfig) -> VehicleParams:
    """The cell's nominal vehicle with float values."""
    return VehicleParams(**{n: float(getattr(cfg.vehicle, n)) for n in VEHICLE_FIELDS})


def plant_of(cfg: CellConfig) -> VehicleParams | None:
    """The cell's nominal true plant (``plant.*`` over ``vehicle.*``, float values); None when the
    study sets no ``plant.*`` key (the plant is the controller's model)."""
    return cfg.plant.over(vehicle_of(cfg))


@functools.lru_cache(maxsize=64)
def _fitted_speed(
    points: tuple[tuple[float, float], ...], closed: bool, vehicle: VehicleParams, family: float
) -> float:
    return largest_feasible_speed(waypoint_path(points, closed=closed), vehicle, family=family)


def _points(cfg: CellConfig) -> tuple[tuple[float, float], ...]:
    return tuple((float(x), float(y)) for x, y in cfg.reference.points)


def fitted_speed(cfg: CellConfig) -> float:
    """The largest speed ``v`` [m/s] with every speed in ``(0, v]`` D-feasible for the cell's
    waypoint path and nominal vehicle (:func:`~.trajectories.largest_feasible_speed`, one lap)."""
    return _fitted_speed(_points(cfg), bool(cfg.reference.closed), vehicle_of(cfg), float(cfg.run.family))


def reference_from(cfg: CellConfig) -> Any:
    """The reference pytree of a resolved cell config (:meth:`~.parse.Study.cells`): a closed
    form, a waypoint path at ``reference.speed`` (or at :func:`fitted_speed`), the smoothed CSV
    samples, or the user's function (imported now; a failure is one :class:`StudyError` line).
    A set ``reference.speed`` is the mean speed over a period of a Lissajous (``wx`` and ``wy``
    scaled by one factor, :func:`~hovercraft_jax.core.reference.lissajous_at_mean_speed`) and of
    a closed CSV path (its time axis scaled, :func:`~.trajectories.at_mean_speed`); unset, they keep
    their own timing (the same pytree as without the key)."""
    ref = cfg.reference
    if ref.kind == "waypoints":
        speed = fitted_speed(cfg) if ref.fit_speed else float(ref.speed)
        if not speed > 0:
            raise StudyError(
                f"reference.fit_speed = true: no speed >= 0.01 m/s is D-feasible on the path reference.points = "
                f"{[list(p) for p in _points(cfg)[:2]]}...; allowed is a path the nominal vehicle can follow "
                "(wider corners)"
            )
        return dataclasses.replace(waypoint_path(_points(cfg), closed=ref.closed), rate=speed)
    if ref.kind == "csv":
        path = csv_path(ref.file, closed=ref.closed, smoothing=float(ref.smoothing))
        return path if ref.speed is None else at_mean_speed(path, float(ref.speed))
    if ref.kind == "python":
        spec, _, study = ref.function.partition("@")
        base = Path(study).parent if study else Path.cwd()
        return load_function(spec, base, where=f"{study or '<study>'}: reference.function")
    if cfg.reference.kind == "circle":
        return Circle(
            radius=cfg.reference.radius,
            speed=cfg.reference.speed,
            cx=cfg.reference.cx,
            cy=cfg.reference.cy,
            phase=cfg.reference.phase,
        )
    curve = Lissajous(
        ax=cfg.reference.ax,
        ay=cfg.reference.ay,
        wx=cfg.reference.wx,
        wy=cfg.reference.wy,
        px=cfg.reference.px,
        py=cfg.reference.py,
        cx=cfg.reference.cx,
        cy=cfg.reference.cy,
    )
    return curve if ref.speed is None else lissajous_at_mean_speed(curve, float(ref.speed))


_CHECKED: dict[tuple[str, Any], None] = {}


def check_law(cfg: CellConfig, settings: StudySettings) -> None:
    """A plugin law's validation run (:func:`~hovercraft_jax.core.law_check.validation_problem`: the
    nominal vehicle from the reference's start, noise free) before any Monte Carlo work; a problem is
    one :class:`StudyError` line naming the module.  Built-in laws pass; a law passes once per process."""
    if is_built_in(cfg.controller):
        return
    gains, _ = law_gains(cfg)
    key = (cfg.controller, id(law_of(cfg.controller)), gains, jax.config.read("jax_enable_x64"))
    if key in _CHECKED:
        return
    cell = build_cell(cfg, settings)
    problem = validation_problem(
        law_of(cfg.controller), gains, cell.vehicle, cell.reference, cell.run, reference_start(cell)
    )
    if problem is not None:
        spec = cfg.controller.partition("@")[0]
        raise StudyError(f"{law_study(cfg)}: controller = {spec!r}: {problem}")
    _CHECKED[key] = None


def build_cell(cfg: CellConfig, settings: StudySettings) -> Cell:
    """The :class:`Cell` pytree of one resolved cell config (a plugin law imported and registered,
    :func:`law_gains`)."""
    vehicle = vehicle_of(cfg)
    gains, law_spread = law_gains(cfg)
    run = RunSettings(
        Ts=float(cfg.run.Ts),
        duration=float(settings.duration),
        substeps=int(cfg.run.substeps),
        velocity=cfg.run.velocity,
        family=float(cfg.run.family),
        controller=cfg.controller,
    )
    ideal = cfg.actuator.tau == 0 and cfg.actuator.delay == 0 and cfg.spread.fan_gain == 0
    actuator = (
        None
        if ideal
        else Actuator(tau=float(cfg.actuator.tau), lag=cfg.actuator.tau > 0, delay=int(cfg.actuator.delay))
    )
    draws = DrawSpec(
        noise=np.asarray(cfg.noise.weights, float) * cfg.noise.level,
        dist_level=np.asarray(cfg.disturbance.weights, float) * cfg.disturbance.level,
        dist_hold=float(cfg.disturbance.hold),
        f_min=float(cfg.disturbance.f_min),
        f_max=float(cfg.disturbance.f_max),
        init_offset=float(cfg.init.offset),
        init_heading=float(cfg.init.heading),
        init_velocity=float(cfg.init.velocity),
        gains=np.asarray([getattr(cfg.spread, n) for n in GAIN_FIELDS], float),
        vehicle=np.asarray([getattr(cfg.spread, n) for n in VEHICLE_FIELDS], float),
        rev_ratio=float(cfg.spread.rev_ratio),
        fan_tau=float(cfg.spread.fan_tau),
        fan_gain=float(cfg.spread.fan_gain),
        dist_offset=None if cfg.disturbance.vector is None else np.asarray(cfg.disturbance.vector, float),
        law_gains=law_spread,
        dist_model=cfg.disturbance.model,
        gains_log=cfg.spread.gains_distribution == "loguniform",
    )
    return Cell(
        vehicle=vehicle,
        gains=gains,
        reference=reference_from(cfg),
        run=run,
        draws=draws,
        transient=float(settings.transient),
        cap=float(settings.cap),
        thresholds=np.asarray(DEFAULT_THRESHOLDS),
        angle_thresholds=np.asarray(DEFAULT_ANGLE_THRESHOLDS),
        actuator=actuator,
        plant=plant_of(cfg),
    )


def reference_start(cell: Cell) -> np.ndarray:
    """The state (6,) on the cell's reference at t = 0, ``(p_r(0), theta_r(0), p_r'(0), theta_r'(0))``
    by the flat map (8)-(9) on the controller's model ``cell.vehicle``: the centre of the Monte Carlo's
    start distribution (``init.*``, :func:`~hovercraft_jax.mc.draw_vehicles`)."""
    ref = flat_reference(cell.reference, jnp.zeros((), jnp.result_type(float)), cell.vehicle, cell.run.family)
    return np.asarray(jnp.stack([ref.p[0], ref.p[1], ref.theta_r, ref.dp[0], ref.dp[1], ref.dtheta_r]))


def nominal_run(cfg: CellConfig, settings: StudySettings, *, seed: int, X0: Any = None) -> dict[str, Any]:
    """One vehicle of a cell without the spreads (:func:`~hovercraft_jax.core.simulate.single_run`):
    the nominal true plant (:func:`plant_of`) under the controller's model ``vehicle.*``, the cell's
    gains, reference, run settings, noise and disturbance levels and model, and nominal fans; from
    ``X0`` (default :func:`reference_start`), drawing its noise and disturbance from ``seed``."""
    cell = build_cell(cfg, settings)
    d = cell.draws
    return single_run(
        reference=cell.reference,
        X0=reference_start(cell) if X0 is None else X0,
        seed=seed,
        vehicle=cell.vehicle if cell.plant is None else cell.plant,
        model=cell.vehicle,
        gains=cell.gains,
        run=cell.run,
        noise=d.noise,
        disturbance=DisturbanceSettings(
            level=d.dist_level, model=d.dist_model, hold=d.dist_hold, f_min=d.f_min, f_max=d.f_max, offset=d.dist_offset
        ),
        actuator=cell.actuator,
    )


def reference_margin(reference: Any, vehicle: VehicleParams, *, duration: float, family: float = 1.0) -> float:
    """D-feasibility margin (10) of ``reference`` for ``vehicle`` over ``[0, duration]`` [s] on the
    horizon grid (:func:`horizon_points`): the one margin of sweeps, ``simulate`` and the figures."""
    return float(
        d_feasibility_margin(
            reference,
            vehicle,
            horizon=float(duration),
            n_points=horizon_points(duration),
            family=float(family),
        )
    )


def cell_margin(cfg: CellConfig, settings: StudySettings) -> float:
    """D-feasibility margin of the cell's nominal reference over the run's duration, for the
    nominal true plant (:func:`plant_of`; the model ``vehicle.*`` when there is no ``plant.*``)."""
    plant = plant_of(cfg) or vehicle_of(cfg)
    return reference_margin(reference_from(cfg), plant, duration=settings.duration, family=cfg.run.family)


def d_feasibility_warning(where: str, margin: float) -> str | None:
    """The one warning line for a reference that is not D-feasible (``margin <= 0``), naming
    ``where`` (a study file and cell, or a command's options); None when it is D-feasible."""
    if not margin <= 0:
        return None
    return f"warning: {where}: the reference is not D-feasible (margin {margin:+.4f} <= 0); Theorem 6 does not cover it"


def cell_warning(study: Study, i: int) -> str | None:
    """The D-feasibility warning line of cell ``i`` of ``study`` (None when its reference is
    D-feasible): the line ``sweep``, ``simulate --study`` and ``feasibility --study`` print."""
    margin = cell_margin(study.cells()[i], study.settings)
    return d_feasibility_warning(f"{study.path}: {study.cell_label(i)}", margin)


def check_references(study: Study) -> list[float]:
    """A plugin law's validation run (:func:`check_law`), then the smallest ``||f_r||`` [m/s^2] of
    each cell's reference on the horizon grid
    (that of the D-feasibility margin: 20 points per second, 201 to 4001 points over
    ``[0, duration]``); raises :class:`StudyError` where it falls
    below :data:`FR_TOL` (theta_r, eq. 8, is undefined there).  Then warns
    (:class:`StudyWarning`, one line each) of what :func:`plausibility_warnings` finds: the one
    check every command that runs a study makes.  Uses JAX, so call it after the precision
    (x64) has been chosen."""
    for cfg in study.cells():  # a plugin law's validation run: first, before any Monte Carlo work
        check_law(cfg, study.settings)
    ref_keys = sorted(k for k in PARAMETERS if k.startswith("reference."))
    cache: dict[tuple[Any, ...], tuple[float, float]] = {}
    out = []
    duration = float(study.settings.duration)
    # the grid of the D-feasibility margin (sweep.cell_margin), so the two share compiled ops
    n_points = horizon_points(duration)
    for i, cfg in enumerate(study.cells()):
        key = (repr([cfg.get(k) for k in ref_keys]), cfg.vehicle.m, cfg.vehicle.b_lin, cfg.run.family)
        if key not in cache:
            _check_path_length(study, i, cfg)
            vehicle = VehicleParams(m=float(cfg.vehicle.m), b_lin=float(cfg.vehicle.b_lin))
            t, u1r, _ = reference_inputs(
                reference_from(cfg), vehicle, horizon=duration, n_points=n_points, family=float(cfg.run.family)
            )
            norm = np.abs(np.asarray(u1r, dtype=float))
            j = int(np.argmin(np.where(np.isfinite(norm), norm, -np.inf)))  # a NaN counts as a zero
            cache[key] = (float(norm[j]), float(np.asarray(t)[j]))
        low, t_low = cache[key]
        out.append(low)
        if not (low >= FR_TOL):
            refs = ", ".join(
                f"{k} = {cfg.get(k)!r}"
                for k in ref_keys
                if k in study.scenario or k in study.axes or k == "reference.kind"
            )
            cell = f" in {study.cell_label(i)}" if study.axes else ""
            raise StudyError(
                f"{study.path}: reference{cell}: {refs}, vehicle.b_lin = {cfg.vehicle.b_lin!r}: "
                f"||f_r|| = ||p_r'' + beta p_r'|| falls to {low:.3g} m/s^2 at t = {t_low:.4g} s; "
                f"allowed is a reference with ||f_r|| >= {FR_TOL:g} m/s^2 on the horizon grid "
                "of [0, duration] (theta_r is undefined where it vanishes)"
            )
    for line in plausibility_warnings(study):
        warnings.warn(line, StudyWarning, stacklevel=1)  # one registry: each line once per process
    return out


def _check_path_length(study: Study, i: int, cfg: CellConfig) -> None:
    """An open waypoint path or CSV trajectory must last the whole run (past its end the end
    polynomial would extrapolate)."""
    ref = cfg.reference
    if ref.kind not in ("waypoints", "csv") or ref.closed:
        return
    traj = reference_from(cfg)
    span = float(traj.breaks[-1] - traj.breaks[0]) / float(traj.rate)
    duration = float(study.settings.duration)
    if span < duration:
        cell = f" in {study.cell_label(i)}" if study.axes else ""
        what = "the open path takes" if ref.kind == "waypoints" else "the open CSV trajectory lasts"
        raise StudyError(
            f"{study.path}: reference.closed = false{cell}: {what} {span:.4g} s; allowed is a path that lasts "
            f"study.duration = {duration!r} s (longer, slower, or reference.closed = true)"
        )


class StudyWarning(UserWarning):
    """A study value that is allowed but probably a mistake (one line: file, key, value, why).
    The CLI prints each as ``warning: MESSAGE`` alone (``one_line``); Python shows each
    distinct one once per process."""

    one_line = True


#: position noise (``noise.level`` x the larger of the x, y weights) above this fraction of the
#: reference's smallest extent warns: a quarter of the path's half-width is already noise that
#: blurs the path's shape, and more is the usual sign of a unit slip (mm written as m)
NOISE_EXTENT_FRACTION = 0.25
#: a disturbance above this multiple of what the fans make warns (U1 = F_fwd/m for the planar
#: part dx, dy [m/s^2]; U2 = min(F_fwd, F_rev) l/J for dtheta [rad/s^2], docs/model.md §2):
#: one fan at full thrust cannot hold the craft against it
DISTURBANCE_FAN_FRACTION = 1.0


def _positions(reference: Any, t: Any) -> jax.Array:
    return jax.vmap(reference)(t)


_positions_jit = jax.jit(_positions)


def reference_extent(reference: Any, duration: float) -> float:
    """The smallest extent [m] of ``reference``: half the smaller side of its bounding box, a
    circle's radius and a Lissajous's ``min(ax, ay)`` exactly, any other reference's over
    ``[0, duration]`` [s] on the horizon grid (:func:`horizon_points`)."""
    if isinstance(reference, Circle):
        return float(reference.radius)
    if isinstance(reference, Lissajous):
        return min(float(reference.ax), float(reference.ay))
    t = jnp.linspace(0.0, float(duration), horizon_points(duration))
    p = np.asarray(_positions_jit(as_trajectory(reference), t), float)
    return 0.5 * float(np.min(np.ptp(p, axis=0)))


def _level_key(study: Study, name: str) -> str:
    """The key a level comes from in ``study``: ``level`` when the study sets it, else ``name``."""
    return "level" if "level" in study.scenario or "level" in study.axes else name


def _where(study: Study, cells: list[int]) -> str:
    """`` in cell i (...)`` (and how many more cells) for a swept study; empty for one cell."""
    if not study.axes:
        return ""
    more = len(cells) - 1
    return f" in {study.cell_label(cells[0])}" + (f" and {more} other cell{'s' * (more != 1)}" if more else "")


def _position_noise(cfg: CellConfig) -> tuple[float, float]:
    """The cell's position noise amplitude [m] and the larger of its x, y weights."""
    w = max(float(cfg.noise.weights[0]), float(cfg.noise.weights[1]))
    return float(cfg.noise.level) * w, w


def _noise_warning(study: Study, cfgs: list[CellConfig], extents: dict[str, float]) -> str | None:
    hits = [
        i
        for i, cfg in enumerate(cfgs)
        if cfg.noise.level > 0 and _position_noise(cfg)[0] > NOISE_EXTENT_FRACTION * extents[_ref_key(cfg)]
    ]
    if not hits:
        return None
    cfg = cfgs[hits[0]]
    (amp, w), extent = _position_noise(cfg), extents[_ref_key(cfg)]
    scaled = "" if w == 1 else f" (x noise.weights {w:g}: {amp:.3g} m)"
    return (
        f"{study.path}: {_level_key(study, 'noise.level')} = {cfg.noise.level!r}{scaled}{_where(study, hits)}: "
        f"position noise exceeds 1/4 of the reference's smallest extent ({extent:.3g} m: half the smaller side of "
        f"its bounding box): {amp:.3g} m of noise on a {extent:.3g} m path; allowed, but check the units"
    )


def _fan_excess(cfg: CellConfig) -> list[str]:
    """What the cell's disturbance exceeds of its nominal true plant's fans (empty: nothing)."""
    v = plant_of(cfg) or vehicle_of(cfg)
    d = cfg.disturbance
    level, w = (0.0 if d.model == "none" else float(d.level)), [float(x) for x in d.weights]
    pinned = (0.0, 0.0, 0.0) if d.vector is None else tuple(float(x) for x in d.vector)
    planar = level * max(w[0], w[1]) + float(np.hypot(pinned[0], pinned[1]))  # the pinned vector adds to the draw
    yaw = level * w[2] + abs(pinned[2])
    u1, u2 = v.F_fwd / v.m, min(v.F_fwd, v.F_rev) * v.l / v.J
    out = []
    if planar > DISTURBANCE_FAN_FRACTION * u1:
        out.append(f"dx, dy up to {planar:.3g} m/s^2 exceed U1 = F_fwd/m = {u1:.3g} m/s^2")
    if yaw > DISTURBANCE_FAN_FRACTION * u2:
        out.append(f"dtheta up to {yaw:.3g} rad/s^2 exceeds U2 = min(F_fwd, F_rev) l/J = {u2:.3g} rad/s^2")
    return out


def _disturbance_warning(study: Study, cfgs: list[CellConfig]) -> str | None:
    hits = [i for i, cfg in enumerate(cfgs) if _fan_excess(cfg)]
    if not hits:
        return None
    cfg = cfgs[hits[0]]
    whose = "plant" if plant_of(cfg) is not None else "vehicle"
    vector = "" if cfg.disturbance.vector is None else f" (with disturbance.vector = {list(cfg.disturbance.vector)!r})"
    return (
        f"{study.path}: {_level_key(study, 'disturbance.level')} = {cfg.disturbance.level!r}{vector}"
        f"{_where(study, hits)}: "
        f"{'; '.join(_fan_excess(cfg))} (the nominal {whose}): the fans cannot reject it; allowed, but check the "
        "units (an acceleration, not a force)"
    )


def _ref_key(cfg: CellConfig) -> str:
    return repr([cfg.get(k) for k in sorted(k for k in PARAMETERS if k.startswith("reference."))])


def plausibility_warnings(study: Study) -> list[str]:
    """The plausibility lines of ``study`` (no ``warning:`` prefix; at most one per rule, naming
    the first cell it fires in): position noise above :data:`NOISE_EXTENT_FRACTION` of the
    reference's smallest extent (:func:`reference_extent`), and a disturbance above what the
    fans make (:data:`DISTURBANCE_FAN_FRACTION`).  Evaluates the references (JAX)."""
    cfgs = study.cells()
    extents: dict[str, float] = {}
    for cfg in cfgs:
        key = _ref_key(cfg)
        if key not in extents and cfg.noise.level > 0:  # no noise: no extent needed
            extents[key] = reference_extent(reference_from(cfg), float(study.settings.duration))
    return [w for w in (_noise_warning(study, cfgs, extents), _disturbance_warning(study, cfgs)) if w]


def reference_note(cfg: CellConfig) -> str | None:
    """For a waypoint path: its length [m], the largest D-feasible speed (:func:`fitted_speed`)
    and the speed the cell runs at; None for other kinds."""
    ref = cfg.reference
    if ref.kind != "waypoints":
        return None
    length = float(waypoint_path(_points(cfg), closed=ref.closed).breaks[-1])
    vmax = fitted_speed(cfg)
    used = f"runs at the fitted v = {vmax:.4g} m/s" if ref.fit_speed else f"runs at reference.speed = {ref.speed!r} m/s"
    return (
        f"waypoint path of {length:.4g} m{' (closed)' if ref.closed else ''}: every speed in (0, {vmax:.4g}] m/s is "
        f"D-feasible; the cell {used}"
    )


def cell_feasibility_margin(cfg: CellConfig, settings: StudySettings) -> float:
    """Feasibility margin (fan forces within [-F_rev, F_fwd]) of the cell's nominal reference, for the
    nominal true plant (as :func:`cell_margin`)."""
    return float(
        feasibility_margin(
            reference_from(cfg),
            plant_of(cfg) or vehicle_of(cfg),
            horizon=float(settings.duration),
            n_points=horizon_points(settings.duration),
            family=float(cfg.run.family),
        )
    )


def cell_speeds(cfg: CellConfig, settings: StudySettings) -> PathSpeeds:
    """The mean and peak speed [m/s] of the cell's reference over one period, or over
    ``[0, study.duration]`` when it has none (:func:`~hovercraft_jax.core.reference.path_speeds`)."""
    return path_speeds(reference_from(cfg), horizon=float(settings.duration))


def cell_summary(res: dict[str, np.ndarray], settings: StudySettings, margin: float) -> CellSummary:
    """The ``summary.csv`` row of one cell from its per-vehicle results (``margin``: the
    D-feasibility margin of its nominal reference, from :func:`cell_margin`; converged:
    window-max ``||e||`` below ``settings.converge_bound``)."""
    return summarise_cell(
        res,
        thresholds=DEFAULT_THRESHOLDS,
        duration=float(settings.duration),
        transient=float(settings.transient),
        d_margin=margin,
        converge_bound=float(settings.converge_bound),
    )
