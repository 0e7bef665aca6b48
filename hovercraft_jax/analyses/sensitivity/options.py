"""The ``[sensitivity]`` table of a study file (with an optional ``[sensitivity.quick]``
sub-table): the analysis options, each with its default and validator."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from functools import partial
from typing import Any

from ...core.checks import Interval, Predicate, field_check, param
from ...study.reading import layered_options, read_layer, show
from ...study.schema import StudyError
from .groups import GROUP_NAMES, known_group, resolve_groups

__all__ = [
    "OUTPUTS",
    "SensitivityOptions",
    "SENSITIVITY_KEYS",
    "sensitivity_option_error",
    "sensitivity_options",
    "check_sensitivity_study",
]

#: the outputs whose variance is apportioned: each vehicle's window-max ||e|| [m] (a diverged
#: vehicle at the cell's cap), the indicator that it exceeds the cell's bound, and converged
OUTPUTS = ("ultimate", "exceeds", "converged")


def _names(allowed: Any) -> Any:
    """A list of distinct names, each ``allowed(name)`` (at least one)."""
    return lambda v: (
        isinstance(v, (list, tuple)) and len(v) > 0 and all(allowed(x) for x in v) and len(set(v)) == len(v)
    )


def _power_of_two(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and 2 <= v <= 1 << 20 and v & (v - 1) == 0


_INPUTS = Predicate(
    lambda v: v is None or _names(known_group)(v),
    "a list of distinct input groups, each one of " + ", ".join(GROUP_NAMES) + " or several joined by '+'",
)
_OUTPUTS = Predicate(_names(lambda x: x in OUTPUTS), "a list of distinct outputs from " + ", ".join(OUTPUTS))
_SAMPLES = Predicate(_power_of_two, "a power of 2 from 2 to 2^20 (Sobol' designs need one)")


@dataclass(frozen=True)
class SensitivityOptions:
    """The analysis options (the ``[sensitivity]`` table; see studies/README.md)."""

    inputs: tuple[str, ...] | None = param(
        None, _INPUTS, doc="input groups (None: every input the study draws, one group each)"
    )
    outputs: tuple[str, ...] = param(OUTPUTS, _OUTPUTS, doc="outputs whose variance is apportioned")
    samples: int = param(1024, _SAMPLES, doc="rows N of A and of B (runs per cell: N (groups + 2))")
    resamples: int = param(999, Interval(1, low_open=False, integer=True), doc="bootstrap resamples")
    confidence: float = param(0.95, Interval(0.0, 1.0, high_open=True), doc="confidence of the intervals")
    exceed_quantile: float = param(
        0.9, Interval(0.0, 1.0, high_open=True), doc="the bound b of exceeds: this quantile of A's ultimate"
    )

    def as_dict(self) -> dict[str, Any]:
        """Key -> value in table order (JSON-ready)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def toml(self) -> str:
        """The resolved ``[sensitivity]`` table (the keys that are set)."""
        return "\n[sensitivity]\n" + "".join(
            f"{k} = {json.dumps(v)}\n" for k, v in self.as_dict().items() if v is not None
        )


#: the keys of the [sensitivity] table, in order
SENSITIVITY_KEYS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(SensitivityOptions))
_CHECKS = {k: field_check(SensitivityOptions, k) for k in SENSITIVITY_KEYS}


def sensitivity_option_error(name: str, value: Any) -> str | None:
    """What is allowed for option ``name`` unless ``value`` is (``None``: it is allowed)."""
    return _CHECKS[name](value)


def _options(path: str, values: dict[str, Any], quick_layer: dict[str, Any]) -> SensitivityOptions:
    del path, quick_layer  # every rule is one key's
    return SensitivityOptions(**values)


def sensitivity_options(path: str, table: Any, *, quick: bool = False) -> SensitivityOptions:
    """The options of a study file's ``[sensitivity]`` table ``table`` (as parsed; ``{}`` where
    the file has none: the defaults), with its ``quick`` sub-table applied with ``quick``.  Both
    layers are validated either way; raises :class:`StudyError` (``FILE: sensitivity.key =
    value: allowed is ...``, with a did-you-mean for an unknown key)."""
    read, build = partial(read_layer, path, checks=_CHECKS), partial(_options, path)
    return layered_options(path, "sensitivity", table, read=read, build=build, quick=quick)


def check_sensitivity_study(path: str, cells: Any, opts: SensitivityOptions) -> None:
    """Refuse ``inputs`` entries the study's ``cells`` (built :class:`~hovercraft_jax.mc.Cell` s)
    do not draw, or that repeat one another (one :class:`StudyError` line)."""
    try:
        resolve_groups(opts.inputs, cells)
    except ValueError as e:
        raise StudyError(f"{path}: sensitivity.inputs = {show(list(opts.inputs or ()))}: {e}") from None
