"""Study files: schema, validation and resolution into cells (studies/README.md).

A study is a TOML file with tables ``[study]`` (seed, vehicles, duration, ...),
``[scenario]`` (base values of any parameter by dotted name), ``[sweep]`` (axes:
dotted name -> list of values), optional ``[figures]`` and ``[quick]``.  Every
problem is reported as a :class:`StudyError` naming the file, the dotted key, the
bad value and what is allowed, before anything is computed.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..core.params import is_multiple
from ..mc.cell import VEHICLE_FIELDS
from .reading import analysis_table, check_value, input_path, key_text, read_toml, show, unknown_key
from .schema import (
    ANALYSIS_TABLES,
    FIGURE_KEYS,
    FILE_KEYS,
    PARAMETERS,
    STUDY_KEYS,
    TOP_KEYS,
    VEHICLE_FILE,
    WHEN_SET_KEYS,
    CellConfig,
    FigureSettings,
    StudyError,
    StudySettings,
    law_key_check,
)
from .trajectories import check_reference, module_file, resolve_files
from .vehicle_file import from_vehicle_file, with_vehicle_file

__all__ = [
    "Study",
    "load_study",
    "parse_study",
    "read_toml",
    "to_toml",
    "quick_applies",
    "input_files",
    "input_path",
]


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


def _as_written(key: str, value: Any) -> Any:
    """A swept value as a study file writes it: a module spec (``controller``, ``reference.function``)
    without the ``@STUDY`` suffix of a run folder's study.toml."""
    if key in ("controller", "reference.function") and isinstance(value, str):
        return value.partition("@")[0]
    return value


@dataclass(frozen=True)
class Study:
    """A validated study: settings, base scenario (the dotted values the file sets), axes;
    ``analysis_tables``: the analysis tables (:data:`~.schema.ANALYSIS_TABLES`) the file holds,
    which the study leaves to their commands (never written by :func:`to_toml`)."""

    path: str
    settings: StudySettings
    scenario: dict[str, Any]
    axes: dict[str, list[Any]]
    figures: FigureSettings
    quick: dict[str, Any]
    analysis_tables: tuple[str, ...] = ()
    #: file-valued keys read into values at parse time (``(key, value as written)``: ``vehicle.file``)
    inputs: tuple[tuple[str, str], ...] = ()

    def cell_values(self) -> list[dict[str, Any]]:
        """The swept values of each cell (dotted name -> value), in sweep order, as the study file
        writes them: a plugin controller or a Python reference without the ``@STUDY`` a run folder's
        study.toml adds (so its summary.csv, labels and pairs read the same from either file)."""
        return [{k: _as_written(k, v) for k, v in values.items()} for values in self._values()]

    def _values(self) -> list[dict[str, Any]]:
        """The swept values of each cell as parsed (a module spec with its ``@STUDY``, if given)."""
        names = list(self.axes)
        if not names:
            return [{}]
        if self.settings.sweep_mode == "zip":
            combos = list(zip(*self.axes.values(), strict=False))  # lengths checked by parse_study
        else:
            combos = list(itertools.product(*self.axes.values()))
        return [dict(zip(names, combo, strict=True)) for combo in combos]

    def cells(self) -> list[CellConfig]:
        """The resolved config of each cell, in sweep order (a reference's file names made
        absolute, :func:`~.trajectories.resolve_files`)."""
        return list(self._cells)

    @functools.cached_property
    def _cells(self) -> tuple[CellConfig, ...]:
        # validated once per study: callers ask for one cell of many (a 1000-cell study's per-cell
        # lines would otherwise validate 10^6 cells)
        return tuple(
            resolve_files(CellConfig.from_values({**self.scenario, **values}), self.path) for values in self._values()
        )

    def _grid(self) -> list[tuple[int, ...]]:
        """Each cell's value index on every axis (grid mode, sweep order)."""
        return list(itertools.product(*(range(len(v)) for v in self.axes.values())))

    def key_indices(self) -> list[int]:
        """The vehicle-key index of each cell (the ``cell`` of
        :func:`~hovercraft_jax.core.keys.vehicle_key`): the cell's own index, or with
        ``study.paired`` its index in the grid of the other axes (mixed radix over them in
        their order), so cells that differ only on the paired axes draw the same vehicles."""
        paired = set(self.settings.paired)
        if not paired:
            return list(range(len(self.cell_values())))
        if self.settings.sweep_mode != "grid":
            raise ValueError("study.paired: allowed only with study.sweep_mode = 'grid'")
        sizes = [len(v) for v in self.axes.values()]
        rest = [j for j, name in enumerate(self.axes) if name not in paired]
        out = []
        for combo in self._grid():
            k = 0
            for j in rest:
                k = k * sizes[j] + combo[j]
            out.append(k)
        return out

    def key_index(self, i: int) -> int:
        """The vehicle-key index of cell ``i`` (:meth:`key_indices`)."""
        return self.key_indices()[i]

    def paired_reference(self, i: int) -> int | None:
        """The reference cell of cell ``i`` under ``study.paired``: the same values on the other
        axes and the first value of every paired axis (None: ``i`` is a reference cell, or the
        study pairs nothing)."""
        paired = set(self.settings.paired)
        if not paired:
            return None
        grid = self._grid()
        ref = tuple(0 if name in paired else c for name, c in zip(self.axes, grid[i], strict=True))
        return None if ref == grid[i] else grid.index(ref)

    def cell_label(self, i: int) -> str:
        """``cell i (name = value, ...)`` for messages."""
        vals = self.cell_values()[i]
        inner = ", ".join(f"{k} = {v!r}" for k, v in vals.items())
        return f"cell {i}" + (f" ({inner})" if inner else "")


#: option names for values given on the command line
_CLI_NAMES = {"vehicles": "--vehicles", "chunk": "--chunk", "seed": "--seed", "target_ci": "--target-ci"}


def quick_applies(data: dict[str, Any], quick: bool, analysis: str | None = None) -> bool:
    """Whether ``--quick`` applies the study's ``[quick]`` table for a command that runs analysis
    table ``analysis`` (:data:`~.schema.ANALYSIS_TABLES`; its ``[NAME.quick]`` sub-table already
    checked to be a table): always when the study has one; without one, ``--quick`` is an error
    (:func:`parse_study`) unless the analysis' sub-table alone is the quick variant (then the study
    itself runs in full).  ``analysis`` None (a command that runs none, as ``sweep``): ``quick``."""
    own = data.get(analysis, {}).get("quick", {}) if analysis is not None else {}
    return quick and ("quick" in data or not own)


def parse_study(
    data: dict[str, Any], path: str = "<study>", *, quick: bool = False, overrides: dict[str, Any] | None = None
) -> Study:
    """Validate a parsed TOML document (see module docstring); ``quick`` applies the
    ``[quick]`` table; ``overrides`` (e.g. from the CLI) replace ``[study]`` values.
    The ``[quick]`` table is validated even when it is not applied; ``quick`` without one
    is an error (never a silent full run)."""
    if quick and "quick" not in data:
        raise StudyError(
            f"{path}: --quick: the study has no [quick] table; allowed is --quick only with a study "
            "that has one (add a [quick] table, or drop --quick)"
        )
    study = _parse(data, path, quick=quick, overrides=overrides)
    if not quick and "quick" in data:
        _parse(data, path, quick=True, overrides=overrides)
    return study


def _parse(data: dict[str, Any], path: str, *, quick: bool, overrides: dict[str, Any] | None) -> Study:
    """One validation of ``data`` (:func:`parse_study`), with or without its ``[quick]`` table
    applied: the tables one by one, the checks across them, then each cell; the first problem raises."""
    _check_top_level(data, path)
    quick_table = dict(data.get("quick", {}))
    settings = _settings(data, path, quick=quick, quick_table=quick_table, overrides=overrides)
    scenario = _scenario(data, path)
    sweep_name, sweep_table = _sweep_table(data, path, quick=quick, quick_table=quick_table)
    axes = _axes(path, sweep_name, sweep_table)
    scenario, inputs = _read_vehicle_file(path, scenario, axes, sweep_name)
    _check_levels(path, scenario, axes, sweep_name)
    if settings.sweep_mode == "zip" and len({len(v) for v in axes.values()}) > 1:
        lengths = {k: len(v) for k, v in axes.items()}
        raise StudyError(
            f"{path}: study.sweep_mode = 'zip': axis lengths {lengths}; allowed is every "
            f"[{sweep_name}] axis of the same length (or sweep_mode = 'grid')"
        )
    _check_paired(path, settings, axes, sweep_name)
    _check_adaptive(path, settings, overrides or {})
    figures = _figures(
        data, path, settings, axes, trace_dt_at="quick" if quick and "trace_dt" in quick_table else "study"
    )
    study = Study(
        path=path,
        settings=settings,
        scenario=scenario,
        axes=axes,
        figures=figures,
        quick=quick_table,
        analysis_tables=tuple(k for k in ANALYSIS_TABLES if k in data),
        inputs=inputs,
    )
    _check_cells(path, study)
    return study


def _check_top_level(data: dict[str, Any], path: str) -> None:
    """Every top-level key a known table (an analysis table's keys left to its analysis), a
    misplaced ``[study]`` key or scenario parameter named as such, and every table a table."""
    for k, v in data.items():
        if k in ANALYSIS_TABLES:
            analysis_table(path, k, v)  # its keys and values: its analysis' validator checks them
            continue
        if k not in TOP_KEYS:
            if k in STUDY_KEYS:
                raise StudyError(
                    f"{path}: {k} = {show(v)}: unknown top-level key; did you mean 'study.{k}' (put it under [study])?"
                )
            if k in PARAMETERS or k.split(".")[0] in {n.split(".")[0] for n in PARAMETERS}:
                raise StudyError(
                    f"{path}: {key_text(k)} = {show(v)}: unknown top-level key; did you mean 'scenario.{key_text(k)}' "
                    "(put it under [scenario])?"
                )
            raise unknown_key(path, "", k, v, [*TOP_KEYS, *ANALYSIS_TABLES])
    for k in TOP_KEYS:
        if k in data and not isinstance(data[k], dict):
            raise StudyError(f"{path}: {k} = {show(data[k])}: allowed is a table ([{k}])")


def _settings(
    data: dict[str, Any], path: str, *, quick: bool, quick_table: dict[str, Any], overrides: dict[str, Any] | None
) -> StudySettings:
    """The ``[study]`` settings: their defaults, the file's values, with ``quick`` those of its
    ``[quick]`` table (but its sweep), then the ``overrides`` given (None: not given); the
    transient must end before the run does."""
    sv = {k: v[0] for k, v in STUDY_KEYS.items()}
    layers = [("study", data.get("study", {}))]
    if quick:
        layers.append(("quick", {k: v for k, v in quick_table.items() if k != "sweep"}))
    for table, layer in layers:
        for k, v in layer.items():
            if k not in STUDY_KEYS:
                raise unknown_key(path, table, k, v, list(STUDY_KEYS))
            check_value(path, f"{table}.{k}", v, STUDY_KEYS[k][1])
            sv[k] = v
    for k, v in (overrides or {}).items():
        if v is not None:
            check_value(path, f"study.{k} (from {_CLI_NAMES.get(k, k)})", v, STUDY_KEYS[k][1])
            sv[k] = v
    sv["paired"] = tuple(sv["paired"])
    settings = StudySettings(**sv)
    where = "quick" if quick and "transient" in quick_table else "study"
    if settings.transient >= settings.duration:
        raise StudyError(
            f"{path}: {where}.transient = {settings.transient!r}: allowed is a number "
            f"< study.duration = {settings.duration!r}"
        )
    return settings


def _scenario(data: dict[str, Any], path: str) -> dict[str, Any]:
    """The ``[scenario]`` values by dotted name, each checked (a plugin law's gain by its law's
    check; a value naming a table of the calibrated vehicle file only beside ``vehicle.file``)."""
    scenario = _flatten(data.get("scenario", {}))
    for k, v in scenario.items():
        if law_key_check(k) is not None:
            check_value(path, f"scenario.{k}", v, law_key_check(k))
            continue
        if k not in PARAMETERS:
            raise unknown_key(path, "scenario", k, v, list(PARAMETERS))
        if from_vehicle_file(k, v):
            if VEHICLE_FILE not in scenario:
                raise StudyError(
                    f"{path}: scenario.{k} = {v!r}: names a table of the calibrated vehicle file; allowed only "
                    f"with scenario.{VEHICLE_FILE}"
                )
            continue
        check_value(path, f"scenario.{k}", v, PARAMETERS[k][1])
    return scenario


def _sweep_table(
    data: dict[str, Any], path: str, *, quick: bool, quick_table: dict[str, Any]
) -> tuple[str, dict[str, Any]]:
    """The sweep's table and its name in messages: ``[quick.sweep]`` when ``quick`` applies one,
    else ``[sweep]`` (empty: none)."""
    if quick and "sweep" in quick_table:
        sweep_name, sweep_table = "quick.sweep", quick_table["sweep"]
        if not isinstance(sweep_table, dict):
            raise StudyError(f"{path}: quick.sweep = {show(sweep_table)}: allowed is a table of axes")
        return sweep_name, sweep_table
    return "sweep", data.get("sweep", {})


def _axes(path: str, sweep_name: str, sweep_table: dict[str, Any]) -> dict[str, list[Any]]:
    """The sweep axes by dotted name: each a non-empty list of valid values, strictly monotone
    where it is numeric (of more than one value), else without repeats."""
    axes = {}
    for k, values in _flatten(sweep_table).items():
        if k not in PARAMETERS and law_key_check(k) is None:
            raise unknown_key(path, sweep_name, k, values, list(PARAMETERS))
        check = PARAMETERS[k][1] if k in PARAMETERS else law_key_check(k)
        key = f"{sweep_name}.{k}"
        if not isinstance(values, list) or not values:
            raise StudyError(
                f"{path}: {key} = {show(values)}: allowed is a non-empty list of values, each "
                f"{getattr(check, 'allowed', 'valid')}"
            )
        for v in values:
            msg = check(v)
            if msg is not None:
                finite = isinstance(v, float) and not math.isfinite(v)
                raise StudyError(
                    f"{path}: {key} = {show(values)}: element {show(v)}"
                    f"{' is not finite' if finite else ''}; allowed is a list of values, each {msg}"
                )
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
        if numeric and len(values) > 1:
            d = [b - a for a, b in zip(values, values[1:], strict=False)]
            if not (all(x > 0 for x in d) or all(x < 0 for x in d)):
                raise StudyError(
                    f"{path}: {key} = {show(values)}: allowed is a strictly monotone list "
                    "(increasing or decreasing, no repeats)"
                )
        elif len({repr(v) for v in values}) < len(values):
            raise StudyError(f"{path}: {key} = {show(values)}: allowed is a list without repeated values")
        axes[k] = list(values)
    return axes


def _read_vehicle_file(
    path: str, scenario: dict[str, Any], axes: dict[str, list[Any]], sweep_name: str
) -> tuple[dict[str, Any], tuple[tuple[str, str], ...]]:
    """The scenario with ``scenario.vehicle.file`` read into its ``vehicle.*`` and ``stderr.*``
    values (:func:`~.vehicle_file.with_vehicle_file`; never swept), and the file as written
    (``Study.inputs``; none: ``()``)."""
    if VEHICLE_FILE in axes:
        raise StudyError(
            f"{path}: {sweep_name}.{VEHICLE_FILE} = {show(axes[VEHICLE_FILE])}: allowed is {VEHICLE_FILE} in "
            "[scenario] only (one calibrated vehicle per study; sweep vehicle.* values instead)"
        )
    if VEHICLE_FILE not in scenario:
        return scenario, ()
    value = scenario.pop(VEHICLE_FILE)
    return with_vehicle_file(path, value, scenario, axes), ((VEHICLE_FILE, value),)


def _check_levels(path: str, scenario: dict[str, Any], axes: dict[str, list[Any]], sweep_name: str) -> None:
    """``level`` (both levels at once) given, ``noise.level`` and ``disturbance.level`` are not."""
    level_at = "sweep" if "level" in axes else "scenario" if "level" in scenario else None
    for other in ("noise.level", "disturbance.level"):
        where_other = sweep_name if other in axes else "scenario" if other in scenario else None
        if level_at and where_other:
            value = axes[other] if other in axes else scenario[other]
            raise StudyError(
                f"{path}: {where_other}.{other} = {show(value)}: would be overridden by "
                f"{level_at}.level (which sets noise.level and disturbance.level); allowed is "
                "either 'level' or the separate levels, not both"
            )


def _figures(
    data: dict[str, Any], path: str, settings: StudySettings, axes: dict[str, list[Any]], *, trace_dt_at: str
) -> FigureSettings:
    """The ``[figures]`` settings: band figures only with error traces (``trace_dt_at``: the table
    whose ``trace_dt`` applies, for the message), ``x`` one of the swept names."""
    fv = {k: v[0] for k, v in FIGURE_KEYS.items()}
    for k, v in data.get("figures", {}).items():
        if k not in FIGURE_KEYS:
            raise unknown_key(path, "figures", k, v, list(FIGURE_KEYS))
        check_value(path, f"figures.{k}", v, FIGURE_KEYS[k][1])
        fv[k] = v
    figures = FigureSettings(**fv)
    if figures.bands and not settings.trace_dt:
        raise StudyError(
            f"{path}: figures.bands = {show(figures.bands)}: allowed is [] when {trace_dt_at}.trace_dt = "
            f"{settings.trace_dt!r} (the band figure needs the error traces: set study.trace_dt > 0)"
        )
    if figures.x is not None and figures.x not in axes:
        raise StudyError(f"{path}: figures.x = {figures.x!r}: allowed is one of the swept names {list(axes)}")
    return figures


def _check_cells(path: str, study: Study) -> None:
    """The figures' cell indices within the study's cells, then each cell (:func:`_check_cell`)."""
    cells = study.cells()
    n = len(cells)
    figures = study.figures
    for k in ("bands", "paths"):
        bad = [i for i in getattr(figures, k) if i >= n]
        if bad:
            raise StudyError(
                f"{path}: figures.{k} = {getattr(figures, k)!r}: allowed is a list of cell indices < {n} "
                f"(the study has {n} cell{'s' if n != 1 else ''})"
            )
    for i, cfg in enumerate(cells):
        _check_cell(path, study, i, cfg, study.settings)


def _check_paired(path: str, settings: StudySettings, axes: dict[str, list[Any]], sweep_name: str) -> None:
    """``study.paired``: distinct swept names, in grid mode."""
    names = list(settings.paired)
    shown = f"{path}: study.paired = {show(names)}"
    if names and settings.sweep_mode != "grid":
        raise StudyError(
            f"{shown}: allowed is [] with study.sweep_mode = {settings.sweep_mode!r} (pairing needs a grid: "
            "cells that differ only on the paired axes)"
        )
    for name in names:
        if name not in axes:
            close = difflib.get_close_matches(name, list(axes), n=1, cutoff=0.6)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise StudyError(
                f"{shown}: {show(name)} is not swept; {hint}allowed is a list of swept names "
                f"(the [{sweep_name}] axes {list(axes)})"
            )
    if len(set(names)) < len(names):
        raise StudyError(f"{shown}: allowed is a list without repeated names")


def _check_adaptive(path: str, settings: StudySettings, overrides: dict[str, Any]) -> None:
    """With ``study.target_ci`` > 0 the maximum ``study.vehicles`` holds at least one round."""
    if settings.target_ci > 0 and settings.vehicles < settings.round_vehicles:
        key = "study.vehicles" + (" (from --vehicles)" if overrides.get("vehicles") is not None else "")
        raise StudyError(
            f"{path}: {key} = {settings.vehicles!r}: allowed is at least study.round_vehicles = "
            f"{settings.round_vehicles!r} when study.target_ci = {settings.target_ci!r} > 0 (the adaptive "
            "sweep's most vehicles per cell; lower study.round_vehicles or raise the maximum)"
        )


def _values(study: Study, key: str) -> list[Any]:
    """Every value ``key`` takes in ``study``: its ``[scenario]`` value and its ``[sweep]`` values."""
    return ([study.scenario[key]] if key in study.scenario else []) + list(study.axes.get(key, []))


def input_files(study: Study) -> dict[str, Path]:
    """Every file the study reads (label -> file): the values of :data:`~.schema.FILE_KEYS` in its
    scenario and its sweep axes and those read at parse time (``vehicle.file``), each labelled by
    the path as written (relative to the study file), and the module files of its Python
    reference and plugin controllers (``module:attr``, found without running them)."""
    values = [v for _, v in study.inputs] + [v for k in FILE_KEYS for v in _values(study, k)]
    out = {str(v): input_path(study.path, v) for v in values}
    for v in _values(study, "reference.function") + [c for c in _values(study, "controller") if ":" in str(c)]:
        spec, _, where = str(v).partition("@")
        src = module_file(spec, Path(where).parent if where else Path(study.path).parent)
        if src is not None:
            out[str(v)] = src
    return out


def _check_cell(path: str, study: Study, i: int, cfg: CellConfig, settings: StudySettings) -> None:
    Ts = cfg.run.Ts
    cell = f" in {study.cell_label(i)}" if study.axes else ""
    for n in VEHICLE_FIELDS:
        spread = getattr(cfg.spread, n)
        if not spread < 1:  # only spread.from_stderr can give one (explicit spreads are < 1)
            raise StudyError(
                f"{path}: spread.from_stderr = {cfg.spread.from_stderr!r}{cell}: gives spread.{n} = "
                f"{spread:.4g} (from_stderr x stderr.{n} / vehicle.{n} = {cfg.spread.from_stderr!r} x "
                f"{getattr(cfg.stderr, n)!r} / {getattr(cfg.vehicle, n)!r}); allowed is a K that keeps every "
                f"spread below 1 (a drawn value could reach 0), or an explicit spread.{n}"
            )
    given = {k: "scenario" for k in study.scenario} | {k: "sweep" for k in study.axes}
    check_reference(path, cfg, cell, given)
    if not is_multiple(settings.duration, Ts):
        if "run.Ts" in study.axes or "run.Ts" in study.scenario:
            where = "sweep" if "run.Ts" in study.axes else "scenario"
            raise StudyError(
                f"{path}: {where}.run.Ts = {Ts!r}{cell}: allowed is a number that divides "
                f"study.duration = {settings.duration!r} into a whole number of samples"
            )
        raise StudyError(
            f"{path}: study.duration = {settings.duration!r}{cell}: allowed is a positive multiple of run.Ts = {Ts!r}"
        )
    if settings.trace_dt and not is_multiple(settings.trace_dt, Ts):
        raise StudyError(
            f"{path}: study.trace_dt = {settings.trace_dt!r}{cell}: allowed is 0 or a positive "
            f"multiple of run.Ts = {Ts!r}"
        )
    if cfg.disturbance.model == "piecewise" and not is_multiple(cfg.disturbance.hold, Ts):
        raise StudyError(
            f"{path}: disturbance.hold = {cfg.disturbance.hold!r}{cell}: allowed is a positive "
            f"multiple of run.Ts = {Ts!r}"
        )
    if cfg.disturbance.f_max < cfg.disturbance.f_min:
        raise StudyError(
            f"{path}: disturbance.f_max = {cfg.disturbance.f_max!r}{cell}: allowed is a number "
            f">= disturbance.f_min = {cfg.disturbance.f_min!r}"
        )


def load_study(path: str | Path, *, quick: bool = False, overrides: dict[str, Any] | None = None) -> Study:
    """Read and validate a study file (:func:`parse_study`: a problem is one :class:`StudyError` line).

    ```pycon
    >>> import hovercraft_jax, pathlib
    >>> radius = pathlib.Path(hovercraft_jax.__file__).parents[1] / "studies" / "radius.toml"
    >>> study = load_study(radius)
    >>> study.settings.vehicles, list(study.axes), len(study.cells()), load_study(radius, quick=True).settings.vehicles
    (1000, ['reference.radius'], 11, 64)

    ```
    """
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


def _items(settings: Any) -> list[tuple[str, Any]]:
    return [(f.name, getattr(settings, f.name)) for f in dataclasses.fields(settings)]


def _portable(study: Study, key: str, value: Any) -> Any:
    """``value`` of ``key`` as a run folder's study.toml records it: a file-valued key's path
    absolute, a Python reference or a plugin controller with the study file it is found from
    (``module:attr@STUDY``),
    so the stored study reads the same files from any folder."""
    if key in FILE_KEYS and isinstance(value, str):
        return str(input_path(study.path, value))
    plugin = key == "controller" and isinstance(value, str) and ":" in value
    if (key == "reference.function" or plugin) and isinstance(value, str) and "@" not in value:
        return f"{value}@{Path(study.path).resolve()}"
    return value


def _written(key: str, value: Any) -> bool:
    """Whether ``to_toml`` writes ``[study]`` key ``key``: every key, but those of
    :data:`~.schema.WHEN_SET_KEYS` only when they differ from their default."""
    if key not in WHEN_SET_KEYS:
        return True
    return (list(value) if isinstance(value, tuple) else value) != STUDY_KEYS[key][0]


def to_toml(study: Study) -> str:
    """The resolved study (every setting explicit but the :data:`~.schema.WHEN_SET_KEYS` left at
    their defaults, quick overrides applied) as TOML."""
    lines = ["# resolved study written by hovercraft-mc sweep"]
    lines += [
        f"# {k} = {_toml_value(v)} was read into the vehicle.* and stderr.* values below" for k, v in study.inputs
    ]
    lines += ["[study]"]
    lines += [
        f"{k} = {_toml_value(list(v) if isinstance(v, tuple) else v)}"
        for k, v in _items(study.settings)
        if _written(k, v)
    ]
    lines += ["", "[scenario]"]
    lines += [f'"{k}" = {_toml_value(_portable(study, k, v))}' for k, v in sorted(study.scenario.items())]
    lines += ["", "[sweep]"]
    lines += [
        f'"{k}" = {_toml_value([_portable(study, k, x) for x in v] if isinstance(v, list) else v)}'
        for k, v in study.axes.items()
    ]
    lines += ["", "[figures]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in _items(study.figures) if v is not None]
    return "\n".join(lines) + "\n"
