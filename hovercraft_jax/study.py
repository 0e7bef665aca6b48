"""Study files: schema, validation and resolution into cells (studies/README.md).

A study is a TOML file with tables ``[study]`` (seed, vehicles, duration, ...),
``[scenario]`` (base values of any parameter by dotted name), ``[sweep]`` (axes:
dotted name -> list of values), optional ``[figures]`` and ``[quick]``.  Every
problem is reported as a :class:`StudyError` naming the file, the dotted key, the
bad value and what is allowed, before anything is computed.
"""

from __future__ import annotations

import difflib
import itertools
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

__all__ = ["StudyError", "Study", "PARAMETERS", "STUDY_KEYS", "load_study", "parse_study", "to_toml"]


class StudyError(ValueError):
    """A study file or value is wrong (one line: file, key, value, what is allowed)."""


# ----------------------------------------------------------------------------- schema

def _num(low: float = -math.inf, high: float = math.inf, *, low_open: bool = True, high_open: bool = False,
         integer: bool = False) -> Callable[[Any], str | None]:
    lb, rb = ("(" if low_open else "["), (")" if high_open else "]")
    kind = "an integer" if integer else "a number"
    allowed = f"{kind} in {lb}{low:g}, {high:g}{rb}"

    def check(v: Any) -> str | None:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (integer and not isinstance(v, int)):
            return allowed
        if not math.isfinite(v):
            return f"a finite {kind[2:] if kind.startswith('a ') else kind}" + f" in {lb}{low:g}, {high:g}{rb}"
        ok_lo = v > low if low_open else v >= low
        ok_hi = v < high if high_open else v <= high
        return None if ok_lo and ok_hi else allowed

    check.allowed = allowed  # type: ignore[attr-defined]
    return check


def _choice(*options: str) -> Callable[[Any], str | None]:
    allowed = "one of " + ", ".join(repr(o) for o in options)

    def check(v: Any) -> str | None:
        return None if v in options else allowed

    check.allowed = allowed  # type: ignore[attr-defined]
    return check


def _vector(n: int, item: Callable[[Any], str | None]) -> Callable[[Any], str | None]:
    allowed = f"a list of {n} numbers, each {item.allowed[2:] if item.allowed.startswith('a ') else item.allowed}"  # type: ignore[attr-defined]

    def check(v: Any) -> str | None:
        if not isinstance(v, list) or len(v) != n or any(item(x) for x in v):
            return allowed
        return None

    check.allowed = allowed  # type: ignore[attr-defined]
    return check


POS = _num(0.0)
NONNEG = _num(0.0, low_open=False)
REAL = _num()
SPREAD = _num(0.0, 1.0, low_open=False, high_open=True)

#: every scenario parameter: dotted name -> (default, validator)
PARAMETERS: dict[str, tuple[Any, Callable[[Any], str | None]]] = {
    "reference.kind": ("circle", _choice("circle", "lissajous")),
    "reference.radius": (2.0, POS),
    "reference.speed": (0.5, POS),
    "reference.cx": (0.0, REAL),
    "reference.cy": (0.0, REAL),
    "reference.phase": (0.0, REAL),
    "reference.ax": (2.0, POS),
    "reference.ay": (1.0, POS),
    "reference.wx": (0.25, POS),
    "reference.wy": (0.5, POS),
    "reference.px": (0.0, REAL),
    "reference.py": (0.0, REAL),
    "vehicle.m": (0.80, POS),
    "vehicle.J": (0.0090, POS),
    "vehicle.l": (0.075, POS),
    "vehicle.b_lin": (0.60, NONNEG),
    "vehicle.b_rot": (0.0045, NONNEG),
    "vehicle.F_fwd": (0.40, POS),
    "vehicle.F_rev": (0.40, POS),
    "gains.lam": (1.0, POS),
    "gains.k": (1.0, POS),
    "gains.lam_theta": (6.0, POS),
    "gains.eps": (0.05, NONNEG),
    "gains.eps_theta": (0.05, NONNEG),
    "gains.theta_max": (math.pi / 2, _num(0.0, math.pi / 2 + 1e-9)),
    "run.Ts": (0.04, POS),
    "run.substeps": (4, _num(0, 1000, integer=True)),
    "run.velocity": ("state", _choice("state", "fd")),
    "run.family": (1, _choice(1, -1)),
    "level": (None, NONNEG),
    "noise.level": (0.0, NONNEG),
    "noise.weights": ([1.0] * 6, _vector(6, NONNEG)),
    "disturbance.level": (0.0, NONNEG),
    "disturbance.weights": ([1.0] * 3, _vector(3, NONNEG)),
    "disturbance.model": ("constant", _choice("none", "constant", "piecewise", "sinusoid")),
    "disturbance.hold": (2.0, POS),
    "disturbance.f_min": (0.05, NONNEG),
    "disturbance.f_max": (0.5, NONNEG),
    "init.offset": (0.5, NONNEG),
    "init.heading": (0.5, NONNEG),
    "init.velocity": (0.0, NONNEG),
    "spread.gains": (0.0, SPREAD),
    "spread.gains_distribution": ("uniform", _choice("uniform", "loguniform")),
    "spread.vehicle": (0.0, SPREAD),
    "spread.rev_ratio": (0.0, SPREAD),
    **{f"spread.{n}": (None, SPREAD) for n in ("lam", "k", "lam_theta", "eps", "eps_theta")},
    **{f"spread.{n}": (None, SPREAD) for n in ("m", "J", "l", "b_lin", "b_rot", "F_fwd", "F_rev")},
    "controller": ("paper", _choice("paper")),
}

#: the [study] table: key -> (default, validator); None default = required
STUDY_KEYS: dict[str, tuple[Any, Callable[[Any], str | None]]] = {
    "name": ("study", lambda v: None if isinstance(v, str) and v else "a non-empty string"),
    "description": ("", lambda v: None if isinstance(v, str) else "a string"),
    "seed": (0, _num(-1, 2**31 - 1, integer=True)),
    "vehicles": (1000, _num(0, 10**9, integer=True)),
    "chunk": (1024, _num(0, 10**7, integer=True)),
    "duration": (80.0, POS),
    "transient": (40.0, NONNEG),
    "trace_dt": (0.0, NONNEG),
    "cap": (50.0, POS),
    "sweep_mode": ("grid", _choice("grid", "zip")),
}

FIGURE_KEYS: dict[str, tuple[Any, Callable[[Any], str | None]]] = {
    "x": (None, lambda v: None if isinstance(v, str) else "a swept dotted name"),
    "log_x": (False, lambda v: None if isinstance(v, bool) else "true or false"),
    "log_y": (False, lambda v: None if isinstance(v, bool) else "true or false"),
    "bands": ([], lambda v: None if isinstance(v, list) and all(isinstance(i, int) and i >= 0 for i in v)
              else "a list of cell indices"),
    "paths": ([], lambda v: None if isinstance(v, list) and all(isinstance(i, int) and i >= 0 for i in v)
              else "a list of cell indices"),
    "paths_vehicles": (3, _num(0, 100, integer=True)),
}

TOP_KEYS = ("study", "scenario", "sweep", "figures", "quick")


# ----------------------------------------------------------------------------- parsing

def _flatten(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in table.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, name + "."))
        else:
            out[name] = v
    return out


def _unknown(where: str, key: str, known: list[str]) -> StudyError:
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]!r}?" if close else f"; known keys: {', '.join(sorted(known)[:12])}..."
    return StudyError(f"{where}: unknown key {key!r}{hint}")


def _check(where: str, key: str, value: Any, validator: Callable[[Any], str | None]) -> None:
    if isinstance(value, float) and not math.isfinite(value):
        raise StudyError(f"{where}: {key} = {value!r}: must be finite ({validator.allowed})")  # type: ignore[attr-defined]
    msg = validator(value)
    if msg is not None:
        raise StudyError(f"{where}: {key} = {value!r}: allowed is {msg}")


@dataclass(frozen=True)
class Study:
    """A validated study: settings, base scenario, axes and the resolved cells."""

    path: str
    settings: dict[str, Any]
    scenario: dict[str, Any]
    axes: dict[str, list[Any]]
    figures: dict[str, Any]
    quick: dict[str, Any]

    def cells(self) -> list[dict[str, Any]]:
        """Resolved parameter dicts, one per cell, in sweep order."""
        names = list(self.axes)
        if not names:
            combos: list[tuple[Any, ...]] = [()]
        elif self.settings["sweep_mode"] == "zip":
            combos = list(zip(*self.axes.values()))
        else:
            combos = list(itertools.product(*self.axes.values()))
        out = []
        for combo in combos:
            cfg = dict(self.scenario)
            cfg.update(dict(zip(names, combo)))
            out.append(resolve(cfg))
        return out

    def cell_values(self) -> list[dict[str, Any]]:
        """The swept values of each cell (dotted name -> value)."""
        return [{n: c[n] if n != "level" else c["noise.level"] for n in self.axes} for c in self.cells()]


def resolve(cfg: dict[str, Any]) -> dict[str, Any]:
    """Fill defaults and aliases of a scenario dict (``level`` sets noise and disturbance)."""
    full = {k: v[0] for k, v in PARAMETERS.items()}
    full.update(cfg)
    if full.get("level") is not None:
        full["noise.level"] = full["disturbance.level"] = full["level"]
    for n in ("lam", "k", "lam_theta", "eps", "eps_theta"):
        if full[f"spread.{n}"] is None:
            full[f"spread.{n}"] = full["spread.gains"]
    for n in ("m", "J", "l", "b_lin", "b_rot", "F_fwd", "F_rev"):
        if full[f"spread.{n}"] is None:
            full[f"spread.{n}"] = full["spread.vehicle"]
    return full


def parse_study(data: dict[str, Any], path: str = "<study>", *, quick: bool = False,
                overrides: dict[str, Any] | None = None) -> Study:
    """Validate a parsed TOML document (see module docstring); ``quick`` applies the
    ``[quick]`` table; ``overrides`` (e.g. from the CLI) replace ``[study]`` values."""
    for k in data:
        if k not in TOP_KEYS:
            raise _unknown(path, k, list(TOP_KEYS))
    for k in TOP_KEYS:
        if k in data and not isinstance(data[k], dict):
            raise StudyError(f"{path}: [{k}] must be a table")
    settings = {k: v[0] for k, v in STUDY_KEYS.items()}
    quick_table = dict(data.get("quick", {}))
    layers = [("study", data.get("study", {}))]
    if quick:
        layers.append(("quick", {k: v for k, v in quick_table.items() if k != "sweep"}))
    for table, layer in layers:
        for k, v in layer.items():
            if k not in STUDY_KEYS:
                raise _unknown(f"{path}: [{table}]", k, list(STUDY_KEYS))
            _check(path, f"{table}.{k}", v, STUDY_KEYS[k][1])
            settings[k] = v
    for k, v in (overrides or {}).items():
        if v is not None:
            _check(path, f"study.{k} (command line)", v, STUDY_KEYS[k][1])
            settings[k] = v
    if settings["vehicles"] < 1:
        raise StudyError(f"{path}: study.vehicles = {settings['vehicles']}: allowed is an integer >= 1")
    if settings["chunk"] < 1:
        raise StudyError(f"{path}: study.chunk = {settings['chunk']}: allowed is an integer >= 1")
    if settings["transient"] >= settings["duration"]:
        raise StudyError(f"{path}: study.transient = {settings['transient']!r}: must be < study.duration "
                         f"({settings['duration']!r})")

    scenario = _flatten(data.get("scenario", {}))
    for k, v in scenario.items():
        if k not in PARAMETERS:
            raise _unknown(f"{path}: [scenario]", k, list(PARAMETERS))
        _check(path, f"scenario.{k}", v, PARAMETERS[k][1])

    sweep_table = quick_table.get("sweep") if quick and "sweep" in quick_table else data.get("sweep", {})
    axes = {}
    for k, values in _flatten(sweep_table).items():
        if k not in PARAMETERS:
            raise _unknown(f"{path}: [sweep]", k, list(PARAMETERS))
        if not isinstance(values, list) or not values:
            raise StudyError(f"{path}: sweep.{k} = {values!r}: allowed is a non-empty list of values")
        for v in values:
            _check(path, f"sweep.{k}", v, PARAMETERS[k][1])
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values) and len(values) > 1:
            d = [b - a for a, b in zip(values, values[1:])]
            if not (all(x > 0 for x in d) or all(x < 0 for x in d)):
                raise StudyError(f"{path}: sweep.{k} = {values!r}: allowed is a strictly monotone list")
        axes[k] = list(values)
    if settings["sweep_mode"] == "zip" and len({len(v) for v in axes.values()}) > 1:
        raise StudyError(f"{path}: study.sweep_mode = 'zip': every [sweep] axis must have the same length")

    figures = {k: v[0] for k, v in FIGURE_KEYS.items()}
    for k, v in data.get("figures", {}).items():
        if k not in FIGURE_KEYS:
            raise _unknown(f"{path}: [figures]", k, list(FIGURE_KEYS))
        _check(path, f"figures.{k}", v, FIGURE_KEYS[k][1])
        figures[k] = v
    if figures["x"] is not None and figures["x"] not in axes:
        raise StudyError(f"{path}: figures.x = {figures['x']!r}: allowed is one of the swept names {list(axes)}")

    study = Study(path=path, settings=settings, scenario=scenario, axes=axes, figures=figures, quick=quick_table)
    cells = study.cells()
    n = len(cells)
    for k in ("bands", "paths"):
        bad = [i for i in figures[k] if i >= n]
        if bad:
            raise StudyError(f"{path}: figures.{k} = {figures[k]!r}: cell indices must be < {n}")
    for i, cfg in enumerate(cells):
        _check_cell(path, i, cfg, settings)
    return study


def _check_cell(path: str, i: int, cfg: dict[str, Any], settings: dict[str, Any]) -> None:
    where = f"{path}: cell {i}"
    n = settings["duration"] / cfg["run.Ts"]
    if abs(n - round(n)) > 1e-6 * max(1.0, n):
        raise StudyError(f"{where}: study.duration = {settings['duration']!r} is not a multiple of run.Ts = "
                         f"{cfg['run.Ts']!r}")
    if settings["trace_dt"]:
        m = settings["trace_dt"] / cfg["run.Ts"]
        if abs(m - round(m)) > 1e-6 * max(1.0, m) or round(m) < 1:
            raise StudyError(f"{where}: study.trace_dt = {settings['trace_dt']!r} must be a positive multiple of "
                             f"run.Ts = {cfg['run.Ts']!r}")
    if cfg["disturbance.model"] == "piecewise":
        m = cfg["disturbance.hold"] / cfg["run.Ts"]
        if abs(m - round(m)) > 1e-6 * max(1.0, m) or round(m) < 1:
            raise StudyError(f"{where}: disturbance.hold = {cfg['disturbance.hold']!r} must be a positive "
                             f"multiple of run.Ts = {cfg['run.Ts']!r}")
    if cfg["disturbance.f_max"] < cfg["disturbance.f_min"]:
        raise StudyError(f"{where}: disturbance.f_max = {cfg['disturbance.f_max']!r} must be >= "
                         f"disturbance.f_min = {cfg['disturbance.f_min']!r}")


def load_study(path: str | Path, *, quick: bool = False, overrides: dict[str, Any] | None = None) -> Study:
    """Read and validate a study file (TOML syntax errors carry their line number)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StudyError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise StudyError(f"{path}: cannot read: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{path}: malformed TOML: {exc}") from None
    return parse_study(data, str(path), quick=quick, overrides=overrides)


# ----------------------------------------------------------------------------- writing

def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


def to_toml(study: Study) -> str:
    """The resolved study (every setting explicit, quick overrides applied) as TOML."""
    lines = ["# resolved study written by hovercraft-mc sweep", "[study]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in study.settings.items()]
    lines += ["", "[scenario]"]
    lines += [f'"{k}" = {_toml_value(v)}' for k, v in sorted(study.scenario.items())]
    lines += ["", "[sweep]"]
    lines += [f'"{k}" = {_toml_value(v)}' for k, v in study.axes.items()]
    lines += ["", "[figures]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in study.figures.items() if v is not None]
    return "\n".join(lines) + "\n"
