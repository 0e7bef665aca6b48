"""Property: whatever a study document holds, ``parse_study`` either returns a study or raises
``StudyError`` with one line; it never raises anything else and never imports, evaluates or
runs anything named in the document.

Documents are a valid skeleton (every table, a sweep, figures and a ``[quick]`` table)
with random mutations: values of every TOML type (including NaN, inf, dates, unicode
strings, nested tables and lists), known and unknown keys (unicode, dotted, control
characters), deleted keys and whole tables replaced.  No JAX work: ``parse_study`` is
pure Python and NumPy.
"""

from __future__ import annotations

import builtins
import copy
import datetime as dt
import importlib
import sys
from typing import Any
from unittest import mock

import hypothesis.strategies as st
import pytest
from hypothesis import example, given

from hovercraft_jax.study import Study, StudyError, parse_study
from hovercraft_jax.study.schema import FIGURE_KEYS, PARAMETERS, STUDY_KEYS, TOP_KEYS

#: a hypothesis suite: in the whole run (CI), not the edit loop (`-m "not slow"`)
pytestmark = pytest.mark.slow

SKELETON: dict[str, Any] = {
    "study": {"name": "h", "vehicles": 4, "duration": 0.8, "transient": 0.4, "trace_dt": 0.04},
    "scenario": {"reference": {"kind": "circle", "speed": 0.5}, "noise": {"level": 0.01}},
    "sweep": {"reference.radius": [1.0, 2.0]},
    "figures": {"x": "reference.radius", "bands": [0], "paths": [1]},
    "quick": {"vehicles": 2, "sweep": {"reference.radius": [1.0, 3.0]}},
}
KNOWN = sorted({*PARAMETERS, *STUDY_KEYS, *FIGURE_KEYS, *TOP_KEYS, "reference", "__import__", "os.system"})

keys = st.one_of(st.sampled_from(KNOWN), st.text(min_size=0, max_size=12))
scalars = st.one_of(
    st.booleans(),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, 1, -1, 0.04, 1e-300, 1e300, 2**31, 0.0, -0.0]),
    st.text(max_size=16),
    st.sampled_from(["__import__('os').system('false')", "os:system", "hovercraft_jax.cli", "lissajous", "fd"]),
    st.dates(),
    st.datetimes(),
    st.times(),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(keys, inner, max_size=3)),
    max_leaves=8,
)
tables = st.sampled_from([*TOP_KEYS, "worstcase", "Study"])


@st.composite
def mutation(draw: Any) -> tuple[str, ...]:
    return draw(st.sampled_from(["set", "delete", "replace_table", "nest"])), draw(tables), draw(keys)


@st.composite
def documents(draw: Any) -> dict[str, Any]:
    doc = copy.deepcopy(SKELETON)
    for op, table, key in draw(st.lists(mutation(), min_size=1, max_size=4)):
        if op == "replace_table":
            doc[table] = draw(values)
            continue
        target = doc.setdefault(table, {})
        if not isinstance(target, dict):
            continue
        if op == "delete":
            target.pop(key, None)
        elif op == "nest":
            target[key] = {draw(keys): draw(values)}
        else:
            target[key] = draw(values)
    return doc


def _refuse(*args: Any, **kwargs: Any) -> Any:
    raise AssertionError(f"parse_study imported or evaluated something: {args[:1]!r}")


_IMPORT = builtins.__import__


def _loaded_only(name: str, globals: Any = None, locals: Any = None, fromlist: Any = (), level: int = 0) -> Any:
    """``__import__`` for modules already loaded (NumPy re-imports its own inside functions);
    loading any new module, i.e. running its code, fails the test."""
    base = name
    if level:
        package = (globals or {}).get("__package__") or ""
        parts = package.split(".")
        base = ".".join(parts[: len(parts) - (level - 1)] + ([name] if name else []))
    wanted = [base] + [f"{base}.{f}" for f in fromlist or () if f != "*"]
    if base not in sys.modules or any(
        w not in sys.modules and not hasattr(sys.modules[base], w.rpartition(".")[2]) for w in wanted[1:]
    ):
        _refuse(name)
    return _IMPORT(name, globals, locals, fromlist, level)


def _with(table: str, key: str, value: Any) -> dict[str, Any]:
    doc = copy.deepcopy(SKELETON)
    doc[table][key] = value
    return doc


@given(doc=documents(), quick=st.booleans())
@example(doc=_with("study", "vehicles\nx", 1), quick=False)  # a key with a newline: still one line
@example(doc=_with("study", "duration", dt.date(2013, 1, 1)), quick=False)  # a TOML date
@example(doc=_with("scenario", "run", {"Ts": 1e-300}) | {"study": {"duration": 1e300}}, quick=False)  # ratio inf
def test_parse_study_raises_only_study_error_and_runs_nothing(doc, quick):
    with (
        mock.patch.object(builtins, "__import__", _loaded_only),
        mock.patch.object(importlib, "import_module", _refuse),
        mock.patch.object(builtins, "eval", _refuse),
        mock.patch.object(builtins, "exec", _refuse),
    ):
        try:
            result = parse_study(doc, "doc.toml", quick=quick)
        except StudyError as exc:
            text = str(exc)
            assert text.startswith("doc.toml: ") and "\n" not in text and "\r" not in text, text
            return
    assert isinstance(result, Study)


def test_the_skeleton_is_valid():
    assert parse_study(copy.deepcopy(SKELETON), "doc.toml").settings.vehicles == 4
    assert parse_study(copy.deepcopy(SKELETON), "doc.toml", quick=True).axes == {"reference.radius": [1.0, 3.0]}
