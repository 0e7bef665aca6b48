"""The calibrated vehicle file a study reads with ``vehicle.file`` (``hovercraft-mc
calibrate``'s ``vehicle.toml``): its tables checked by the validators of the study keys they
set, and merged under a study's scenario."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..mc.cell import VEHICLE_FIELDS
from .reading import check_value, input_path, key_text, read_toml, show, unknown_key
from .schema import FROM_VEHICLE_FILE, PARAMETERS, VEHICLE_FILE, StudyError

__all__ = ["VehicleFile", "read_vehicle_file", "from_vehicle_file", "with_vehicle_file"]

#: the tables of a calibrated vehicle file: name -> the study keys its entries set
_FILE_TABLES = {"actuator": ("actuator", ("tau", "delay")), "noise": ("noise", ("level", "weights"))}
#: tables a vehicle file may hold that no study key reads (the calibration's own record)
_FILE_NOTES = ("calibration",)


@dataclass(frozen=True)
class VehicleFile:
    """A calibrated vehicle file (``hovercraft-mc calibrate``'s ``vehicle.toml``), checked.

    ``values``: dotted study values it sets by default (``vehicle.*``, ``stderr.*``,
    ``actuator.*``); ``noise``: its ``[noise]`` values (``noise.level``, ``noise.weights``: the
    camera noise as a uniform half-width), taken by ``noise.level = "file"``; ``disturbances``:
    stem -> ``[dx, dy, dtheta]`` of its ``[disturbance.<stem>]`` tables, taken by
    ``disturbance.vector = "file:<stem>"``."""

    values: dict[str, Any]
    noise: dict[str, Any]
    disturbances: dict[str, list[float]]


def read_vehicle_file(path: str | Path) -> VehicleFile:
    """Read and check a calibrated vehicle file: its ``[vehicle]`` table as ``vehicle.*``, its
    ``[vehicle.stderr]`` as ``stderr.*``, ``[actuator]`` as ``actuator.*``, ``[noise]`` and
    ``[disturbance.<stem>]`` (see :class:`VehicleFile`), each entry by the validator of its study
    key (errors name the file and the key)."""
    path = str(path)
    data = read_toml(path)
    table = data.get("vehicle")
    if not isinstance(table, dict):
        raise StudyError(f"{path}: vehicle = {show(table)}: allowed is a [vehicle] table (a calibrate output)")
    for k, v in data.items():
        if k not in ("vehicle", "disturbance", *_FILE_TABLES, *_FILE_NOTES):
            raise unknown_key(path, "", k, v, ["vehicle", "disturbance", *_FILE_TABLES, *_FILE_NOTES])
        if not isinstance(v, dict):
            raise StudyError(f"{path}: {k} = {show(v)}: allowed is a table ([{k}])")
    out = _vehicle_table(path, table)
    tables = {}
    for name, (section, keys) in _FILE_TABLES.items():
        tables[name] = {}
        for k, v in data.get(name, {}).items():
            if k not in keys:
                raise unknown_key(path, name, k, v, list(keys))
            check_value(path, f"{name}.{k}", v, PARAMETERS[f"{section}.{k}"][1])
            tables[name][f"{section}.{k}"] = v
    dist = {}
    for stem, d in data.get("disturbance", {}).items():
        vec = [d.get(c) for c in ("dx", "dy", "dtheta")] if isinstance(d, dict) else d
        if not isinstance(d, dict) or set(d) != {"dx", "dy", "dtheta"} or PARAMETERS["disturbance.vector"][1](vec):
            raise StudyError(
                f"{path}: disturbance.{key_text(stem)} = {show(d)}: allowed is a table of finite dx, dy, dtheta"
            )
        dist[stem] = [float(x) for x in vec]
    return VehicleFile(values={**out, **tables["actuator"]}, noise=tables["noise"], disturbances=dist)


def _vehicle_table(path: str, table: dict[str, Any]) -> dict[str, Any]:
    """The ``vehicle.*`` and ``stderr.*`` values of a vehicle file's ``[vehicle]`` table."""
    out: dict[str, Any] = {}
    stderr = table.get("stderr", {})
    if not isinstance(stderr, dict):
        raise StudyError(f"{path}: vehicle.stderr = {show(stderr)}: allowed is a table ([vehicle.stderr])")
    for k, v in table.items():
        if k == "stderr":
            continue
        if k not in VEHICLE_FIELDS:
            raise unknown_key(path, "vehicle", k, v, [*VEHICLE_FIELDS, "stderr"])
        check_value(path, f"vehicle.{k}", v, PARAMETERS[f"vehicle.{k}"][1])
        out[f"vehicle.{k}"] = v
    for k, v in stderr.items():
        if k not in VEHICLE_FIELDS:
            raise unknown_key(path, "vehicle.stderr", k, v, list(VEHICLE_FIELDS))
        check_value(path, f"vehicle.stderr.{k}", v, PARAMETERS[f"stderr.{k}"][1])
        if k not in table:
            raise StudyError(
                f"{path}: vehicle.stderr.{k} = {show(v)}: allowed is a standard error of a value the "
                f"[vehicle] table sets (it has no vehicle.{k})"
            )
        out[f"stderr.{k}"] = v
    return out


def from_vehicle_file(key: str, value: Any) -> bool:
    """Whether the scenario value ``value`` of ``key`` names a table of the vehicle file
    (:data:`~.schema.FROM_VEHICLE_FILE`) rather than being a value."""
    marker = FROM_VEHICLE_FILE.get(key)
    if marker is None or not isinstance(value, str):
        return False
    return value == marker if not marker.endswith(":") else value.startswith(marker) and len(value) > len(marker)


def with_vehicle_file(path: str, value: str, scenario: dict[str, Any], axes: dict[str, Any]) -> dict[str, Any]:
    """``scenario`` with the values of ``vehicle.file = value`` under it: a ``vehicle.NAME`` the study
    sets ([scenario] or [sweep]) overrides the file's value and drops its standard error; an
    explicit ``stderr.NAME`` or ``actuator.NAME`` overrides the file's; ``noise.level = "file"`` and
    ``disturbance.vector = "file:<stem>"`` are replaced by the file's tables."""
    try:
        vf = read_vehicle_file(input_path(path, value))
    except StudyError as exc:
        raise StudyError(f"{path}: {VEHICLE_FILE} = {value!r}: {exc}") from None
    explicit = {*scenario, *axes}
    named = {k.split(".", 1)[1] for k in explicit if k.startswith("vehicle.")}
    kept = {
        k: v
        for k, v in vf.values.items()
        if k not in explicit and not (k.split(".")[0] in ("vehicle", "stderr") and k.split(".", 1)[1] in named)
    }
    out = {**kept, **scenario}
    for key, v in scenario.items():
        if not from_vehicle_file(key, v):
            continue
        where = f"{path}: scenario.{key} = {v!r}"
        if key == "noise.level":
            if "noise.level" not in vf.noise:
                raise StudyError(f"{where}: allowed only with a {VEHICLE_FILE} that has a [noise] table ({value})")
            out.update({k: x for k, x in vf.noise.items() if k == "noise.level" or k not in explicit})
        else:
            stem = v.split(":", 1)[1]
            if stem not in vf.disturbances:
                known = ", ".join(f"'file:{s}'" for s in vf.disturbances) or "none: it has no [disturbance.*] table"
                raise StudyError(f"{where}: {value} has no [disturbance.{stem}]; allowed is {known}")
            out[key] = vf.disturbances[stem]
    return out
