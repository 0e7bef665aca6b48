"""The invariance check: a union of grid cells is forward invariant for the reduced loop if, for
every cell, every command the law may give from it (:func:`~.commands.command_set`) maps it, under
the exact flow with any measurable disturbance and under the project's RK4 map with any stage
disturbance, into the union.  A cell whose enclosures leave the union is bisected (branch and
bound, to a fixed depth); a leaf that still fails is tried by point simulations (random points,
noises, memories and disturbances), and a simulated exit adds the cell it lands in: the set grows
only where a real trajectory of the loop leaves it.  The check ends certified (no failing leaf), or
not certified with its failing leaves (their enclosures against the set's room) when no simulated
exit is found or the room runs out.

Then ``U = sup ||s|| / lambda`` over the set, within the period included, bounds the ultimate
error of every trajectory that enters the set: ``e' = -lambda e + s`` (13).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .charts import Chart
from .closed_loop import law_command, one_step, rotated
from .commands import command_set
from .grid import CellSet, Grid
from .interval import FloatInterval, isqr, isqrt
from .reduced import ReducedCell, disturbance_box, exact_flow, rk4_map

__all__ = [
    "CheckSettings",
    "FailingCell",
    "InvarianceResult",
    "candidate_set",
    "check_invariance",
    "sup_norm_bound",
    "leaf_images_hold",
]


@dataclass(frozen=True)
class CheckSettings:
    """depth: bisections of a failing cell before it counts as failing (a cell ends as up to
    ``2 ** depth`` leaves); screen_depth: the bisections of the enlargement rounds (a simulated exit
    is a real trajectory leaving the set, whatever the depth); tries: simulated one-step tries from
    each failing leaf in an enlargement round; verdict_tries: from each failing cell at the end;
    rounds: enlargement rounds at most; chunk: cells per vectorised batch."""

    depth: int = 8
    screen_depth: int = 2
    tries: int = 64
    verdict_tries: int = 10_000
    rounds: int = 40
    chunk: int = 4096


@dataclass(frozen=True)
class FailingCell:
    """A cell of the set with a leaf whose enclosure leaves the set after the full depth: its grid
    index and box (chart coordinates); leaves: its failing leaves; for its worst leaf, the command
    and map whose image leaves, the image's width along each coordinate and the room the set leaves
    about the image's centre (distance to the nearest cell outside along that coordinate, negative
    where the centre itself lies outside, by the distance to the set's nearest cell on that line, or the
    grid's span if there is none); tries and exits: simulated one-step tries from the cell
    and how many of them left the set (real exits)."""

    cell: tuple[int, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    leaves: int
    command: int
    flow: str
    width: tuple[float, ...]
    margin: tuple[float, ...]
    tries: int
    exits: int


@dataclass(frozen=True)
class InvarianceResult:
    """certified: every leaf maps into the set; grid, chart and occupied: the final set; depth:
    per set cell (in ``np.argwhere(occupied)`` order) the bisection depth at which all its leaves
    map inside (-1: failing); U [m]: ``sup ||s|| / lambda`` over the set within the period
    (meaningful when certified); failing: the failing cells; start_cells, rounds, added: the
    candidate's size, the enlargement rounds and the cells they added; leaves: leaves checked in
    all; reason: why it ended; wall_s [s]."""

    certified: bool
    grid: Grid
    chart: Chart
    occupied: np.ndarray
    depth: np.ndarray
    U: float
    failing: tuple[FailingCell, ...]
    start_cells: int
    rounds: int
    added: int
    leaves: int
    reason: str
    wall_s: float


def candidate_set(grid: Grid, chart: Chart, visited: np.ndarray, dilation: int) -> CellSet:
    """The cells holding the ``visited`` states (n, 4), dilated by ``dilation`` cells each way."""
    idx = grid.index_of(np.stack(chart.to_chart(tuple(visited.T)), 1))
    idx = idx[grid.inside(idx)]
    occ = np.zeros(grid.shape, bool)
    occ[tuple(idx.T)] = True
    if dilation > 0:
        occ = ndimage.binary_dilation(occ, structure=np.ones((3,) * len(grid.shape), bool), iterations=dilation)
    return CellSet(grid, occ)


def _stage_boxes(rc: ReducedCell) -> list[tuple[FloatInterval, ...]]:
    return [disturbance_box(rc)] * (4 * rc.substeps)


def leaf_images_hold(
    rc: ReducedCell, chart: Chart, cs: CellSet, leaf: tuple[FloatInterval, ...]
) -> tuple[np.ndarray, list]:
    """Whether each box (in chart coordinates) maps into the set under every command it allows, by
    both maps; and, for the boxes that do not, one ``(command, flow, image)`` that leaves."""
    box = chart.to_state(leaf)
    allowed = command_set(rc, box)
    ok = np.ones(box[0].shape, bool)
    culprit: list = [None] * ok.size
    ts = FloatInterval(np.full(box[0].shape, rc.Ts), np.full(box[0].shape, rc.Ts))
    for c in range(4):
        a = np.flatnonzero(allowed[c])
        if a.size == 0:
            continue
        sub = tuple(b[a] for b in box)
        for flow, image in (("exact", exact_flow(rc, sub, c, ts[a])), ("rk4", rk4_map(rc, sub, c, _stage_boxes(rc)))):
            image = chart.to_chart(image)
            bad = a[~cs.holds(image)]
            for j in bad:
                if ok[j]:
                    k = int(np.searchsorted(a, j))
                    culprit[j] = (
                        c,
                        flow,
                        tuple(float(im.lo[k]) for im in image),
                        tuple(float(im.hi[k]) for im in image),
                    )
            ok[bad] = False
    return ok, culprit


def _bisect(box: tuple[FloatInterval, ...], axis: int) -> tuple[FloatInterval, ...]:
    """Each box split in two along ``axis`` (children of box i at 2i and 2i + 1)."""
    out = []
    for a, b in enumerate(box):
        if a == axis:
            mid = b.lo + 0.5 * (b.hi - b.lo)
            lo = np.stack([b.lo, mid], 1).ravel()
            hi = np.stack([mid, b.hi], 1).ravel()
        else:
            lo, hi = np.repeat(b.lo, 2), np.repeat(b.hi, 2)
        out.append(FloatInterval(lo, hi))
    return tuple(out)


def _refine(
    rc: ReducedCell, chart: Chart, cs: CellSet, cells: np.ndarray, depth: int
) -> tuple[np.ndarray, tuple, list, int, np.ndarray]:
    """Branch and bound on ``cells``: the failing leaves after ``depth`` bisections (their cells,
    boxes and culprits), the number of leaves checked, and per cell the depth at which its last
    leaves passed (-1: it fails).  Leaves are bisected along axis ``level % 4`` at each level."""
    box = cs.grid.boxes(cells)
    origin = np.arange(len(cells))
    passed_at = np.zeros(len(cells), np.int64)
    checked = 0
    culprit: list = []
    for level in range(depth + 1):
        ok, culprit = leaf_images_hold(rc, chart, cs, box)
        checked += ok.size
        fail = np.flatnonzero(~ok)
        box = tuple(b[fail] for b in box)
        origin = origin[fail]
        culprit = [culprit[i] for i in fail]
        passed_at[origin] = level + 1  # these cells need (at least) the next level
        if level == depth or fail.size == 0:
            break
        box = _bisect(box, level % len(box))
        origin = np.repeat(origin, 2)
    passed_at[origin] = -1
    return cells[origin], box, culprit, checked, passed_at


def _landings(
    rc: ReducedCell, chart: Chart, cs: CellSet, box: tuple[FloatInterval, ...], tries: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """The cells (indices, possibly outside the grid) reached in one period from ``tries`` random
    points of each box (chart coordinates) under random noises (a vertex or an interior point per
    component), held signs, reference angles and vertex disturbances held over the period; and the
    box each try started from."""
    n = box[0].shape[0]
    reps = np.repeat(np.arange(n), tries)
    m = reps.size
    y = [b.lo[reps] + rng.random(m) * (b.hi[reps] - b.lo[reps]) for b in box]
    z = np.stack(chart.to_state(tuple(y)), 1)
    angle = rng.uniform(0.0, 2 * np.pi, m)
    held = rng.choice([-1.0, 1.0], (m, 2))
    unit = rng.choice([-1.0, 1.0], (m, 6)) * np.where(rng.random((m, 6)) < 0.5, 1.0, rng.random((m, 6)))
    cmd, _ = law_command(rc, z, unit, angle, held)
    d = rng.choice([-1.0, 1.0], (m, 3)) * np.asarray(rc.disturbance)
    if rc.bound == "disk":
        d[:, :2] /= np.maximum(np.hypot(d[:, 0], d[:, 1]) / rc.disturbance[0], 1.0)[:, None]
    dx, dy = rotated(angle, d[:, 0], d[:, 1])
    after = one_step(rc, z, cmd, np.stack([dx, dy, d[:, 2]], 1))
    return cs.grid.index_of(np.stack(chart.to_chart(tuple(after.T)), 1)), reps


def sup_norm_bound(rc: ReducedCell, chart: Chart, cs: CellSet, chunk: int = 4096) -> float:
    """``sup ||sigma|| / beta`` [m] over the set's cells and the period after each sample (every
    allowed command, the exact flow's enclosure over ``[0, Ts]``), rounded up."""
    cells = cs.cells()
    top = 0.0
    for i in range(0, len(cells), chunk):
        box = chart.to_state(cs.grid.boxes(cells[i : i + chunk]))
        allowed = command_set(rc, box)
        tau = FloatInterval(np.zeros(box[0].shape), np.full(box[0].shape, rc.Ts))
        for c in range(4):
            a = np.flatnonzero(allowed[c])
            if a.size:
                sx, sy, _, _ = exact_flow(rc, tuple(b[a] for b in box), c, tau[a])
                norm = isqrt(isqr(sx) + isqr(sy))
                top = max(top, float(norm.hi.max()))
    return float((FloatInterval.point(top) / FloatInterval.point(rc.beta)).hi)


def _rooms(cs: CellSet, centres: np.ndarray) -> np.ndarray:
    """Per point of ``centres`` (n, d) and coordinate, the distance [coordinate units] to the nearest
    cell outside the set along that coordinate's grid line (negative where the point's own cell is
    outside: by the distance to the line's nearest set cell, or the grid's span if it has none)."""
    g = cs.grid
    n, d = centres.shape
    idx = g.index_of(centres)
    clipped = np.clip(idx, 0, np.asarray(g.shape) - 1)
    out = np.empty((n, d))
    for a in range(d):
        L = g.shape[a]
        j = np.arange(L)[None, :]
        where = [clipped[:, b][:, None] for b in range(d)]
        where[a] = j
        line = cs.occupied[tuple(np.broadcast_arrays(*where))]  # (n, L)
        i, x = idx[:, a][:, None], centres[:, a]
        edges = g.lo[a] + np.arange(L + 1) * g.step[a]
        inside = (idx[:, a] >= 0) & (idx[:, a] < L) & line[np.arange(n), clipped[:, a]]
        last_out = np.where(~line & (j <= i), j, -1).max(1)  # the run of set cells about the point
        first_out = np.where(~line & (j >= i), j, L).min(1)
        room_in = np.minimum(x - edges[last_out + 1], edges[first_out] - x)
        gap = np.minimum(np.abs(edges[:-1][None, :] - x[:, None]), np.abs(edges[1:][None, :] - x[:, None]))
        gap = np.where(line, gap, np.inf).min(1)
        gap = np.where(np.isfinite(gap), gap, g.step[a] * L)
        out[:, a] = np.where(inside, room_in, -gap)
    return out


def _failing_cells(
    cs: CellSet, cells: np.ndarray, culprit: list, tries: np.ndarray, exits: np.ndarray
) -> tuple[FailingCell, ...]:
    """One :class:`FailingCell` per distinct cell among the failing leaves ``cells`` (one row per
    leaf, its culprit beside it), with the tries and exits simulated from each distinct cell."""
    out = []
    uniq, first, counts = np.unique(cells, axis=0, return_index=True, return_counts=True)
    whole = cs.grid.boxes(uniq)
    images = [(np.asarray(culprit[int(i)][2]), np.asarray(culprit[int(i)][3])) for i in first]
    rooms = _rooms(cs, np.array([0.5 * (lo + hi) for lo, hi in images]).reshape(len(uniq), -1))
    for u in range(len(uniq)):
        c, flow, _, _ = culprit[int(first[u])]
        ilo, ihi = images[u]
        out.append(
            FailingCell(
                cell=tuple(int(x) for x in uniq[u]),
                lo=tuple(float(b.lo[u]) for b in whole),
                hi=tuple(float(b.hi[u]) for b in whole),
                leaves=int(counts[u]),
                command=int(c),
                flow=flow,
                width=tuple(float(x) for x in ihi - ilo),
                margin=tuple(float(x) for x in rooms[u]),
                tries=int(tries[u]),
                exits=int(exits[u]),
            )
        )
    return tuple(out)


def _exit_counts(
    rc: ReducedCell, chart: Chart, cs: CellSet, box: tuple, tries: int, rng: np.random.Generator, batch: int = 200_000
) -> np.ndarray:
    """How many of ``tries`` simulated one-step tries from each box leave the set."""
    n = box[0].shape[0]
    counts = np.zeros(n, np.int64)
    per = max(1, batch // max(tries, 1))
    for s in range(0, n, per):
        sub = tuple(b[s : s + per] for b in box)
        land, owner = _landings(rc, chart, cs, sub, tries, rng)
        counts[s : s + per] = np.bincount(owner[~_in_set(cs, land)], minlength=sub[0].shape[0])
    return counts


def _in_set(cs: CellSet, land: np.ndarray) -> np.ndarray:
    inside = cs.grid.inside(land)
    out = np.zeros(len(land), bool)
    out[inside] = cs.occupied[tuple(land[inside].T)]
    return out


def _check_round(
    rc: ReducedCell, chart: Chart, cs: CellSet, todo: np.ndarray, settings: CheckSettings, depth: int
) -> tuple:
    parts = [_refine(rc, chart, cs, todo[i : i + settings.chunk], depth) for i in range(0, len(todo), settings.chunk)]
    cells = np.concatenate([p[0] for p in parts]) if parts else np.zeros((0, 4), np.int64)
    box = tuple(
        FloatInterval(np.concatenate([p[1][a].lo for p in parts]), np.concatenate([p[1][a].hi for p in parts]))
        for a in range(4)
    )
    culprit = [c for p in parts for c in p[2]]
    passed_at = np.concatenate([p[4] for p in parts]) if parts else np.zeros(0, np.int64)
    return cells, box, culprit, sum(p[3] for p in parts), passed_at


def _verdict(
    rc: ReducedCell,
    chart: Chart,
    cs: CellSet,
    settings: CheckSettings,
    rng: np.random.Generator,
    say: Callable[[str], None],
) -> tuple[tuple[FailingCell, ...], np.ndarray, int]:
    """Every cell of the set at depth 0; simulated tries from each failing cell (``tries`` first, then
    ``verdict_tries`` from those with no exit yet: a cell a real trajectory leaves fails at any
    depth); branch and bound to ``depth`` on the cells with no exit.  The failing cells, the depth
    per cell (``np.argwhere`` order) and the leaves checked."""
    every = cs.cells()
    cells0, _, culprit0, n, depth = _check_round(rc, chart, cs, every, settings, 0)
    whole = cs.grid.boxes(cells0)
    exits = _exit_counts(rc, chart, cs, whole, settings.tries, rng)
    tries = np.full(len(cells0), settings.tries)
    quiet = np.flatnonzero(exits == 0)
    if quiet.size:
        exits[quiet] = _exit_counts(rc, chart, cs, tuple(b[quiet] for b in whole), settings.verdict_tries, rng)
        tries[quiet] = settings.verdict_tries
    say(f"verdict: {len(cells0)} cells fail at depth 0, {int((exits > 0).sum())} of them with simulated exits")
    quiet = np.flatnonzero(exits == 0)
    failing = _failing_cells(
        cs, cells0[exits > 0], [culprit0[i] for i in np.flatnonzero(exits > 0)], tries[exits > 0], exits[exits > 0]
    )
    if quiet.size:
        leaf_cells, _, culprit, m, passed = _check_round(rc, chart, cs, cells0[quiet], settings, settings.depth)
        n += m
        rows = np.ravel_multi_index(tuple(every.T), cs.grid.shape)
        where = np.searchsorted(rows, np.ravel_multi_index(tuple(cells0[quiet].T), cs.grid.shape))
        depth[where] = passed
        if len(leaf_cells):
            uniq = np.unique(leaf_cells, axis=0)
            k = np.searchsorted(
                np.ravel_multi_index(tuple(cells0[quiet].T), cs.grid.shape),
                np.ravel_multi_index(tuple(uniq.T), cs.grid.shape),
            )
            failing += _failing_cells(cs, leaf_cells, culprit, tries[quiet][k], exits[quiet][k])
        still = len(np.unique(leaf_cells, axis=0)) if len(leaf_cells) else 0
        say(f"verdict: {len(quiet)} cells without exits refined to depth {settings.depth}: {still} still fail")
    return failing, depth, n


def check_invariance(
    rc: ReducedCell,
    chart: Chart,
    start: CellSet,
    settings: CheckSettings,
    *,
    seed: int,
    progress: Callable[[str], None] | None = None,
) -> InvarianceResult:
    """Check the set ``start`` (module docstring): enlargement rounds at ``screen_depth`` while
    simulated exits are found, then the verdict at ``depth`` over every cell of the final set."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    say = progress or (lambda s: None)
    cs, todo = start, start.cells()
    added = leaves = rounds = 0
    reason = "the enlargement rounds ran out"
    for rounds in range(1, settings.rounds + 1):
        cells, box, _, n, _ = _check_round(rc, chart, cs, todo, settings, settings.screen_depth)
        leaves += n
        held = cs.cells()
        say(
            f"enlargement round {rounds}: {len(todo)} cells checked, {len(cells)} leaves fail at depth "
            f"{settings.screen_depth}; set {len(held)} cells, indices {held.min(0).tolist()}..{held.max(0).tolist()}"
        )
        if len(cells) == 0:
            reason = "no leaf fails at the screening depth"
            break
        land, _ = _landings(rc, chart, cs, box, settings.tries, rng)
        exits = np.unique(land[~_in_set(cs, land)], axis=0)
        if len(exits) == 0:
            reason = "failing leaves and no simulated exit from them"
            break
        if not cs.grid.inside(exits).all():
            reason = "a simulated exit leaves the grid"
            break
        occ = cs.occupied.copy()
        occ[tuple(exits.T)] = True
        added += len(exits)
        cs = CellSet(cs.grid, occ)
        # passing cells still pass in a larger set: re-check the failing cells and the new ones
        todo = np.unique(np.concatenate([np.unique(cells, axis=0), exits]), axis=0)
    say(f"verdict: {int(cs.occupied.sum())} cells ({reason})")
    failing, depth, n = _verdict(rc, chart, cs, settings, rng, say)
    leaves += n
    certified = not failing
    U = sup_norm_bound(rc, chart, cs, settings.chunk) if certified else float("nan")
    return InvarianceResult(
        certified=certified,
        grid=cs.grid,
        chart=chart,
        occupied=cs.occupied,
        depth=depth,
        U=U,
        failing=failing,
        start_cells=int(start.occupied.sum()),
        rounds=rounds,
        added=added,
        leaves=leaves,
        reason="every leaf maps into the set" if certified else reason,
        wall_s=time.perf_counter() - t0,
    )
