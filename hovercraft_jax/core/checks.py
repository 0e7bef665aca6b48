"""The one validator style of the project: :class:`Interval`, :class:`Choice` and
:class:`Vector`.

A validator is called on a plain Python value (a study-file entry) and returns
``None`` when the value is allowed, else the text of what is allowed
(``"a number > 0"``).  :meth:`Interval.check` applies the same rule to a concrete
number or array and raises ``ValueError`` naming the field; tracers pass unchecked,
so the parameter dataclasses can be rebuilt inside ``jit``/``vmap``.

The parameter dataclasses (:mod:`hovercraft_jax.core.params`,
:mod:`hovercraft_jax.core.reference`) attach a validator to each field with
:func:`param`; the study schema (:mod:`hovercraft_jax.study.schema`) reads defaults
and validators from those fields, so each rule and default has one home.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Interval", "Choice", "Vector", "Predicate", "param", "validate_fields", "is_concrete", "field_check"]


def is_concrete(value: Any) -> bool:
    """Whether ``value`` is a host number or array (not a tracer, not a bool)."""
    return isinstance(value, (int, float, np.ndarray, np.number)) and not isinstance(value, bool)


def _bound(x: float) -> str:
    return f"{int(x)}" if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


@dataclass(frozen=True)
class Interval:
    """Numbers in an interval (open or closed at each end); ``integer`` asks for an int."""

    low: float = -math.inf
    high: float = math.inf
    low_open: bool = True
    high_open: bool = False
    integer: bool = False

    @property
    def allowed(self) -> str:
        low, high, low_open, high_open = self.low, self.high, self.low_open, self.high_open
        kind = "an integer" if self.integer else "a number"
        if self.integer:  # integers: show closed bounds
            if math.isfinite(low) and low_open:
                low, low_open = math.floor(low) + 1, False
            if math.isfinite(high) and high_open:
                high, high_open = math.ceil(high) - 1, False
        has_lo, has_hi = math.isfinite(low), math.isfinite(high)
        if has_lo and has_hi:
            return f"{kind} in {'(' if low_open else '['}{_bound(low)}, {_bound(high)}{')' if high_open else ']'}"
        if has_lo:
            text = f"{kind} {'>' if low_open else '>='} {_bound(low)}"
        elif has_hi:
            text = f"{kind} {'<' if high_open else '<='} {_bound(high)}"
        else:
            return f"a finite {kind[2:].strip() if self.integer else 'number'}"
        return text if self.integer else "a finite " + text[2:]

    def _inside(self, arr: Any) -> bool:
        ok_low = arr > self.low if self.low_open else arr >= self.low
        ok_high = arr < self.high if self.high_open else arr <= self.high
        return bool(np.all(ok_low) and np.all(ok_high))

    def __call__(self, v: Any) -> str | None:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (self.integer and not isinstance(v, int)):
            return self.allowed
        if not math.isfinite(v) or not self._inside(v):
            return self.allowed
        return None

    def check(self, name: str, value: Any) -> None:
        """Raise ``ValueError`` naming ``name`` unless every element of ``value`` is finite
        and allowed; tracers and other non-concrete values pass unchecked."""
        if self.integer and (isinstance(value, (bool, float)) or not isinstance(value, (int, np.integer))):
            if not is_concrete(value) and not isinstance(value, (bool, float)):
                return
            raise ValueError(f"{name} = {value!r}: allowed is {self.allowed}")
        if not is_concrete(value):
            return
        arr = np.asarray(value, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} = {value!r}: must be finite; allowed is {self.allowed}")
        if not self._inside(arr) or (self.integer and not np.all(arr == np.round(arr))):
            raise ValueError(f"{name} = {value!r}: allowed is {self.allowed}")


@dataclass(frozen=True)
class Choice:
    """One of a fixed set of values."""

    options: tuple[Any, ...]

    @property
    def allowed(self) -> str:
        return "one of " + ", ".join(repr(o) for o in self.options)

    def __call__(self, v: Any) -> str | None:
        if isinstance(v, bool) and not any(isinstance(o, bool) for o in self.options):
            return self.allowed
        return None if v in self.options else self.allowed

    def check(self, name: str, value: Any) -> None:
        if isinstance(value, str):
            bad = value not in self.options
        elif is_concrete(value) and np.ndim(value) == 0:
            bad = float(np.asarray(value)) not in self.options
        else:  # a tracer, or an array of values (checked where it was built)
            return
        if bad:
            raise ValueError(f"{name} = {value!r}: allowed is {self.allowed}")


@dataclass(frozen=True)
class Vector:
    """A list of ``n`` numbers, each allowed by ``item``."""

    n: int
    item: Interval

    @property
    def allowed(self) -> str:
        return f"a list of {self.n} numbers, each {self.item.allowed}"

    def __call__(self, v: Any) -> str | None:
        if not isinstance(v, list) or len(v) != self.n or any(self.item(x) for x in v):
            return self.allowed
        return None

    def check(self, name: str, value: Any) -> None:
        if isinstance(value, (list, tuple)) and self(list(value)) is not None:
            raise ValueError(f"{name} = {value!r}: allowed is {self.allowed}")


@dataclass(frozen=True)
class Predicate:
    """A named rule for values no interval or choice describes (``allowed`` is its text)."""

    test: Any
    allowed: str

    def __call__(self, v: Any) -> str | None:
        try:
            ok = bool(self.test(v))
        except (TypeError, ValueError):
            ok = False
        return None if ok else self.allowed

    def check(self, name: str, value: Any) -> None:
        if self(value) is not None:
            raise ValueError(f"{name} = {value!r}: allowed is {self.allowed}")


def param(default: Any, check: Any, *, static: bool = False, doc: str = "") -> Any:
    """A dataclass field with its default and validator (and ``static`` for pytrees)."""
    meta: dict[str, Any] = {"check": check, "doc": doc}
    if static:
        meta["static"] = True
    return field(default=default, metadata=meta)


def field_check(cls: Any, name: str) -> Any:
    """The validator attached to field ``name`` of dataclass ``cls``."""
    return {f.name: f for f in dataclasses.fields(cls)}[name].metadata["check"]


def validate_fields(obj: Any, prefix: str) -> None:
    """Check every field of dataclass ``obj`` that carries a validator; errors name
    ``prefix.field``."""
    for f in dataclasses.fields(obj):
        check = f.metadata.get("check")
        if check is not None:
            check.check(f"{prefix}.{f.name}", getattr(obj, f.name))
