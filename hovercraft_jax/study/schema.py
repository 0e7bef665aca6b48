"""The study schema: every key of a study file, its default and its validator, in one place.

Defaults and validators are read from the dataclasses that use the values: the core
parameter pytrees (:class:`~hovercraft_jax.core.params.VehicleParams`,
:class:`~hovercraft_jax.core.params.Gains`, :class:`~hovercraft_jax.core.params.RunSettings`,
:class:`~hovercraft_jax.core.reference.Circle`, :class:`~hovercraft_jax.core.reference.Lissajous`),
the Monte Carlo draw spec (:class:`~hovercraft_jax.mc.draws.DrawSpec`) and the study-level
sections below.  A resolved cell is a typed :class:`CellConfig`.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from typing import Any

from ..core.checks import Choice, Interval, Predicate, Vector, field_check, param
from ..core.disturbances import DISTURBANCE_MODELS
from ..core.params import NONNEGATIVE, PLUGIN_SPEC, POSITIVE, Gains, RunSettings, VehicleParams
from ..core.reference import Circle, Lissajous
from ..mc.cell import GAIN_FIELDS, VEHICLE_FIELDS, DrawSpec

__all__ = [
    "StudyError",
    "SPREAD",
    "ReferenceSpec",
    "REFERENCE_KINDS",
    "FILE_KEYS",
    "FUNCTION_SPEC",
    "BOOL",
    "RunSpec",
    "NoiseSpec",
    "DisturbanceSpec",
    "InitSpec",
    "SpreadSpec",
    "PlantSpec",
    "StderrSpec",
    "ActuatorSpec",
    "CellConfig",
    "StudySettings",
    "FigureSettings",
    "PARAMETERS",
    "STUDY_KEYS",
    "WHEN_SET_KEYS",
    "FIGURE_KEYS",
    "TOP_KEYS",
    "ANALYSIS_TABLES",
    "CONVERGE_BOUND",
    "SECTIONS",
    "VEHICLE_FILE",
    "FROM_VEHICLE_FILE",
    "LAW_GAIN_PREFIX",
    "LAW_SPREAD_PREFIX",
    "law_key_check",
    "defaults_of",
]


class StudyError(ValueError):
    """A study file or value is wrong (one line: file, key, value, what is allowed)."""


SPREAD = Interval(0.0, 1.0, low_open=False, high_open=True)


def _default(cls: Any, name: str) -> Any:
    return {f.name: f for f in dataclasses.fields(cls)}[name].default


def _same(cls: Any, name: str, doc: str = "") -> Any:
    """A field with the default and validator of ``cls.name``."""
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    return param(f.default, f.metadata["check"], doc=doc or f.metadata.get("doc", ""))


BOOL = Predicate(lambda v: isinstance(v, bool), "true or false")


def _finite_triple(v: Any) -> bool:
    return (
        isinstance(v, (list, tuple))
        and len(v) == 3
        and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
    )


#: the reference kinds: closed forms, then the paths of :mod:`.trajectories`
REFERENCE_KINDS = ("circle", "lissajous", "waypoints", "csv", "python")
#: ``module:attr``, optionally ``@/absolute/study.toml`` (the study whose folder holds the module:
#: what a run folder's study.toml records); the one rule of Python references and plugin controllers
FUNCTION_SPEC = PLUGIN_SPEC


def _points(v: Any) -> bool:
    pts = [tuple(p) for p in v] if isinstance(v, (list, tuple)) and all(isinstance(p, (list, tuple)) for p in v) else []
    ok = len(pts) >= 3 and all(
        len(p) == 2 and all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in p)
        for p in pts
    )
    return ok and all(a != b for a, b in zip(pts, pts[1:], strict=False))


@dataclass(frozen=True)
class ReferenceSpec:
    """``reference.*``: the kind and the numbers of every reference family (each kind reads its
    own keys).  ``speed`` is the mean speed over one period of every periodic kind: the circle's
    and the waypoint path's speed (the circle's default when unset), a Lissajous's (``wx`` and
    ``wy`` scaled by one factor) and a closed CSV path's (its time axis scaled); unset (None)
    for those two, their own ``wx, wy`` or times are kept.  An open CSV path or a function has
    no period: a study may not set it for them (:func:`~.trajectories.check_reference`)."""

    kind: str = param("circle", Choice(REFERENCE_KINDS), doc="reference family")
    radius: Any = _same(Circle, "radius")
    speed: Any = param(
        None,
        field_check(Circle, "speed"),
        doc="mean speed over one period [m/s] (circle, waypoints: 0.5 when unset; lissajous, closed csv: "
        "unset keeps their own timing)",
    )
    cx: Any = _same(Circle, "cx")
    cy: Any = _same(Circle, "cy")
    phase: Any = _same(Circle, "phase")
    ax: Any = _same(Lissajous, "ax")
    ay: Any = _same(Lissajous, "ay")
    wx: Any = _same(Lissajous, "wx")
    wy: Any = _same(Lissajous, "wy")
    px: Any = _same(Lissajous, "px")
    py: Any = _same(Lissajous, "py")
    points: Any = param(
        (),
        Predicate(_points, "a list of at least 3 [x, y] pairs of finite numbers, consecutive points distinct"),
        doc="waypoints [[x, y], ...] [m]",
    )
    closed: bool = param(True, BOOL, doc="waypoints/csv: a closed (periodic) path")
    fit_speed: bool = param(False, BOOL, doc="waypoints: run at the largest D-feasible speed [m/s]")
    file: str = param(
        "",
        Predicate(lambda v: isinstance(v, str) and v.strip() != "", "a file name (relative to the study file)"),
        doc="csv: samples t, x, y [s, m, m]",
    )
    smoothing: Any = param(0.0, NONNEGATIVE, doc="csv: residual RMS of the smoothing spline [m] (0: interpolate)")
    function: str = param(
        "",
        Predicate(lambda v: isinstance(v, str) and FUNCTION_SPEC.match(v), "'module:attr' (dotted names)"),
        doc="python: a JAX function or pytree t -> (x, y) [m]",
    )

    def __post_init__(self) -> None:
        # a circle and a waypoint path have no timing of their own: unset, they run at the
        # circle's default speed (so every reader of their cells sees a number)
        if self.speed is None and self.kind in ("circle", "waypoints"):
            object.__setattr__(self, "speed", _default(Circle, "speed"))


#: the keys whose value names an input file (relative to the study file), hashed into meta.json


@dataclass(frozen=True)
class RunSpec:
    """``run.*``: the sampled-data settings a study can set (duration is ``study.duration``)."""

    Ts: Any = _same(RunSettings, "Ts")
    substeps: int = _same(RunSettings, "substeps")
    velocity: str = _same(RunSettings, "velocity")
    family: Any = param(1, Choice((1, -1)), doc="reference family: 1 forward, -1 backward (8)")


@dataclass(frozen=True)
class NoiseSpec:
    """``noise.*``: amplitude per component = level x weight (x, y, theta, vx, vy, omega)."""

    level: Any = param(0.0, NONNEGATIVE, doc="noise level")
    weights: Any = param((1.0,) * 6, Vector(6, NONNEGATIVE), doc="per-component weights")


@dataclass(frozen=True)
class DisturbanceSpec:
    """``disturbance.*``: level per component = level x weight (dx, dy, dtheta) and the model."""

    level: Any = param(0.0, NONNEGATIVE, doc="disturbance level")
    weights: Any = param((1.0,) * 3, Vector(3, NONNEGATIVE), doc="per-component weights")
    model: str = param("constant", Choice(DISTURBANCE_MODELS), doc="disturbance model")
    vector: Any = param(
        None,
        Predicate(_finite_triple, "a list of 3 finite numbers [dx, dy, dtheta] (or 'file:<stem>' in [scenario])"),
        doc="pinned disturbance [m/s^2, m/s^2, rad/s^2] added to every vehicle's drawn one",
    )
    hold: Any = param(_default(DrawSpec, "dist_hold"), POSITIVE, doc="piecewise hold [s]")
    f_min: Any = param(_default(DrawSpec, "f_min"), NONNEGATIVE, doc="sinusoid lowest frequency [Hz]")
    f_max: Any = param(_default(DrawSpec, "f_max"), NONNEGATIVE, doc="sinusoid highest frequency [Hz]")


@dataclass(frozen=True)
class InitSpec:
    """``init.*``: the start distribution about the reference at t = 0."""

    offset: Any = param(_default(DrawSpec, "init_offset"), NONNEGATIVE, doc="start disk radius [m]")
    heading: Any = param(_default(DrawSpec, "init_heading"), NONNEGATIVE, doc="heading spread [rad]")
    velocity: Any = param(_default(DrawSpec, "init_velocity"), NONNEGATIVE, doc="velocity spread [m/s]")


def _spread(doc: str) -> Any:
    return param(None, SPREAD, doc=doc)


@dataclass(frozen=True)
class SpreadSpec:
    """``spread.*``: relative spreads of the drawn gains, vehicle and fans; a per-parameter
    spread left at None takes ``gains`` or ``vehicle`` (resolved in :class:`CellConfig`)."""

    gains: Any = param(0.0, SPREAD, doc="relative spread of every gain")
    gains_distribution: str = param("uniform", Choice(("uniform", "loguniform")), doc="gain spread law")
    vehicle: Any = param(0.0, SPREAD, doc="relative spread of every vehicle parameter")
    rev_ratio: Any = param(0.0, SPREAD, doc="extra relative spread of F_rev/F_fwd")
    lam: Any = _spread("spread of gains.lam")
    k: Any = _spread("spread of gains.k")
    lam_theta: Any = _spread("spread of gains.lam_theta")
    eps: Any = _spread("spread of gains.eps")
    eps_theta: Any = _spread("spread of gains.eps_theta")
    m: Any = _spread("spread of vehicle.m")
    J: Any = _spread("spread of vehicle.J")
    l: Any = _spread("spread of vehicle.l")  # noqa: E741
    b_lin: Any = _spread("spread of vehicle.b_lin")
    b_rot: Any = _spread("spread of vehicle.b_rot")
    F_fwd: Any = _spread("spread of vehicle.F_fwd")
    F_rev: Any = _spread("spread of vehicle.F_rev")
    fan_tau: Any = param(0.0, SPREAD, doc="relative spread of the fan time constant")
    fan_gain: Any = param(0.0, SPREAD, doc="per-fan thrust magnitude error")
    from_stderr: Any = param(0.0, NONNEGATIVE, doc="K: a vehicle parameter with a stderr gets spread K stderr/value")

    def resolved(self, vehicle: Any = None, stderr: StderrSpec | None = None) -> SpreadSpec:
        """Every per-parameter spread filled: an unset vehicle spread whose parameter has a
        standard error (``stderr``) takes ``from_stderr x stderr / value`` (``value`` from
        ``vehicle``) when ``from_stderr > 0``; every other unset one takes ``gains`` / ``vehicle``."""
        fill = {n: self.gains for n in GAIN_FIELDS if getattr(self, n) is None}
        for n in VEHICLE_FIELDS:
            if getattr(self, n) is not None:
                continue
            se = getattr(stderr, n) if stderr is not None else None
            if self.from_stderr and se is not None:
                value = getattr(vehicle, n)  # a zero drag with a stderr has no relative spread: inf (refused)
                fill[n] = self.from_stderr * se / value if value else (math.inf if se else 0.0)
            else:
                fill[n] = self.vehicle
        return dataclasses.replace(self, **fill)


@dataclass(frozen=True)
class PlantSpec:
    """``plant.*``: the true plant's nominal values where they differ from the controller's
    model ``vehicle.*`` (None: the same as ``vehicle.NAME``); the drawn plants spread about them."""

    m: Any = param(None, field_check(VehicleParams, "m"), doc="true plant mass [kg] (default vehicle.m)")
    J: Any = param(None, field_check(VehicleParams, "J"), doc="true plant yaw inertia [kg m^2] (default vehicle.J)")
    l: Any = param(None, field_check(VehicleParams, "l"), doc="true plant lever arm [m] (default vehicle.l)")  # noqa: E741
    b_lin: Any = param(
        None, field_check(VehicleParams, "b_lin"), doc="true plant linear drag [kg/s] (default vehicle.b_lin)"
    )
    b_rot: Any = param(
        None, field_check(VehicleParams, "b_rot"), doc="true plant yaw drag [kg m^2/s] (default vehicle.b_rot)"
    )
    F_fwd: Any = param(
        None, field_check(VehicleParams, "F_fwd"), doc="true plant forward thrust [N] (default vehicle.F_fwd)"
    )
    F_rev: Any = param(
        None, field_check(VehicleParams, "F_rev"), doc="true plant reverse thrust [N] (default vehicle.F_rev)"
    )

    def over(self, vehicle: VehicleParams) -> VehicleParams | None:
        """The true plant's nominal vehicle: ``vehicle`` with the values this table sets
        (float values); None when it sets none (the plant is the model)."""
        if all(getattr(self, n) is None for n in VEHICLE_FIELDS):
            return None
        return VehicleParams(
            **{n: float(getattr(vehicle, n) if getattr(self, n) is None else getattr(self, n)) for n in VEHICLE_FIELDS}
        )


@dataclass(frozen=True)
class StderrSpec:
    """``stderr.*``: standard errors of the nominal vehicle values ``vehicle.*`` [their units]
    (None: no uncertainty stated); ``vehicle.file`` sets them from a calibration's
    ``[vehicle.stderr]``; ``spread.from_stderr`` turns them into spreads."""

    m: Any = param(None, NONNEGATIVE, doc="stderr of vehicle.m [kg]")
    J: Any = param(None, NONNEGATIVE, doc="stderr of vehicle.J [kg m^2]")
    l: Any = param(None, NONNEGATIVE, doc="stderr of vehicle.l [m]")  # noqa: E741
    b_lin: Any = param(None, NONNEGATIVE, doc="stderr of vehicle.b_lin [kg/s]")
    b_rot: Any = param(None, NONNEGATIVE, doc="stderr of vehicle.b_rot [kg m^2/s]")
    F_fwd: Any = param(None, NONNEGATIVE, doc="stderr of vehicle.F_fwd [N]")
    F_rev: Any = param(None, NONNEGATIVE, doc="stderr of vehicle.F_rev [N]")


@dataclass(frozen=True)
class ActuatorSpec:
    """``actuator.*``: nominal fan lag time constant [s] and command delay [samples]."""

    tau: Any = param(0.0, NONNEGATIVE, doc="fan time constant [s]")
    delay: int = param(0, Choice((0, 1)), doc="command delay [samples]")


#: the sections of a cell config: prefix -> dataclass
SECTIONS: dict[str, Any] = {
    "reference": ReferenceSpec,
    "vehicle": VehicleParams,
    "gains": Gains,
    "run": RunSpec,
    "noise": NoiseSpec,
    "disturbance": DisturbanceSpec,
    "init": InitSpec,
    "spread": SpreadSpec,
    "actuator": ActuatorSpec,
    "plant": PlantSpec,
    "stderr": StderrSpec,
}
#: the key of a calibrated vehicle file (a path relative to the study file): read at parse time into
#: ``vehicle.*`` and ``stderr.*`` (:func:`~.parse.parse_study`), never a value of a cell
VEHICLE_FILE = "vehicle.file"
#: scenario keys that may name a table of the ``vehicle.file`` instead of a value (resolved at
#: parse time): ``noise.level = "file"`` takes its ``[noise]`` level and weights,
#: ``disturbance.vector = "file:<stem>"`` its ``[disturbance.<stem>]`` (dx, dy, dtheta)
FROM_VEHICLE_FILE = {"noise.level": "file", "disturbance.vector": "file:"}
#: keys whose value is a path relative to the study file (their SHA-256 goes into ``meta.json``)
FILE_KEYS: tuple[str, ...] = (VEHICLE_FILE, "reference.file")
_CONTROLLER_CHECK = field_check(RunSettings, "controller")
#: a plugin law's gains (``controller_gains.NAME``: the value of gain NAME of its ``gains_type``,
#: checked against the law's own validator once it is imported) and their relative spreads
#: (``controller_spread.NAME``; unset: ``spread.gains``); drawn from a stream of their own
LAW_GAIN_PREFIX = "controller_gains."
LAW_SPREAD_PREFIX = "controller_spread."
_LAW_GAIN_CHECK = Predicate(
    lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v),
    "a finite number (the plugin's own validator checks it when the law is imported)",
)
_IDENT = re.compile(r"^[A-Za-z_]\w*$")


def law_key_check(name: str) -> Any:
    """The validator of a plugin-gain key ``controller_gains.NAME`` or ``controller_spread.NAME``
    (NAME an identifier), or None when ``name`` is not one."""
    for prefix, check in ((LAW_GAIN_PREFIX, _LAW_GAIN_CHECK), (LAW_SPREAD_PREFIX, SPREAD)):
        if name.startswith(prefix) and _IDENT.match(name[len(prefix) :]):
            return check
    return None


_LEVEL_CHECK = NONNEGATIVE
_PATH_CHECK = Predicate(lambda v: isinstance(v, str) and bool(v.strip()), "a file path (relative to the study file)")


def _parameters() -> dict[str, tuple[Any, Any]]:
    out: dict[str, tuple[Any, Any]] = {}
    for prefix, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            default = list(f.default) if isinstance(f.default, tuple) else f.default
            out[f"{prefix}.{f.name}"] = (default, f.metadata["check"])
    out["level"] = (None, _LEVEL_CHECK)
    out[VEHICLE_FILE] = (None, _PATH_CHECK)
    out["controller"] = (_default(RunSettings, "controller"), _CONTROLLER_CHECK)
    return out


#: every scenario parameter: dotted name -> (default, validator), read from the dataclasses
PARAMETERS: dict[str, tuple[Any, Any]] = _parameters()


@dataclass(frozen=True)
class CellConfig:
    """One resolved cell of a study: every scenario value, typed, by section."""

    reference: ReferenceSpec
    vehicle: VehicleParams
    gains: Gains
    run: RunSpec
    noise: NoiseSpec
    disturbance: DisturbanceSpec
    init: InitSpec
    spread: SpreadSpec
    actuator: ActuatorSpec
    plant: PlantSpec = PlantSpec()
    stderr: StderrSpec = StderrSpec()
    controller: str = _default(RunSettings, "controller")
    level: Any = None
    #: a plugin law's ``controller_gains.NAME`` and ``controller_spread.NAME`` values, ``(NAME, value)``
    controller_gains: tuple[tuple[str, Any], ...] = ()
    controller_spread: tuple[tuple[str, Any], ...] = ()

    @classmethod
    def from_values(cls, values: dict[str, Any]) -> CellConfig:
        """Resolve dotted-name values over the defaults; ``level`` sets noise and
        disturbance levels together; unset per-parameter spreads take the group spread."""
        values = dict(values)
        level = values.pop("level", None)
        if level is not None:
            values["noise.level"] = values["disturbance.level"] = level
        controller = values.pop("controller", _default(RunSettings, "controller"))
        law = {
            prefix: tuple(sorted((k[len(prefix) :], values.pop(k)) for k in list(values) if k.startswith(prefix)))
            for prefix in (LAW_GAIN_PREFIX, LAW_SPREAD_PREFIX)
        }
        sections: dict[str, dict[str, Any]] = {p: {} for p in SECTIONS}
        for name, v in values.items():
            prefix, key = name.split(".", 1)
            sections[prefix][key] = tuple(v) if isinstance(v, list) else v
        built = {p: SECTIONS[p](**kw) for p, kw in sections.items()}
        built["spread"] = built["spread"].resolved(built["vehicle"], built["stderr"])
        return cls(
            **built,
            controller=controller,
            level=level,
            controller_gains=law[LAW_GAIN_PREFIX],
            controller_spread=law[LAW_SPREAD_PREFIX],
        )

    def get(self, name: str) -> Any:
        """The value of dotted name ``name`` (``level`` reads ``noise.level``); lists as lists."""
        if name == "controller":
            return self.controller
        if name == "level":
            return self.noise.level
        for prefix, pairs in ((LAW_GAIN_PREFIX, self.controller_gains), (LAW_SPREAD_PREFIX, self.controller_spread)):
            if name.startswith(prefix):
                return dict(pairs).get(name[len(prefix) :])
        prefix, key = name.split(".", 1)
        v = getattr(getattr(self, prefix), key)
        return list(v) if isinstance(v, tuple) else v


#: the human name (with its symbol) and the unit of each name a study sweeps or a figure shows, the
#: one table of the figures' axis labels and legends; a name not here is labelled from its field's doc
LABELS: dict[str, tuple[str, str]] = {
    "level": ("level a (noise amplitude = disturbance level, SI units)", ""),
    "reference.radius": ("radius R", "m"),
    "reference.speed": ("speed v", "m/s"),
    "reference.wx": ("x rate ω_x", "rad/s"),
    "reference.wy": ("y rate ω_y", "rad/s"),
    "vehicle.m": ("mass m", "kg"),
    "vehicle.J": ("yaw inertia J", "kg m²"),
    "vehicle.l": ("lever arm l", "m"),
    "vehicle.b_lin": ("linear drag b", "kg/s"),
    "vehicle.b_rot": ("yaw drag b_θ", "kg m²/s"),
    "vehicle.F_fwd": ("forward thrust F_fwd", "N"),
    "vehicle.F_rev": ("reverse thrust F_rev", "N"),
    "gains.lam": ("position gain λ", "1/s"),
    "gains.k": ("orientation-reference gain k", "s/m"),
    "gains.lam_theta": ("orientation gain λ_θ", "1/s"),
    "gains.eps": ("hysteresis ε", "m/s"),
    "gains.eps_theta": ("hysteresis ε_θ", "rad/s"),
    "gains.theta_max": ("saturation θ_max", "rad"),
    "run.Ts": ("control period T_s", "s"),
    "noise.level": ("noise level", "m, rad, m/s, rad/s"),
    "disturbance.level": ("disturbance level", "m/s², rad/s²"),
    "actuator.tau": ("fan time constant τ", "s"),
    "controller": ("control law", ""),
    "d_margin": ("D-feasibility margin", "relative"),
    "ultimate_p50": ("ultimate bound, median", "m"),
    "ultimate_p90": ("ultimate bound, 90th percentile", "m"),
    "ultimate_max": ("ultimate bound, largest", "m"),
}


def _field_label(name: str) -> tuple[str, str] | None:
    """(name, unit) of dotted name ``name`` from its field's doc (``"mass [kg]"`` -> ``("mass", "kg")``;
    a spread is relative); None for a name that is no field."""
    prefix, _, key = name.partition(".")
    cls = SECTIONS.get(prefix)
    doc = {f.name: f.metadata.get("doc", "") for f in dataclasses.fields(cls)}.get(key) if cls else None
    if doc is None:
        return None
    head = doc.split("[", 1)[0].split(" (", 1)[0].strip() or name
    unit = doc[doc.index("[") + 1 : doc.index("]")] if "[" in doc and "]" in doc else ""
    return head, "relative" if prefix == "spread" and not unit and "relative" not in head else unit


def axis_label(name: str) -> str:
    """A figure's axis label for ``name`` (a swept dotted name, ``level`` or a ``summary.csv``
    column): its human name and unit from :data:`LABELS` (``radius R [m]``), else from its field's
    doc (``true plant mass [kg]``), else the name as it is."""
    found = LABELS.get(name) or _field_label(name)
    if found is None:
        return name
    head, unit = found
    return f"{head} [{unit}]" if unit else head


def value_label(name: str, value: object) -> str:
    """A legend's or panel's text for ``name = value``: the human name without its unit's
    brackets and the value with it (``radius R = 1 m``); a name not labelled as it is."""
    found = LABELS.get(name) or _field_label(name)
    text = f"{value:g}" if isinstance(value, float) else str(value)
    if found is None:
        return f"{name} = {text}"
    head, unit = found
    tail = f" {unit}" if unit and unit != "relative" and "," not in unit else ""
    return f"{head} = {text}{tail}"


def defaults_of(cls: Any) -> dict[str, Any]:
    """Field name -> default of a settings dataclass."""
    return {f.name: f.default for f in dataclasses.fields(cls)}


_NAME_OK = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.")


def _is_str(v: Any) -> bool:
    return isinstance(v, str)


def _names(v: Any) -> bool:
    return isinstance(v, (list, tuple)) and all(isinstance(n, str) for n in v)


def _cells(v: Any) -> bool:
    return isinstance(v, list) and all(isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in v)


#: the default of ``study.converge_bound`` [m] (the Theorem 6 checker's ``CONVERGED_ULT``)
CONVERGE_BOUND = 0.5


@dataclass(frozen=True)
class StudySettings:
    """The ``[study]`` table."""

    name: str = param(
        "study",
        Predicate(
            lambda v: isinstance(v, str) and v and set(v) <= _NAME_OK and not v.startswith("."),
            "a non-empty file-name prefix of letters, digits, '_', '-', '.'",
        ),
        doc="prefix of the figure files",
    )
    description: str = param("", Predicate(_is_str, "a string"), doc="free text")
    seed: int = param(0, Interval(-1, 2**31 - 1, integer=True), doc="study seed")
    vehicles: int = param(1000, Interval(0, 10**9, integer=True), doc="vehicles per cell")
    chunk: int = param(1024, Interval(0, 10**7, integer=True), doc="vehicles per compiled chunk")
    duration: Any = _same(RunSettings, "duration", doc="simulated time [s]")
    transient: Any = param(40.0, NONNEGATIVE, doc="start of the metric window [s]")
    trace_dt: Any = param(0.0, NONNEGATIVE, doc="error-trace period [s] (0: none)")
    cap: Any = param(50.0, POSITIVE, doc="error [m] beyond which a vehicle counts as diverged")
    sweep_mode: str = param("grid", Choice(("grid", "zip")), doc="grid or zip")
    converge_bound: Any = param(
        CONVERGE_BOUND, POSITIVE, doc="a vehicle converged: not diverged and window-max ||e|| below this [m]"
    )
    target_ci: Any = param(
        0.0,
        NONNEGATIVE,
        doc="adaptive: a cell stops once the 95 % interval of its p90 window-max ||e|| is narrower [m] (0: off)",
    )
    round_vehicles: int = param(250, Interval(1, 10**9, integer=True), doc="adaptive: vehicles per round")
    paired: Any = param(
        (), Predicate(_names, "a list of swept names (strings)"), doc="swept names whose cells share vehicle keys"
    )


@dataclass(frozen=True)
class FigureSettings:
    """The ``[figures]`` table."""

    x: Any = param(None, Predicate(_is_str, "a swept dotted name"), doc="swept name on the x axis")
    log_x: bool = param(False, BOOL, doc="log x axis")
    log_y: bool = param(False, BOOL, doc="log y axis")
    bands: Any = param((), Predicate(_cells, "a list of cell indices"), doc="cells of the band figure")
    paths: Any = param((), Predicate(_cells, "a list of cell indices"), doc="cells of the sample-path figure")
    paths_vehicles: int = param(3, Interval(0, 100, integer=True), doc="vehicles per path cell")
    breakdown: bool = param(False, BOOL, doc="mark the breakdown level")


def _keys(cls: Any) -> dict[str, tuple[Any, Any]]:
    return {
        f.name: (list(f.default) if isinstance(f.default, tuple) else f.default, f.metadata["check"])
        for f in dataclasses.fields(cls)
    }


#: the [study] table: key -> (default, validator)
STUDY_KEYS = _keys(StudySettings)
#: [study] keys a run folder's study.toml records only when set (so the studies that do not use
#: them keep their study.toml, and --resume, as before they existed)
WHEN_SET_KEYS = ("target_ci", "round_vehicles", "paired")
#: the [figures] table: key -> (default, validator)
FIGURE_KEYS = _keys(FigureSettings)
TOP_KEYS = ("study", "scenario", "sweep", "figures", "quick")
#: the tables an analysis command reads, each with that command's name; the study layer checks
#: that they are tables and leaves their keys to their analysis, whose validator checks them for
#: every command that reads the file (``sweep`` says it ignores them)
ANALYSIS_TABLES = {"worstcase": "worst-case", "tune": "tune", "sensitivity": "sensitivity"}
