"""The exported certificate of one level's check: a JSON document that states the system, the
grid and the rule by which a cell's leaves are formed, and two arrays (the set's cells and the
depth at which each passed).  The independent re-checker (``tests/analyses/certify_recheck.py``)
reads only these: it shares no code with the search.

Document (``certificate_document``), format ``hovercraft-certificate/1``:

* ``cell``: every field of :class:`~.reduced.ReducedCell` (floats as the simulator uses them);
* ``chart``: ``{"name", "k", "theta_max"}`` (:class:`~.charts.Chart`);
* ``grid``: ``{"lo", "step", "shape"}``; cell ``i`` along axis ``a`` is the float interval
  ``[lo[a] + i * step[a], lo[a] + (i + 1) * step[a]]`` (float64, computed exactly so);
* ``leaves``: a cell passing at depth ``d`` is ``2 ** d`` leaves, made by bisecting at level
  ``j = 0 .. d - 1`` every box along axis ``j % 4`` at ``lo + 0.5 * (hi - lo)`` (float64); the
  search bisects only the leaves that fail, but a leaf that passes passes when bisected further
  (every enclosure and the command set are inclusion-isotonic), so all ``2 ** d`` pass;
* ``signal_slack``: the widening of each switching signal before its sign is read;
* ``certified``, ``U`` [m] (null when not certified), ``reason``, ``level``.

Arrays (``certificate_arrays``): ``cells`` (m, 4) int64, the set's cells in ``np.argwhere`` order;
``depth`` (m,) int64, the depth at which each cell's leaves all map into the set (-1: failing).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .commands import SIGNAL_SLACK
from .run import LevelResult

__all__ = ["CERTIFICATE_FORMAT", "LEAF_RULE", "certificate_document", "certificate_arrays"]

CERTIFICATE_FORMAT = "hovercraft-certificate/1"
LEAF_RULE = "bisect at level j = 0 .. d - 1 along axis j % 4 at lo + 0.5 * (hi - lo) (float64)"


def certificate_document(level: LevelResult) -> dict[str, Any]:
    """The JSON document of one level's check (module docstring)."""
    r = level.result
    return {
        "format": CERTIFICATE_FORMAT,
        "level": float(level.level),
        "certified": bool(r.certified),
        "U": float(r.U) if math.isfinite(r.U) else None,
        "reason": r.reason,
        "cell": {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(level.reduced).items()},
        "chart": {"name": r.chart.name, "k": float(r.chart.k), "theta_max": float(r.chart.theta_max)},
        "grid": {"lo": list(r.grid.lo), "step": list(r.grid.step), "shape": list(r.grid.shape)},
        "leaves": LEAF_RULE,
        "signal_slack": SIGNAL_SLACK,
    }


def certificate_arrays(level: LevelResult) -> dict[str, np.ndarray]:
    """``cells`` and ``depth`` of one level's check (module docstring)."""
    r = level.result
    return {"cells": np.argwhere(r.occupied).astype(np.int64), "depth": np.asarray(r.depth, np.int64)}
