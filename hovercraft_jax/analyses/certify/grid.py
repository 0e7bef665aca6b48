"""A uniform grid over the reduced state space and sets of its cells (boolean occupancy), with the
two questions the invariance check asks of a set: which cells does a box overlap (conservatively:
a box that touches a cell's edge within rounding overlaps it), and are they all in the set (a
summed-volume table answers it in 16 look-ups per box)."""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np

from .interval import FloatInterval

__all__ = ["Grid", "CellSet"]

#: relative slack of a box's cell range [cells]: a box end within it of an edge counts on both sides
_EDGE_SLACK = 1e-9


@dataclass(frozen=True)
class Grid:
    """Cells ``lo + i step .. lo + (i + 1) step`` (per coordinate, ``0 <= i < shape``); the edges are
    the floats :meth:`edges` computes, so neighbouring cells share them and the cells tile the domain."""

    lo: tuple[float, ...]
    step: tuple[float, ...]
    shape: tuple[int, ...]

    def edges(self, axis: int, index: np.ndarray) -> np.ndarray:
        return self.lo[axis] + np.asarray(index, np.float64) * self.step[axis]

    def boxes(self, index: np.ndarray) -> tuple[FloatInterval, ...]:
        """The cells of integer indices ``index`` (m, d) as one interval per coordinate."""
        return tuple(
            FloatInterval(self.edges(a, index[:, a]), self.edges(a, index[:, a] + 1)) for a in range(len(self.shape))
        )

    def index_range(self, box: tuple[FloatInterval, ...]) -> tuple[np.ndarray, np.ndarray]:
        """First and last cell index (inclusive) each box may overlap, (m, d) each; outside the
        grid they run past ``0 .. shape - 1``."""
        first = np.stack([np.floor((b.lo - self.lo[a]) / self.step[a] - _EDGE_SLACK) for a, b in enumerate(box)], 1)
        last = np.stack([np.floor((b.hi - self.lo[a]) / self.step[a] + _EDGE_SLACK) for a, b in enumerate(box)], 1)
        bad = ~(np.isfinite(first) & np.isfinite(last))
        first = np.where(bad, -1, first)
        last = np.where(bad, -1, last)
        return first.astype(np.int64), last.astype(np.int64)

    def index_of(self, z: np.ndarray) -> np.ndarray:
        """The cell holding each point of ``z`` (n, d) (points outside give indices outside the grid)."""
        return np.floor((z - np.asarray(self.lo)) / np.asarray(self.step)).astype(np.int64)

    def inside(self, index: np.ndarray) -> np.ndarray:
        return np.all((index >= 0) & (index < np.asarray(self.shape)), axis=-1)


class CellSet:
    """A set of grid cells; :meth:`holds` answers whether every cell a box overlaps is in it."""

    def __init__(self, grid: Grid, occupied: np.ndarray) -> None:
        self.grid = grid
        self.occupied = np.asarray(occupied, bool)
        table = self.occupied.astype(np.int64)
        for a in range(table.ndim):
            table = np.cumsum(table, axis=a)
        self._table = np.pad(table, [(1, 0)] * table.ndim)

    def cells(self) -> np.ndarray:
        """The indices (m, d) of the set's cells."""
        return np.argwhere(self.occupied)

    def count(self, first: np.ndarray, last: np.ndarray) -> np.ndarray:
        """How many set cells lie in each index box ``first .. last`` (inside the grid)."""
        total = np.zeros(first.shape[0], np.int64)
        d = first.shape[1]
        for corner in product((0, 1), repeat=d):
            idx = tuple(np.where(np.asarray(corner)[None, :] == 1, last + 1, first)[:, a] for a in range(d))
            total += (-1) ** (d - sum(corner)) * self._table[idx]
        return total

    def holds(self, box: tuple[FloatInterval, ...]) -> np.ndarray:
        """Whether each box lies inside the union of the set's cells (every cell it may overlap is in
        the set, and it is inside the grid)."""
        first, last = self.grid.index_range(box)
        ok = np.all(first >= 0, 1) & np.all(last < np.asarray(self.grid.shape), 1)
        f = np.where(ok[:, None], first, 0)
        l_ = np.where(ok[:, None], last, 0)
        volume = np.prod(l_ - f + 1, axis=1)
        return ok & (self.count(f, l_) == volume)
