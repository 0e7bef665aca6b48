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

__all__ = ["StudyError", "Study", "PARAMETERS", "STUDY_KEYS", "FR_TOL", "check_references", "load_study", "parse_study",
           "read_toml", "to_toml"]


class StudyError(ValueError):
    """A study file or value is wrong (one line: file, key, value, what is allowed)."""


# ----------------------------------------------------------------------------- schema

def _bound(x: float) -> str:
    return f"{int(x)}" if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def _range_text(low: float, high: float, low_open: bool, high_open: bool, integer: bool) -> str:
    kind = "an integer" if integer else "a number"
    if integer:  # integers: show closed bounds
        if math.isfinite(low) and low_open:
            low, low_open = math.floor(low) + 1, False
        if math.isfinite(high) and high_open:
            high, high_open = math.ceil(high) - 1, False
    has_lo, has_hi = math.isfinite(low), math.isfinite(high)
    if has_lo and has_hi:
        return f"{kind} in {'(' if low_open else '['}{_bound(low)}, {_bound(high)}{')' if high_open else ']'}"
    if has_lo:
        return f"{kind} {'>' if low_open else '>='} {_bound(low)}"
    if has_hi:
        return f"{kind} {'<' if high_open else '<='} {_bound(high)}"
    return f"a finite {kind[2:]}"


def _num(low: float = -math.inf, high: float = math.inf, *, low_open: bool = True, high_open: bool = False,
         integer: bool = False) -> Callable[[Any], str | None]:
    allowed = _range_text(low, high, low_open, high_open, integer)
    if not integer and "finite" not in allowed and not (math.isfinite(low) and math.isfinite(high)):
        allowed = "a finite " + allowed[2:]

    def check(v: Any) -> str | None:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (integer and not isinstance(v, int)):
            return allowed
        if not math.isfinite(v):
            return allowed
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
    allowed = f"a list of {n} numbers, each {item.allowed}"  # type: ignore[attr-defined]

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
    "actuator.tau": (0.0, NONNEG),
    "actuator.delay": (0, _choice(0, 1)),
    "spread.fan_tau": (0.0, SPREAD),
    "spread.fan_gain": (0.0, SPREAD),
    "controller": ("paper", _choice("paper", "nearest", "continuous")),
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
    "breakdown": (False, lambda v: None if isinstance(v, bool) else "true or false"),
}

TOP_KEYS = ("study", "scenario", "sweep", "figures", "quick")


# ----------------------------------------------------------------------------- parsing

#: smallest ||f_r|| [m/s^2] accepted on the horizon grid (theta_r is undefined where it vanishes)
FR_TOL = 1e-6


def _flatten(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in table.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, name + "."))
        else:
            out[name] = v
    return out


def _show(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _unknown(path: str, table: str, key: str, value: Any, known: list[str]) -> StudyError:
    full = f"{table}.{key}" if table else key
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    if close:
        hint = f"did you mean {(table + '.' + close[0]) if table else close[0]!r}?"
    else:
        shown = sorted(known)
        hint = "allowed keys: " + ", ".join(shown[:10]) + (", ..." if len(shown) > 10 else "")
    return StudyError(f"{path}: {full} = {_show(value)}: unknown key; {hint}")


def _check(path: str, key: str, value: Any, validator: Callable[[Any], str | None]) -> None:
    msg = validator(value)
    if msg is not None:
        finite = isinstance(value, float) and not math.isfinite(value)
        raise StudyError(f"{path}: {key} = {_show(value)}: {'must be finite; ' if finite else ''}allowed is {msg}")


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

    def cell_label(self, i: int) -> str:
        """``cell i (name = value, ...)`` for messages."""
        vals = self.cell_values()[i]
        inner = ", ".join(f"{k} = {v!r}" for k, v in vals.items())
        return f"cell {i}" + (f" ({inner})" if inner else "")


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


_NAME_OK = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.")
STUDY_KEYS["name"] = ("study", lambda v: None if isinstance(v, str) and v and set(v) <= _NAME_OK
                      and not v.startswith(".") else "a non-empty file-name prefix of letters, digits, '_', '-', '.'")

#: option names for values given on the command line
_CLI_NAMES = {"vehicles": "--vehicles", "chunk": "--chunk", "seed": "--seed"}


def parse_study(data: dict[str, Any], path: str = "<study>", *, quick: bool = False,
                overrides: dict[str, Any] | None = None) -> Study:
    """Validate a parsed TOML document (see module docstring); ``quick`` applies the
    ``[quick]`` table; ``overrides`` (e.g. from the CLI) replace ``[study]`` values.
    The ``[quick]`` table is validated even when it is not applied."""
    study = _parse(data, path, quick=quick, overrides=overrides)
    if not quick and "quick" in data:
        _parse(data, path, quick=True, overrides=overrides)
    return study


def _parse(data: dict[str, Any], path: str, *, quick: bool, overrides: dict[str, Any] | None) -> Study:
    for k, v in data.items():
        if k not in TOP_KEYS:
            if k in STUDY_KEYS:
                raise StudyError(f"{path}: {k} = {_show(v)}: unknown top-level key; did you mean 'study.{k}' "
                                 "(put it under [study])?")
            if k in PARAMETERS or k.split(".")[0] in {n.split(".")[0] for n in PARAMETERS}:
                raise StudyError(f"{path}: {k} = {_show(v)}: unknown top-level key; did you mean 'scenario.{k}' "
                                 "(put it under [scenario])?")
            raise _unknown(path, "", k, v, list(TOP_KEYS))
    for k in TOP_KEYS:
        if k in data and not isinstance(data[k], dict):
            raise StudyError(f"{path}: {k} = {_show(data[k])}: allowed is a table ([{k}])")
    settings = {k: v[0] for k, v in STUDY_KEYS.items()}
    quick_table = dict(data.get("quick", {}))
    layers = [("study", data.get("study", {}))]
    if quick:
        layers.append(("quick", {k: v for k, v in quick_table.items() if k != "sweep"}))
    for table, layer in layers:
        for k, v in layer.items():
            if k not in STUDY_KEYS:
                raise _unknown(path, table, k, v, list(STUDY_KEYS))
            _check(path, f"{table}.{k}", v, STUDY_KEYS[k][1])
            settings[k] = v
    for k, v in (overrides or {}).items():
        if v is not None:
            _check(path, f"study.{k} (from {_CLI_NAMES.get(k, k)})", v, STUDY_KEYS[k][1])
            settings[k] = v
    where = "quick" if quick and "transient" in quick_table else "study"
    if settings["transient"] >= settings["duration"]:
        raise StudyError(f"{path}: {where}.transient = {settings['transient']!r}: allowed is a number "
                         f"< study.duration = {settings['duration']!r}")

    scenario = _flatten(data.get("scenario", {}))
    for k, v in scenario.items():
        if k not in PARAMETERS:
            raise _unknown(path, "scenario", k, v, list(PARAMETERS))
        _check(path, f"scenario.{k}", v, PARAMETERS[k][1])

    if quick and "sweep" in quick_table:
        sweep_name, sweep_table = "quick.sweep", quick_table["sweep"]
        if not isinstance(sweep_table, dict):
            raise StudyError(f"{path}: quick.sweep = {_show(sweep_table)}: allowed is a table of axes")
    else:
        sweep_name, sweep_table = "sweep", data.get("sweep", {})
    axes = {}
    for k, values in _flatten(sweep_table).items():
        if k not in PARAMETERS:
            raise _unknown(path, sweep_name, k, values, list(PARAMETERS))
        key = f"{sweep_name}.{k}"
        if not isinstance(values, list) or not values:
            raise StudyError(f"{path}: {key} = {_show(values)}: allowed is a non-empty list of values, each "
                             f"{getattr(PARAMETERS[k][1], 'allowed', 'valid')}")
        for v in values:
            msg = PARAMETERS[k][1](v)
            if msg is not None:
                finite = isinstance(v, float) and not math.isfinite(v)
                raise StudyError(f"{path}: {key} = {_show(values)}: element {_show(v)}"
                                 f"{' is not finite' if finite else ''}; allowed is a list of values, each {msg}")
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
        if numeric and len(values) > 1:
            d = [b - a for a, b in zip(values, values[1:])]
            if not (all(x > 0 for x in d) or all(x < 0 for x in d)):
                raise StudyError(f"{path}: {key} = {_show(values)}: allowed is a strictly monotone list "
                                 "(increasing or decreasing, no repeats)")
        elif len({repr(v) for v in values}) < len(values):
            raise StudyError(f"{path}: {key} = {_show(values)}: allowed is a list without repeated values")
        axes[k] = list(values)
    level_at = "sweep" if "level" in axes else "scenario" if "level" in scenario else None
    for other in ("noise.level", "disturbance.level"):
        where_other = sweep_name if other in axes else "scenario" if other in scenario else None
        if level_at and where_other:
            value = axes[other] if other in axes else scenario[other]
            raise StudyError(f"{path}: {where_other}.{other} = {_show(value)}: would be overridden by "
                             f"{level_at}.level (which sets noise.level and disturbance.level); allowed is "
                             "either 'level' or the separate levels, not both")
    if settings["sweep_mode"] == "zip" and len({len(v) for v in axes.values()}) > 1:
        lengths = {k: len(v) for k, v in axes.items()}
        raise StudyError(f"{path}: study.sweep_mode = 'zip': axis lengths {lengths}; allowed is every "
                         f"[{sweep_name}] axis of the same length (or sweep_mode = 'grid')")

    figures = {k: v[0] for k, v in FIGURE_KEYS.items()}
    for k, v in data.get("figures", {}).items():
        if k not in FIGURE_KEYS:
            raise _unknown(path, "figures", k, v, list(FIGURE_KEYS))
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
            raise StudyError(f"{path}: figures.{k} = {figures[k]!r}: allowed is a list of cell indices < {n} "
                             f"(the study has {n} cell{'s' if n != 1 else ''})")
    for i, cfg in enumerate(cells):
        _check_cell(path, study, i, cfg, settings)
    return study


def _multiple(x: float, step: float) -> bool:
    m = x / step
    return round(m) >= 1 and abs(m - round(m)) <= 1e-6 * max(1.0, m)


def _check_cell(path: str, study: Study, i: int, cfg: dict[str, Any], settings: dict[str, Any]) -> None:
    Ts = cfg["run.Ts"]
    cell = f" in {study.cell_label(i)}" if study.axes else ""
    if not _multiple(settings["duration"], Ts):
        if "run.Ts" in study.axes or "run.Ts" in study.scenario:
            where = "sweep" if "run.Ts" in study.axes else "scenario"
            raise StudyError(f"{path}: {where}.run.Ts = {Ts!r}{cell}: allowed is a number that divides "
                             f"study.duration = {settings['duration']!r} into a whole number of samples")
        raise StudyError(f"{path}: study.duration = {settings['duration']!r}{cell}: allowed is a positive multiple "
                         f"of run.Ts = {Ts!r}")
    if settings["trace_dt"] and not _multiple(settings["trace_dt"], Ts):
        raise StudyError(f"{path}: study.trace_dt = {settings['trace_dt']!r}{cell}: allowed is 0 or a positive "
                         f"multiple of run.Ts = {Ts!r}")
    if cfg["disturbance.model"] == "piecewise" and not _multiple(cfg["disturbance.hold"], Ts):
        raise StudyError(f"{path}: disturbance.hold = {cfg['disturbance.hold']!r}{cell}: allowed is a positive "
                         f"multiple of run.Ts = {Ts!r}")
    if cfg["disturbance.f_max"] < cfg["disturbance.f_min"]:
        raise StudyError(f"{path}: disturbance.f_max = {cfg['disturbance.f_max']!r}{cell}: allowed is a number "
                         f">= disturbance.f_min = {cfg['disturbance.f_min']!r}")


def check_references(study: Study) -> list[float]:
    """The smallest ``||f_r||`` [m/s^2] of each cell's reference on the horizon grid
    (that of the D-feasibility margin: 20 points per second, 201 to 4001 points over
    ``[0, duration]``); raises :class:`StudyError` where it falls
    below :data:`FR_TOL` (theta_r, eq. 8, is undefined there).  Uses JAX, so call it
    after the precision (x64) has been chosen."""
    import numpy as np

    from .feasibility import reference_inputs
    from .params import VehicleParams
    from .sweep import reference_from

    ref_keys = sorted(k for k in PARAMETERS if k.startswith("reference."))
    cache: dict[tuple[Any, ...], tuple[float, float]] = {}
    out = []
    duration = float(study.settings["duration"])
    # the grid of the D-feasibility margin (sweep.cell_margin), so the two share compiled ops
    n_points = int(min(4001, max(201, duration / 0.05)))
    for i, cfg in enumerate(study.cells()):
        key = (tuple(cfg[k] for k in ref_keys), cfg["vehicle.m"], cfg["vehicle.b_lin"], cfg["run.family"])
        if key not in cache:
            vehicle = VehicleParams(m=float(cfg["vehicle.m"]), b_lin=float(cfg["vehicle.b_lin"]))
            t, u1r, _ = reference_inputs(reference_from(cfg), vehicle, horizon=duration, n_points=n_points,
                                         family=float(cfg["run.family"]))
            norm = np.abs(np.asarray(u1r, dtype=float))
            j = int(np.argmin(np.where(np.isfinite(norm), norm, -np.inf)))  # a NaN counts as a zero
            cache[key] = (float(norm[j]), float(np.asarray(t)[j]))
        low, t_low = cache[key]
        out.append(low)
        if not (low >= FR_TOL):
            refs = ", ".join(f"{k} = {cfg[k]!r}" for k in ref_keys
                             if k in study.scenario or k in study.axes or k == "reference.kind")
            cell = f" in {study.cell_label(i)}" if study.axes else ""
            raise StudyError(f"{study.path}: reference{cell}: {refs}, vehicle.b_lin = {cfg['vehicle.b_lin']!r}: "
                             f"||f_r|| = ||p_r'' + beta p_r'|| falls to {low:.3g} m/s^2 at t = {t_low:.4g} s; "
                             f"allowed is a reference with ||f_r|| >= {FR_TOL:g} m/s^2 on the horizon grid "
                             "of [0, duration] (theta_r is undefined where it vanishes)")
    return out


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; every failure is one :class:`StudyError` line (syntax errors
    carry their line number)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StudyError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise StudyError(f"{path}: is a folder; allowed is a study file (TOML)") from None
    except UnicodeDecodeError as exc:
        raise StudyError(f"{path}: cannot read: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise StudyError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{path}: malformed TOML: {' '.join(str(exc).split())}") from None


def load_study(path: str | Path, *, quick: bool = False, overrides: dict[str, Any] | None = None) -> Study:
    """Read and validate a study file."""
    return parse_study(read_toml(path), str(path), quick=quick, overrides=overrides)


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
