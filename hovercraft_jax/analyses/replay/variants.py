"""The assumptions a log cannot tell apart, and which of them it contradicts.

A study cell fixes three things a flight log does not show: how the controller estimated its
velocities (``run.velocity``: ``"state"`` or ``"fd"``), whether the fans lag their commands
(``actuator.tau``: 0, *off*, or the cell's value, *fitted*), and the disturbance (*zero*:
``disturbance.level = 0`` and no pinned ``disturbance.vector``; *fitted*: the cell's).  A replay
judges the log under every distinct combination (:func:`variants_of`, at most 8; a level that
coincides with the other, e.g. lag *fitted* of a cell with ``tau = 0``, is run once) and
:func:`explain` names the levels under which no variant is typical: the assumptions the log
contradicts.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Sequence
from dataclasses import dataclass

from ...study.schema import CellConfig

__all__ = [
    "AXES",
    "AXIS_NAMES",
    "VELOCITIES",
    "ModelVariant",
    "own_variant",
    "variants_of",
    "variant_config",
    "explain",
]

#: the velocity estimates a replay runs (``run.velocity``)
VELOCITIES = ("state", "fd")
#: the three assumption axes, in table order, with their two levels each
AXES = (("velocity", VELOCITIES), ("lag", ("off", "fitted")), ("disturbance", ("zero", "fitted")))
#: the axes' names (what ``--vary`` takes)
AXIS_NAMES = tuple(name for name, _ in AXES)


@dataclass(frozen=True)
class ModelVariant:
    """One set of assumptions: ``velocity`` (``run.velocity``), ``lag`` (``"off"``: tau = 0,
    ``"fitted"``: the cell's ``tau`` [s]), ``disturbance`` (``"zero"`` or ``"fitted"``, the
    cell's), and ``own``: these are the study cell's own settings."""

    velocity: str
    lag: str
    disturbance: str
    tau: float
    own: bool

    @property
    def label(self) -> str:
        """``fd / lag off / disturbance fitted``."""
        return f"{self.velocity} / lag {self.lag} / disturbance {self.disturbance}"


def _has_disturbance(cfg: CellConfig) -> bool:
    """Whether the cell disturbs its vehicles: a positive level on a positive weight, or a
    nonzero pinned ``disturbance.vector``."""
    d = cfg.disturbance
    drawn = float(d.level) > 0 and any(float(w) > 0 for w in d.weights)
    return drawn or (d.vector is not None and any(float(x) != 0 for x in d.vector))


def own_variant(cfg: CellConfig) -> ModelVariant:
    """The cell's own assumptions as a :class:`Variant`."""
    tau = float(cfg.actuator.tau)
    return ModelVariant(
        velocity=str(cfg.run.velocity),
        lag="fitted" if tau > 0 else "off",
        disturbance="fitted" if _has_disturbance(cfg) else "zero",
        tau=tau,
        own=True,
    )


def variants_of(cfg: CellConfig, vary: Sequence[str] = AXIS_NAMES) -> tuple[tuple[ModelVariant, ...], tuple[str, ...]]:
    """The distinct variants of cell ``cfg`` (the cross product of the :data:`AXES` named in
    ``vary``, in table order; an axis not named keeps the cell's level; the cell's own variant
    marked ``own``) and one note per varied axis whose two levels coincide in this cell (that
    axis is run at one level).  An unknown name in ``vary`` raises :class:`ValueError`."""
    unknown = [a for a in vary if a not in AXIS_NAMES]
    if unknown:
        raise ValueError(f"--vary = {','.join(vary)}: allowed is a comma-separated subset of {', '.join(AXIS_NAMES)}")
    own = own_variant(cfg)
    notes = []
    velocities = VELOCITIES if "velocity" in vary else (own.velocity,)
    lags: tuple[str, ...] = ("off", "fitted") if "lag" in vary else (own.lag,)
    if own.lag == "off" and "lag" in vary:
        lags = ("off",)
        notes.append("fan lag: the cell's actuator.tau is 0, so 'fitted' is 'off' (run once)")
    dists: tuple[str, ...] = ("zero", "fitted") if "disturbance" in vary else (own.disturbance,)
    if own.disturbance == "zero" and "disturbance" in vary:
        dists = ("zero",)
        notes.append("disturbance: the cell has none (level 0, no vector), so 'fitted' is 'zero' (run once)")
    out = []
    for velocity, lag, dist in itertools.product(velocities, lags, dists):
        is_own = (velocity, lag, dist) == (own.velocity, own.lag, own.disturbance)
        tau = own.tau if lag == "fitted" else 0.0
        out.append(ModelVariant(velocity=velocity, lag=lag, disturbance=dist, tau=tau, own=is_own))
    return tuple(out), tuple(notes)


def variant_config(cfg: CellConfig, variant: ModelVariant) -> CellConfig:
    """Cell ``cfg`` under ``variant``: its ``run.velocity``, ``actuator.tau`` (0 when the lag is
    off; delay, fan gains and their spreads stay the cell's) and, for a zero disturbance,
    ``disturbance.level = 0`` and no pinned vector.  The cell's own variant is ``cfg`` itself."""
    if variant.own:
        return cfg
    run = dataclasses.replace(cfg.run, velocity=variant.velocity)
    actuator = dataclasses.replace(cfg.actuator, tau=variant.tau if variant.lag == "fitted" else 0.0)
    dist = cfg.disturbance
    if variant.disturbance == "zero":
        dist = dataclasses.replace(dist, level=0.0, vector=None)
    return dataclasses.replace(cfg, run=run, actuator=actuator, disturbance=dist)


def _level_text(axis: str, level: str, tau: float) -> tuple[str, str]:
    """What a level assumes, in words: as "typical with ..." and as "it contradicts ..."."""
    return {
        ("velocity", "state"): ("state velocities", "velocities read from the state (run.velocity = 'state')"),
        ("velocity", "fd"): ("finite-difference velocities", "finite-difference velocities (run.velocity = 'fd')"),
        ("lag", "off"): ("fan lag off", "ideal fans"),
        ("lag", "fitted"): (f"fan lag on (tau = {tau:g} s)", f"a fan lag of {tau:g} s"),
        ("disturbance", "zero"): ("no disturbance", "a craft without disturbance"),
        ("disturbance", "fitted"): ("the study's disturbance", "the study's disturbance"),
    }[axis, level]


def explain(variants: Sequence[ModelVariant], typical: Sequence[bool]) -> str:
    """One sentence: under which variants the log is ``typical`` (one flag per variant) and, per
    axis run at two levels, the level it contradicts when only the other has a typical variant
    ("the log is typical with fan lag on and NOT typical without it: it contradicts ideal fans")."""
    k = len(variants)
    yes = [v for v, t in zip(variants, typical, strict=True) if t]
    if len(yes) == k:
        return f"the log is typical under all {k} variants: it does not tell these assumptions apart"
    if not yes:
        return (
            f"the log is NOT typical under any of the {k} variants: it contradicts something they do not vary "
            "(the vehicle, the gains, the noise, the reference or its timing)"
        )
    tau = max(v.tau for v in variants)
    parts = []
    for axis, levels in AXES:
        run = {getattr(v, axis) for v in variants}
        if len(run) < 2:
            continue
        fits = {getattr(v, axis) for v in yes}
        if len(fits) == 1:
            (good,) = fits
            (bad,) = [lv for lv in levels if lv != good]
            (with_good, _), (with_bad, contradicted) = _level_text(axis, good, tau), _level_text(axis, bad, tau)
            parts.append(f"typical with {with_good} and NOT typical with {with_bad}: it contradicts {contradicted}")
    named = "; ".join(parts) if parts else "no single assumption explains it (it depends on the combination)"
    listed = ", ".join(v.label for v in yes)
    return f"the log is {named}. Typical under {len(yes)} of {k} variants: {listed}"
