"""The invariance check's parts: the grid's conservative cell ranges and summed-volume counts, the
law chart's round trip and enclosures, a cell's images in a set that fills the grid (only the grid's
edge layer can fail), and the bound ``sup ||s|| / lambda`` between its closed-form limits."""

from __future__ import annotations

import numpy as np
import pytest

from hovercraft_jax.analyses.certify.charts import Chart
from hovercraft_jax.analyses.certify.grid import CellSet, Grid
from hovercraft_jax.analyses.certify.interval import FloatInterval
from hovercraft_jax.analyses.certify.invariance import leaf_images_hold, sup_norm_bound
from hovercraft_jax.analyses.certify.reduced import reduced_cell
from hovercraft_jax.study import load_study
from hovercraft_jax.study.build import build_cell


@pytest.fixture(scope="module")
def rc():
    st = load_study("studies/certify.toml")
    return reduced_cell(build_cell(st.cells()[0], st.settings))


def _box(lo, hi):
    return tuple(FloatInterval(np.atleast_1d(a), np.atleast_1d(b)) for a, b in zip(lo, hi, strict=True))


def test_the_summed_volume_count_is_the_brute_force_count():
    rng = np.random.default_rng(0)
    grid = Grid((0.0,) * 4, (1.0,) * 4, (5, 6, 4, 7))
    occ = rng.random(grid.shape) < 0.6
    cs = CellSet(grid, occ)
    first = np.stack([rng.integers(0, n, 300) for n in grid.shape], 1)
    last = np.stack([rng.integers(f, n) for f, n in zip(first.T, grid.shape, strict=True)], 1)
    brute = [
        occ[tuple(slice(a, b + 1) for a, b in zip(f, l_, strict=True))].sum() for f, l_ in zip(first, last, strict=True)
    ]
    np.testing.assert_array_equal(cs.count(first, last), brute)


def test_a_box_is_held_only_if_every_cell_it_may_touch_is_in_the_set():
    grid = Grid((0.0,) * 4, (1.0,) * 4, (3, 3, 3, 3))
    occ = np.ones(grid.shape, bool)
    occ[2, 1, 1, 1] = False
    cs = CellSet(grid, occ)
    assert cs.holds(_box([1.1, 1.1, 1.1, 1.1], [1.9, 1.9, 1.9, 1.9]))[0]
    # touching the missing cell's edge within rounding counts as touching it
    assert not cs.holds(_box([1.1, 1.1, 1.1, 1.1], [2.0 - 1e-12, 1.9, 1.9, 1.9]))[0]
    assert not cs.holds(_box([1.1, 1.1, 1.1, 1.1], [2.5, 1.9, 1.9, 1.9]))[0]
    # outside the grid, or unbounded: never held
    assert not cs.holds(_box([-0.1, 0.5, 0.5, 0.5], [0.5, 0.9, 0.9, 0.9]))[0]
    assert not cs.holds(_box([0.5, 0.5, 0.5, 0.5], [np.inf, 0.9, 0.9, 0.9]))[0]


def test_the_law_chart_round_trips_and_its_enclosures_hold_the_points():
    chart = Chart("law", k=1.0, theta_max=np.pi / 2)
    rng = np.random.default_rng(1)
    y = (rng.uniform(-0.3, 0.3, 500), rng.uniform(-0.3, 0.3, 500), rng.uniform(-0.5, 0.5, 500), rng.uniform(-1, 1, 500))
    back = chart.to_chart(chart.to_state(y))
    assert max(np.max(np.abs(a - b)) for a, b in zip(back, y, strict=True)) < 1e-14
    lo = [v - 0.01 for v in y]
    box = tuple(FloatInterval(a, a + 0.02) for a in lo)
    pts = [a + rng.random(500) * 0.02 for a in lo]
    for fwd, inv in ((chart.to_state, chart.to_chart), (chart.to_chart, chart.to_state)):
        enc, img = fwd(box), fwd(tuple(pts))
        assert all(e.contains(p).all() for e, p in zip(enc, img, strict=True))
        del inv


def test_in_a_set_filling_the_grid_only_its_edge_layer_can_fail(rc):
    # cells wider than one period's reach in every coordinate (|sigma'| < 1 m/s^2, |psi'| < 2 rad/s,
    # |omega'| < 5 rad/s^2 here): an interior cell's images only reach its neighbours, all in the set
    chart = Chart("state")
    grid = Grid((-0.5, -0.5, -0.8, -2.0), (0.1, 0.1, 0.16, 0.4), (10, 10, 10, 10))
    cs = CellSet(grid, np.ones(grid.shape, bool))
    idx = cs.cells()
    ok, _ = leaf_images_hold(rc, chart, cs, grid.boxes(idx))
    edge = np.any((idx == 0) | (idx == 9), axis=1)
    assert ok[~edge].all()
    assert (~ok[edge]).sum() > 100  # and some edge cells do leave the grid
    # a cell removed from the set makes the neighbours whose images reach it fail
    occ = np.ones(grid.shape, bool)
    occ[5, 5, 5, 5] = False
    holed = CellSet(grid, occ)
    near = np.array([[5, 5, 5, 4], [5, 5, 5, 6]])  # omega moves by ~0.13 per period: into the hole
    ok_near, _ = leaf_images_hold(rc, chart, holed, grid.boxes(near))
    assert not ok_near.any()


def test_the_norm_bound_lies_between_its_closed_form_limits(rc):
    chart = Chart("state")
    grid = Grid((-0.2, -0.2, -0.2, -0.5), (0.05, 0.05, 0.05, 0.25), (8, 8, 8, 4))
    cs = CellSet(grid, np.ones(grid.shape, bool))
    U = sup_norm_bound(rc, chart, cs)
    corner = np.hypot(0.2, 0.2)  # the cells' largest ||sigma||
    r = np.hypot(*rc.disturbance[:2])
    reach = rc.Ts * (rc.u1_fwd + rc.constants(False)["u1r"] + r)  # ||sigma'|| over one period at most
    assert corner / rc.beta <= U <= (corner + reach) / rc.beta * (1 + 1e-9)


def test_a_candidate_that_real_trajectories_leave_is_not_certified(rc):
    # the study's cell at level 0.01 on a coarse grid: its candidate (the simulated states' cells)
    # is left by real one-period trajectories, so the verdict must be "not certified", every
    # failing cell either left by a simulated trajectory or failing at the full depth, and the
    # exported depths -1 exactly at the failing cells
    from hovercraft_jax.analyses.certify.invariance import CheckSettings
    from hovercraft_jax.analyses.certify.run import CertifyOptions, certify_level, scaled

    opts = CertifyOptions(
        cells=(8, 8, 8, 8),
        trajectories=30,
        steps=200,
        keep_from=100,
        check=CheckSettings(depth=2, screen_depth=1, rounds=1, tries=16, verdict_tries=100),
    )
    inv, s_bound = certify_level(scaled(rc, 0.01), opts, seed=0)
    assert not inv.certified and np.isnan(inv.U) and inv.failing
    cells = np.argwhere(inv.occupied)
    failing = {f.cell for f in inv.failing}
    assert failing == {tuple(c) for c in cells[inv.depth == -1]}
    assert all(f.exits > 0 or f.tries == 100 for f in inv.failing)
    assert any(f.exits > 0 for f in inv.failing)
    assert all(f.exits <= f.tries for f in inv.failing)
    assert 0.0 < s_bound < 0.5  # the simulated ||s|| / lambda at 0.01 (about 0.15 m)
