"""The ``[tune]`` table of a study file (with an optional ``[tune.quick]`` sub-table): what
to tune, within which bounds, against which objective and constraint, with what budget.
Each option carries its default and validator (:func:`~hovercraft_jax.core.checks.param`)."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from functools import partial
from typing import Any

from ...core.checks import Choice, Interval, Predicate, field_check, param
from ...core.params import CONTROLLERS
from ...mc import GAIN_FIELDS
from ...study.parse import Study
from ...study.reading import check_value, key_text, layered_options, read_layer, show
from ...study.schema import StudyError

__all__ = [
    "OBJECTIVES",
    "BOUND_FACTOR",
    "TuneOptions",
    "TUNE_KEYS",
    "tune_option_error",
    "tune_options",
    "check_tune_study",
    "gain_bounds",
]

#: the summary.csv columns a search may minimise (each a statistic of one per-vehicle value)
OBJECTIVES = (
    "ultimate_p90",
    "ultimate_p50",
    "ultimate_p99",
    "ultimate_mean",
    "ultimate_max",
    "settling_p50",
    "settling_p90",
    "switch_rate",
)
#: default bounds of a tuned gain: [nominal / BOUND_FACTOR, nominal x BOUND_FACTOR]
BOUND_FACTOR = 4.0

_COUNT = Interval(0, low_open=False, integer=True)


def _gain_name(g: Any) -> bool:
    """A gain name: an identifier (a built-in law's are :data:`GAIN_FIELDS`, checked with the study;
    a plugin's own are checked once it is imported, :func:`~.problem.make_problem`)."""
    return isinstance(g, str) and g.isidentifier()


def _gain_list(v: Any) -> bool:
    return isinstance(v, list) and len(v) > 0 and len(set(v)) == len(v) and all(_gain_name(g) for g in v)


def _pair(v: Any) -> bool:
    return (
        isinstance(v, list)
        and len(v) == 2
        and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
        and 0 < v[0] < v[1]
    )


def _increasing_offsets(v: Any) -> bool:
    ok = isinstance(v, list) and len(v) > 0
    ok = ok and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0 for x in v)
    return ok and all(b > a for a, b in zip(v, v[1:], strict=False))


_GAINS_ALLOWED = "a non-empty list of distinct gains from " + ", ".join(map(repr, GAIN_FIELDS))
_GAINS_RULE = Predicate(_gain_list, _GAINS_ALLOWED + " (or a plugin controller's own gain names)")
#: the rule of one ``bounds.NAME`` entry
BOUND_RULE = Predicate(_pair, "a list [low, high] of two finite numbers with 0 < low < high")


@dataclass(frozen=True)
class TuneOptions:
    """The tuning options (the ``[tune]`` table; see studies/README.md).

    gains: the tuned ``gains.*`` names; bounds: ``(name, low, high)`` per gain with explicit
    bounds (the others: :data:`BOUND_FACTOR` about the study's nominal gain); objective: the
    summary.csv column minimised as its worst value over the study's cells; min_converged:
    the fraction of converged vehicles every cell must reach; budget: candidate gain sets
    of the search; population: candidates per generation (None: CMA-ES's default
    4 + 3 ln n); sigma0: initial step in units of each gain's log-range; search_seed: the
    optimiser's seed; vehicles: vehicles per cell and candidate in the search (None: the
    study's ``vehicles``); validation_vehicles: vehicles per cell of the fresh-draw validation;
    pareto_r0: start-disk radii [m] of ``--pareto``.
    """

    gains: tuple[str, ...] = param(
        GAIN_FIELDS, _GAINS_RULE, doc="the tuned gains.* names (left at this default with a plugin controller: its own)"
    )
    bounds: tuple[tuple[str, float, float], ...] = param((), BOUND_RULE, doc="per gain [low, high]")
    objective: str = param("ultimate_p90", Choice(OBJECTIVES), doc="summary.csv column, worst over cells")
    min_converged: float = param(0.99, Interval(0.0, 1.0, low_open=False), doc="converged fraction per cell")
    budget: int = param(60, Interval(1, low_open=False, integer=True), doc="candidate gain sets")
    population: int | None = param(None, Interval(2, low_open=False, integer=True), doc="candidates per generation")
    sigma0: float = param(0.25, Interval(0.0, 1.0), doc="initial CMA-ES step (fraction of the log-range)")
    search_seed: int = param(0, _COUNT, doc="seed of the optimiser")
    vehicles: int | None = param(None, Interval(1, low_open=False, integer=True), doc="search vehicles per cell")
    validation_vehicles: int = param(1000, Interval(1, low_open=False, integer=True), doc="vehicles per cell")
    pareto_r0: tuple[float, ...] = param(
        (0.25, 0.5, 1.0, 2.0, 3.0, 4.0),
        Predicate(_increasing_offsets, "a non-empty increasing list of numbers > 0"),
        doc="start-disk radii [m] of the Pareto front",
    )

    def as_dict(self) -> dict[str, Any]:
        """Key -> value in table order (JSON-ready; bounds as ``{name: [low, high]}``)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["bounds"] = {g: [lo, hi] for g, lo, hi in self.bounds}
        return d

    def toml(self) -> str:
        """The resolved ``[tune]`` table (the keys that are set)."""
        lines = ["", "[tune]"]
        for k, v in self.as_dict().items():
            if k == "bounds":
                lines += [f"bounds.{g} = {json.dumps(b)}" for g, b in v.items()]
            elif v is not None:
                lines.append(f"{k} = {json.dumps(list(v) if isinstance(v, tuple) else v)}")
        return "\n".join(lines) + "\n"


#: the keys of the [tune] table, in order
TUNE_KEYS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(TuneOptions))


def tune_option_error(name: str, value: Any) -> str | None:
    """What is allowed for option ``name`` unless ``value`` is (``None``: it is allowed);
    ``bounds`` is checked entry by entry (``bounds.NAME``)."""
    return field_check(TuneOptions, name)(value)


#: key -> validator of the [tune] table (``bounds`` is read entry by entry, :func:`_bounds`)
_CHECKS = {k: field_check(TuneOptions, k) for k in TUNE_KEYS}


def _bounds(path: str, key: str, table: Any) -> dict[str, tuple[float, float]]:
    """``gain -> (low, high)`` of a ``bounds`` table (``key``: its dotted name, e.g. ``tune.bounds``)."""
    if not isinstance(table, dict):
        raise StudyError(f"{path}: {key} = {show(table)}: allowed is a table of gain = [low, high]")
    out = {}
    for g, pair in table.items():
        if g not in GAIN_FIELDS:  # a plugin's own gains take the default bounds
            raise StudyError(
                f"{path}: {key}.{key_text(g)} = {show(pair)}: unknown gain; allowed is one of "
                + ", ".join(map(repr, GAIN_FIELDS))
            )
        check_value(path, f"{key}.{g}", pair, BOUND_RULE)
        out[g] = (float(pair[0]), float(pair[1]))
    return out


def _read_layer(path: str, name: str, layer: dict[str, Any], values: dict[str, Any]) -> None:
    """Validate one layer (``[tune]`` or ``[tune.quick]``) into ``values``; its bounds are
    added to those of the layers below."""
    read_layer(path, name, {k: v for k, v in layer.items() if k != "bounds"}, values, _CHECKS)
    if "bounds" in layer:
        values["bounds"] = {**values.get("bounds", {}), **_bounds(path, f"{name}.bounds", layer["bounds"])}


def _options(path: str, values: dict[str, Any], quick_layer: dict[str, Any]) -> TuneOptions:
    """The options of resolved ``values``, every bound on a tuned gain (``quick_layer``: the
    ``[tune.quick]`` table applied, ``{}`` for the options without it; it names the key refused)."""
    values = dict(values)
    bounds = values.pop("bounds", {})
    opts = TuneOptions(**values, bounds=tuple((g, lo, hi) for g, (lo, hi) in bounds.items()))
    gains_at = "tune.quick" if "gains" in quick_layer else "tune"
    plugin_names = any(g not in GAIN_FIELDS for g in opts.gains)  # checked with the study (check_tune_study)
    for g, lo, hi in opts.bounds:
        if g not in opts.gains and not plugin_names:
            bound_at = "tune.quick" if g in quick_layer.get("bounds", {}) else "tune"
            raise StudyError(
                f"{path}: {bound_at}.bounds.{g} = {[lo, hi]!r}: allowed is a bound on a tuned gain "
                f"({gains_at}.gains = {list(opts.gains)!r})"
            )
    return opts


def tune_options(path: str, table: Any, *, quick: bool = False) -> TuneOptions:
    """The options of a study file's ``[tune]`` table ``table`` (as parsed; ``{}`` where the file
    has none), with its ``quick`` sub-table applied with ``quick``.  Both layers and the options
    with and without the sub-table are validated either way; raises :class:`StudyError`
    (``FILE: tune.key = value: allowed is ...``, with a did-you-mean for an unknown key)."""
    read, build = partial(_read_layer, path), partial(_options, path)
    return layered_options(path, "tune", table, read=read, build=build, quick=quick)


def check_tune_study(path: str, study: Study, opts: TuneOptions) -> None:
    """Refuse a tuned gain that ``study`` sweeps (:class:`StudyError`): tuning sets it; and, with
    built-in laws only, a gain that is not one of :data:`GAIN_FIELDS`.  A plugin law (imported
    only when cells are built) must be the one controller of every cell; its gain names are
    checked when the tuning problem is made (``bounds`` are for :data:`GAIN_FIELDS` only: a plugin's
    gains take the default bounds about their nominal values)."""
    controllers = {cfg.controller for cfg in study.cells()}
    if controllers <= set(CONTROLLERS):
        if any(g not in GAIN_FIELDS for g in opts.gains):
            raise StudyError(f"{path}: tune.gains = {list(opts.gains)!r}: allowed is {_GAINS_ALLOWED}")
    elif opts.bounds:
        g, lo, hi = opts.bounds[0]
        raise StudyError(
            f"{path}: tune.bounds.{g} = {[lo, hi]!r}: allowed only for the gains.* of a built-in controller "
            "(a plugin's gains take the default bounds about their nominal values)"
        )
    if len(controllers) > 1 and not controllers <= set(CONTROLLERS):
        shown = sorted(c.partition("@")[0] for c in controllers)
        raise StudyError(
            f"{path}: controller = {shown!r}: tune with a plugin controller allowed only when every cell has that "
            "one controller (tune it in a study of its own)"
        )
    prefix = "gains." if controllers <= set(CONTROLLERS) else "controller_gains."
    swept = [g for g in opts.gains if f"gains.{g}" in study.axes or f"{prefix}{g}" in study.axes]
    if swept:
        raise StudyError(
            f"{path}: tune.gains = {list(opts.gains)!r}: {', '.join(repr('gains.' + g) for g in swept)} "
            "is a swept axis; allowed is gains that are not swept (remove them from tune.gains or [sweep])"
        )


def gain_bounds(opts: TuneOptions, nominal: dict[str, float]) -> dict[str, tuple[float, float]]:
    """``name -> (low, high)`` of every tuned gain: its ``bounds`` entry, or
    ``[nominal / BOUND_FACTOR, nominal x BOUND_FACTOR]`` about the study's nominal gain
    (``[1e-3, 0.2]`` for a hysteresis width whose nominal is 0)."""
    given = {g: (lo, hi) for g, lo, hi in opts.bounds}
    out = {}
    for g in opts.gains:
        if g in given:
            out[g] = given[g]
        elif nominal[g] > 0:
            out[g] = (nominal[g] / BOUND_FACTOR, nominal[g] * BOUND_FACTOR)
        else:
            out[g] = (1e-3, 0.2)
    return out
