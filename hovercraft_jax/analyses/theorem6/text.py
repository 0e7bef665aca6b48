"""Theorem 6 checker: small text helpers shared by the claims' key lines, notes and the
Markdown report (numbers to short strings, Markdown tables)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

__all__ = ["fmt", "ci_text", "table", "ratio_text"]


def fmt(v: Any, nd: int = 3) -> str:
    """A number to ``nd`` significant digits (``n/a`` for None; other values as ``str``)."""
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.{nd}g}"
    return str(v)


def ci_text(lo: Any, hi: Any) -> str:
    """``[lo, hi]`` with :func:`fmt`."""
    return f"[{fmt(lo)}, {fmt(hi)}]"


def table(head: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    """Markdown table lines; cells that are not strings go through :func:`fmt`."""
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        out.append("| " + " | ".join(fmt(x) if not isinstance(x, str) else x for x in r) + " |")
    return out


def ratio_text(p90: Sequence[float | None]) -> str:
    """Last over first entry of ``p90`` (``n/a`` if either is missing or zero)."""
    a, b = p90[0], p90[-1]
    return f"{b / a:.3g}" if a and b else "n/a"
