"""studies/README.md documents the one schema: every key of ``study.schema`` (and no other)
appears in the first column of its section's table, and the defaults it states are the
schema's."""

import math
import re
import tomllib
from pathlib import Path

import pytest

from hovercraft_jax.study import parse_study
from hovercraft_jax.study.schema import FIGURE_KEYS, PARAMETERS, STUDY_KEYS

PAGE = Path(__file__).resolve().parents[2] / "studies" / "README.md"


def _sections(text: str) -> dict[str, list[list[str]]]:
    """Heading (``## [study]`` -> ``[study]``) -> the table rows of that section (cells stripped)."""
    out: dict[str, list[list[str]]] = {}
    current = None
    for line in text.splitlines():
        if line.startswith("## "):
            m = re.match(r"## `(\[[a-z]+\])`", line)
            current = m.group(1) if m else line[3:].strip()
            out[current] = []
        elif current is not None and line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if not set(cells[0]) <= set("-: "):  # not the separator row
                out[current].append(cells)
    return {k: rows[1:] for k, rows in out.items()}  # drop the header row


def _keys(first_cell: str) -> list[str]:
    """The keys a row names: every backticked name; ``.J`` after ``vehicle.m`` is ``vehicle.J``."""
    keys: list[str] = []
    prefix = ""
    for token in re.findall(r"`([^`]+)`", first_cell):
        if token.startswith("."):
            keys.append(prefix + token[1:])
        else:
            keys.append(token)
            prefix = token.rpartition(".")[0] + "." if "." in token else ""
    return keys


SECTIONS = _sections(PAGE.read_text(encoding="utf-8"))


def _documented(section: str) -> dict[str, str]:
    """key -> its default cell text ('' when the row names several keys with one default)."""
    out: dict[str, str] = {}
    for row in SECTIONS[section]:
        keys = _keys(row[0])
        defaults = [d.strip() for d in row[1].split(",")] if len(row) > 2 else []
        for j, k in enumerate(keys):
            out[k] = defaults[j] if len(defaults) == len(keys) else ""
    return out


@pytest.mark.parametrize(
    ("section", "schema"),
    [("[study]", STUDY_KEYS), ("[scenario]", PARAMETERS), ("[figures]", FIGURE_KEYS)],
    ids=["study", "scenario", "figures"],
)
def test_every_schema_key_is_documented_and_no_other(section, schema):
    documented = _documented(section)
    assert sorted(set(schema) - set(documented)) == [], f"undocumented in {PAGE.name} {section}"
    assert sorted(set(documented) - set(schema)) == [], f"documented in {section} but not in the schema"


def test_the_quick_table_is_documented_and_accepts_what_the_page_says():
    keys = set(_documented("[quick]"))
    assert keys == {"[study]", "sweep"}  # "any [study] key" and the sweep table
    doc = {"study": {"vehicles": 4, "duration": 0.8, "transient": 0.4}, "sweep": {"level": [0.0, 0.1]}}
    quick = {k: v[0] for k, v in STUDY_KEYS.items() if v[0] is not None} | {"sweep": {"level": [0.1]}}
    quick.update(duration=0.8, transient=0.4)
    study = parse_study(doc | {"quick": quick}, "q.toml", quick=True)
    assert study.axes == {"level": [0.1]}


def _value(text: str):
    try:
        return tomllib.loads(f"v = {text.strip('`')}")["v"]
    except tomllib.TOMLDecodeError:
        return None  # prose (e.g. "π/2", "[1]*6", "—")


@pytest.mark.parametrize(
    ("section", "schema"),
    [("[study]", STUDY_KEYS), ("[scenario]", PARAMETERS)],
    ids=["study", "scenario"],
)
def test_stated_defaults_are_the_schemas(section, schema):
    wrong = []
    for key, text in _documented(section).items():
        stated = _value(text) if text else None
        if stated is None:
            continue
        default = schema[key][0]
        same = (
            math.isclose(stated, default, rel_tol=1e-12)
            if isinstance(stated, (int, float)) and isinstance(default, (int, float))
            else stated == default
        )
        if not same:
            wrong.append(f"{key}: page says {text}, schema {default!r}")
    assert not wrong
