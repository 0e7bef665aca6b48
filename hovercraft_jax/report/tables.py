"""A run's CSV tables and JSON facts as the report shows them: numbers to four significant
digits, each estimate beside its interval (``X`` with ``X_ci_low``/``X_ci_high``, or ``ci_low``/
``ci_high`` after ``value``/``p_hat``, shown as ``v [low, high]``), long tables cut with a note."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["Table", "MAX_ROWS", "number_text", "csv_table", "facts_table", "interval_columns"]

#: the most rows a table shows (the whole table stays in the run folder)
MAX_ROWS = 40
#: the most scalar facts shown of one JSON file
MAX_FACTS = 60
#: columns an unprefixed ``ci_low``/``ci_high`` pair belongs to (the first present)
_BARE_ESTIMATES = ("value", "p_hat", "estimate", "fraction", "first", "total")


@dataclass(frozen=True)
class Table:
    """A table of the report: ``title`` (the file it shows), ``header``, ``rows`` (text cells),
    ``note`` (what was left out, or empty) and ``intervals`` (whether a column shows intervals)."""

    title: str
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    note: str = ""
    intervals: bool = False


def number_text(text: str) -> str:
    """A cell as shown: a number to 4 significant digits (integers whole; ``nan`` as ``–``), other
    text as it is."""
    try:
        v = float(text)
    except (TypeError, ValueError):
        return str(text)
    if math.isnan(v):
        return "–"
    if math.isinf(v) or (v == int(v) and abs(v) < 1e15 and "." not in str(text) and "e" not in str(text).lower()):
        return str(text)
    return f"{v:.4g}"


def interval_columns(header: Sequence[str]) -> dict[str, tuple[str, str]]:
    """Estimate column -> (low, high) columns of ``header``: ``X_ci_low``/``X_ci_high`` (``X_low``/
    ``X_high`` too) beside ``X`` (``X_frac`` too), and a bare ``ci_low``/``ci_high`` beside the first of
    :data:`_BARE_ESTIMATES` present."""
    cols = set(header)
    pairs: dict[str, tuple[str, str]] = {}
    for c in header:
        stem = c.removesuffix("_frac")  # converged_frac's interval is converged_ci_low/high
        for lo, hi in (
            (f"{c}_ci_low", f"{c}_ci_high"),
            (f"{c}_low", f"{c}_high"),
            (f"{stem}_ci_low", f"{stem}_ci_high"),
        ):
            if lo in cols and hi in cols:
                pairs[c] = (lo, hi)
                break
    if "ci_low" in cols and "ci_high" in cols:
        bare = next((c for c in _BARE_ESTIMATES if c in cols and c not in pairs), None)
        if bare is not None:
            pairs[bare] = ("ci_low", "ci_high")
    return pairs


def csv_table(title: str, rows: Sequence[Mapping[str, str]], *, max_rows: int = MAX_ROWS) -> Table:
    """The report's table of CSV ``rows`` (column -> text, as :meth:`Run.table` reads them): each
    estimate with its interval in one cell, the interval columns then left out; at most
    ``max_rows`` rows (the note says how many there are)."""
    header = list(rows[0]) if rows else []
    pairs = interval_columns(header)
    used = {c for pair in pairs.values() for c in pair}
    shown = [c for c in header if c not in used]
    out = []
    for r in rows[:max_rows]:
        cells = []
        for c in shown:
            text = number_text(r.get(c, ""))
            if c in pairs:
                lo, hi = (number_text(r.get(k, "")) for k in pairs[c])
                text = f"{text} [{lo}, {hi}]"
            cells.append(text)
        out.append(tuple(cells))
    heads = tuple(f"{c} [interval]" if c in pairs else c for c in shown)
    note = f"first {max_rows} of {len(rows)} rows shown; the whole table is {title}" if len(rows) > max_rows else ""
    return Table(title=title, header=heads, rows=tuple(out), note=note, intervals=bool(pairs))


def _scalars(value: Any, prefix: str, depth: int) -> list[tuple[str, str]]:
    if isinstance(value, Mapping):
        if depth == 0:
            return []
        found: list[tuple[str, str]] = []
        for k, v in value.items():
            found += _scalars(v, f"{prefix}.{k}" if prefix else str(k), depth - 1)
        return found
    if isinstance(value, (list, tuple)):
        if len(value) <= 8 and all(isinstance(v, (int, float, str, bool)) or v is None for v in value):
            return [(prefix, ", ".join(number_text(str(v)) for v in value))]
        return []
    if isinstance(value, bool) or value is None:
        return [(prefix, str(value))]
    if isinstance(value, (int, float)):
        return [(prefix, number_text(repr(value)))]
    text = str(value)
    return [(prefix, text if len(text) <= 300 else text[:297] + "...")]


def facts_table(title: str, value: Any, *, depth: int = 3, max_facts: int = MAX_FACTS) -> Table | None:
    """The scalar entries of JSON ``value`` (to ``depth`` levels of nesting; short lists of
    scalars joined) as a two-column table; None where it holds none."""
    facts = _scalars(value, "", depth)
    if not facts:
        return None
    more = len(facts) > max_facts
    note = f"first {max_facts} of {len(facts)} entries shown; the whole file is {title}" if more else ""
    return Table(title=title, header=("entry", "value"), rows=tuple(facts[:max_facts]), note=note)
