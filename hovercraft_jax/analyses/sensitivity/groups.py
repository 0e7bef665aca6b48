"""The input groups of a sensitivity analysis: which input columns of a vehicle
(:data:`~hovercraft_jax.mc.INPUT_COLUMNS`) each group is, and which groups a cell draws.

The one map from group names to input columns, read off :mod:`hovercraft_jax.mc.draws`
(``vehicle_from_uniforms`` and ``actuator_from_uniforms``): the vehicle uniforms are the
spreads of ``VEHICLE_FIELDS`` in order, then the F_rev/F_fwd ratio; the gain uniforms those of
``GAIN_FIELDS``; the fan uniforms the time constant, then the two fans' thrust errors; the
disturbance group is its 8 uniforms with the ``piecewise`` key data; ``start`` the 6 start
uniforms; ``noise`` the whole unit-noise sequence.  ``dummy`` is no column: nothing reads it, so
its indices are exactly 0 (a plumbing check).  A *family* name (``vehicle``, ``gains``, ``fan``)
is the drawn members of that family as one group, and names joined by ``+``
(``vehicle.m+vehicle.F_fwd+fan.gain``) are their inputs together as one group: inputs that act
together (thrust and mass set the acceleration margin) are measured as one.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ...mc import GAIN_FIELDS, INPUT_COLUMNS, NOISE_COLUMN, PIECE_COLUMN, VEHICLE_FIELDS, Cell, uniform_columns

__all__ = [
    "INPUT_GROUPS",
    "FAMILIES",
    "GROUP_NAMES",
    "DUMMY",
    "drawn_groups",
    "resolve_groups",
    "group_mask",
    "group_label",
    "group_members",
    "known_group",
]

DUMMY = "dummy"


def _groups() -> dict[str, tuple[int, ...]]:
    cols = uniform_columns()
    veh, gains, fans = cols["vehicle"], cols["gains"], cols["fans"]
    out = {f"vehicle.{n}": (veh[i],) for i, n in enumerate(VEHICLE_FIELDS)}
    out["vehicle.rev_ratio"] = (veh[len(VEHICLE_FIELDS)],)
    out.update({f"gains.{n}": (gains[i],) for i, n in enumerate(GAIN_FIELDS)})
    out["fan.tau"] = (fans[0],)
    out["fan.gain"] = (fans[1], fans[2])
    out["disturbance"] = (*cols["disturbance"], PIECE_COLUMN)
    out["start"] = tuple(cols["init"])
    out["noise"] = (NOISE_COLUMN,)
    out[DUMMY] = ()
    return out


#: group name -> its input columns (module docstring)
INPUT_GROUPS: dict[str, tuple[int, ...]] = _groups()
#: family name -> its member groups
FAMILIES: dict[str, tuple[str, ...]] = {
    f: tuple(g for g in INPUT_GROUPS if g.startswith(f + ".")) for f in ("vehicle", "gains", "fan")
}
#: every name an ``inputs`` entry may be
GROUP_NAMES: tuple[str, ...] = (*INPUT_GROUPS, *FAMILIES)


def group_members(name: str) -> tuple[str, ...]:
    """The groups of :data:`INPUT_GROUPS` an ``inputs`` entry is made of (a group, a family, or
    such names joined by ``+``)."""
    return tuple(m for part in name.split("+") for m in FAMILIES.get(part, (part,)))


def known_group(name: Any) -> bool:
    """Whether ``name`` is an ``inputs`` entry: a group or family name, or such names joined by ``+``."""
    return isinstance(name, str) and all(part in GROUP_NAMES for part in name.split("+"))


def drawn_groups(cell: Cell) -> tuple[str, ...]:
    """The groups (of :data:`INPUT_GROUPS`, in its order; never ``dummy``) that cell ``cell``
    draws, i.e. whose inputs change its closed loops: a vehicle parameter or gain with a non-zero
    spread about a non-zero nominal value (the thrust ratio: its spread), the fans' time constant
    (a non-zero nominal lag and spread) and thrust errors (a spread) when the cell has fans, the
    disturbance when its level is not 0 (and its model not ``none``), the start when any of its
    spreads is not 0, the noise when any amplitude is not 0."""
    d = cell.draws
    plant = cell.vehicle if cell.plant is None else cell.plant
    drawn = {
        f"vehicle.{n}"
        for n, s in zip(VEHICLE_FIELDS, np.asarray(d.vehicle, float), strict=True)
        if s != 0 and float(getattr(plant, n)) != 0
    }
    drawn |= {
        f"gains.{n}"
        for n, s in zip(GAIN_FIELDS, np.asarray(d.gains, float), strict=True)
        if s != 0 and float(getattr(cell.gains, n)) != 0
    }
    if float(d.rev_ratio) != 0:
        drawn.add("vehicle.rev_ratio")
    if cell.actuator is not None:
        if float(d.fan_tau) != 0 and float(cell.actuator.tau) != 0:
            drawn.add("fan.tau")
        if float(d.fan_gain) != 0:
            drawn.add("fan.gain")
    if d.dist_model != "none" and np.any(np.asarray(d.dist_level, float) != 0):
        drawn.add("disturbance")
    if any(float(x) != 0 for x in (d.init_offset, d.init_heading, d.init_velocity)):
        drawn.add("start")
    if np.any(np.asarray(d.noise, float) != 0):
        drawn.add("noise")
    return tuple(g for g in INPUT_GROUPS if g in drawn)


def resolve_groups(inputs: Sequence[str] | None, cells: Sequence[Cell]) -> tuple[str, ...]:
    """The groups of an analysis over ``cells``: ``inputs`` as given (each a group or a family
    name), or (``None``) every group some cell draws.  Raises ``ValueError`` (one line, naming
    the entry) for an entry no cell draws or one that repeats another's inputs."""
    drawn = {g for c in cells for g in drawn_groups(c)}
    if inputs is None:
        return tuple(g for g in INPUT_GROUPS if g in drawn)
    seen: dict[str, str] = {}
    for name in inputs:
        members = group_members(name)
        if name != DUMMY and not drawn.intersection(members):
            allowed = ", ".join(g for g in GROUP_NAMES if drawn.intersection(FAMILIES.get(g, (g,))))
            raise ValueError(f"{name!r} is not drawn by the study (no spread, level or amplitude); drawn: {allowed}")
        for m in members:
            if m in seen:
                raise ValueError(f"{name!r} repeats {m!r}, already in {seen[m]!r}")
            seen[m] = name
    return tuple(inputs)


def group_mask(name: str) -> np.ndarray:
    """(:data:`~hovercraft_jax.mc.INPUT_COLUMNS`,) bool: the input columns of group or family ``name``."""
    m = np.zeros(INPUT_COLUMNS, bool)
    for g in group_members(name):
        m[list(INPUT_GROUPS[g])] = True
    return m


#: a figure's words for each group and family
_LABELS = {
    "vehicle.m": "mass m",
    "vehicle.J": "inertia J",
    "vehicle.l": "fan arm l",
    "vehicle.b_lin": "linear drag b_lin",
    "vehicle.b_rot": "rotational drag b_rot",
    "vehicle.F_fwd": "forward thrust F_fwd",
    "vehicle.F_rev": "reverse thrust F_rev",
    "vehicle.rev_ratio": "thrust ratio F_rev/F_fwd",
    "fan.tau": "fan time constant tau",
    "fan.gain": "fan thrust errors",
    "disturbance": "disturbance realisation",
    "start": "start state",
    "noise": "measurement noise (whole sequence)",
    DUMMY: "dummy (read by nothing)",
    "vehicle": "vehicle parameters (all)",
    "gains": "gains (all)",
    "fan": "fans (tau and thrust errors)",
}


def group_label(name: str) -> str:
    """A figure's label of an ``inputs`` entry (a gain: ``gain k``; a ``+`` union: its parts')."""
    if "+" in name:
        return " + ".join(group_label(part) for part in name.split("+"))
    return _LABELS.get(name) or ("gain " + name.split(".", 1)[1] if name.startswith("gains.") else name)
