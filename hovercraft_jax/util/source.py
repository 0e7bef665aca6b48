"""Reading a module's literal constants from its source, without importing it."""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Any

__all__ = ["literal_constants"]


def literal_constants(path: Path) -> dict[str, Any]:
    """The literal top-level ``NAME = value`` assignments of the Python source at ``path``, read
    without importing it (how ``hovercraft-mc`` lists its commands without loading them)."""
    out: dict[str, Any] = {}
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            try:
                out[node.targets[0].id] = ast.literal_eval(node.value)
            except ValueError:
                continue
    return out
