"""Paired comparisons (``study.paired``): cells that differ only on the paired axes draw the same
vehicles, and ``paired.csv`` holds each cell's paired difference to its reference cell.

The simulated case uses a paired axis whose values give identical dynamics
(``disturbance.hold``, read only by the piecewise disturbance model, under the constant one):
paired cells are then the same vehicles, bit for bit, and the paired difference is exactly 0
with a zero-width interval (the limit case).  Same horizon and chunk shape as
``test_adaptive.py``: one compiled program."""

import csv
import glob
import tomllib
from pathlib import Path

import numpy as np
import pytest

from hovercraft_jax.mc import paired_quantile_diff, run_cell
from hovercraft_jax.mc.stats import rng_from_seed
from hovercraft_jax.study import StudyError, build_cell, load_study, parse_study, run_cell_config, run_study

STUDY = """
[study]
name = "pair"
seed = 11
vehicles = 40
chunk = 40
duration = 1.0
transient = 0.5
paired = ["disturbance.hold"]

[scenario]
noise.level = 0.01
disturbance.level = 0.01
run.substeps = 1

[sweep]
"disturbance.hold" = [1.0, 2.0]
"init.offset" = [0.1, 0.5]
"""


def _study(text=STUDY, **settings):
    data = tomllib.loads(text)
    data["study"].update(settings)
    return parse_study(data, "pair.toml")


def _grid(paired):
    text = f'[study]\npaired = {paired}\n[sweep]\n"gains.k" = [1.0, 2.0]\n"reference.radius" = [1.0, 2.0, 3.0]\n'
    return parse_study(tomllib.loads(text), "g.toml")


def test_key_index_on_a_2x3_grid_is_the_index_in_the_grid_without_the_paired_axes():
    # grid order: gains.k (2 values) outer, reference.radius (3) inner: cell i = 3 a + b
    cells = [(a, b) for a in range(2) for b in range(3)]
    assert _grid("[]").key_indices() == list(range(6))  # nothing paired: the cell index itself
    assert _grid('["gains.k"]').key_indices() == [b for a, b in cells]
    assert _grid('["reference.radius"]').key_indices() == [a for a, b in cells]
    assert _grid('["gains.k", "reference.radius"]').key_indices() == [0] * 6
    st = _grid('["gains.k"]')
    assert [st.paired_reference(i) for i in range(6)] == [None, None, None, 0, 1, 2]
    st = _grid('["reference.radius"]')
    assert [st.paired_reference(i) for i in range(6)] == [None, 0, 0, None, 3, 3]


def test_without_paired_the_keys_are_unchanged():
    for f in sorted(glob.glob(str(Path(__file__).resolve().parents[2] / "studies" / "*.toml"))):
        # the committed studies keep their draws unless they opt in (the baselines, and the
        # sigma-delta law against the cascade law)
        st = load_study(f)
        n = len(st.cell_values())
        if st.settings.paired:
            assert Path(f).name.startswith(("baseline_", "sigma_delta")) and st.key_indices() != list(range(n)), f
        else:
            assert st.key_indices() == list(range(n)), f
    st = _study(paired=[])
    cfg = st.cells()[3]
    got = run_cell_config(st, 3, cfg)
    own = run_cell(build_cell(cfg, st.settings), seed=11, cell_index=3, vehicles=40, chunk=40)
    for k in ("ult", "X0", "vehicle.m", "disturbance"):
        assert np.array_equal(got[k], own[k]), k


def test_paired_cells_draw_the_same_vehicles_and_differ_by_exactly_zero(tmp_path):
    st = _study()
    assert st.key_indices() == [0, 1, 0, 1]
    res = run_study(st, tmp_path / "p")
    assert res.complete
    cells = {i: np.load(tmp_path / "p" / "cells" / f"{i:05d}.npz") for i in range(4)}
    for i, r in ((2, 0), (3, 1)):
        for k in ("ult", "X0", "disturbance", "switches"):
            assert np.array_equal(cells[i][k], cells[r][k]), (i, k)
    assert not np.array_equal(cells[0]["X0"], cells[1]["X0"])  # other cells: other vehicles
    rows = list(csv.DictReader((tmp_path / "p" / "paired.csv").open()))
    assert [(r["cell"], r["reference_cell"], r["pairs"]) for r in rows] == [("2", "0", "40"), ("3", "1", "40")]
    assert [r["disturbance.hold"] for r in rows] == ["2.0", "2.0"]
    for r in rows:
        for q in ("p50", "p90"):
            assert [float(r[f"diff_{q}{e}"]) for e in ("", "_low", "_high")] == [0.0, 0.0, 0.0]
    # unpaired, the same two cells are other vehicles: the difference is not 0
    unpaired = run_cell_config(_study(paired=[]), 2, st.cells()[2])
    assert not np.array_equal(unpaired["X0"], cells[0]["X0"])


def _independent_diff_ci(a, b, q, *, rng, n_boot=2000):
    """The 95 % percentile-bootstrap interval of ``quantile(b, q) - quantile(a, q)`` with ``a`` and
    ``b`` resampled independently, as if they were not pairs: the contrast of the paired one."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    diff = np.quantile(b[rng.integers(0, b.size, (n_boot, b.size))], q, axis=1) - np.quantile(
        a[rng.integers(0, a.size, (n_boot, a.size))], q, axis=1
    )
    lo, hi = np.quantile(diff, [0.025, 0.975])
    return float(lo), float(hi)


def test_paired_bootstrap_hand_cases():
    rng = rng_from_seed(0, 1)
    # two pairs: the resamples {0,0}, {1,1} (1/4 each) and {0,1} (1/2) give median differences
    # b0 - a0 = 3, b1 - a1 = 0 and mean(b) - mean(a) = 1.5; the 2.5 % and 97.5 % points are 0 and 3
    d = paired_quantile_diff([0.0, 1.0], [3.0, 1.0], (0.5,), rng=rng, n_boot=4000)
    assert d.pairs == 2 and d.estimate.tolist() == [1.5] and d.low.tolist() == [0.0] and d.high.tolist() == [3.0]
    # a constant shift: every paired resample differs by exactly the shift; independent draws do not
    a = np.arange(50.0)
    b = a + 2.0
    d = paired_quantile_diff(a, b, (0.5, 0.9), rng=rng)
    assert d.estimate.tolist() == [2.0, 2.0] and d.low.tolist() == [2.0, 2.0] and d.high.tolist() == [2.0, 2.0]
    lo, hi = _independent_diff_ci(a, b, 0.9, rng=rng)
    assert hi - lo > 5
    # keep: only the pairs kept count
    d = paired_quantile_diff([0.0, 1.0, 100.0], [3.0, 1.0, -100.0], (0.5,), rng=rng, keep=[True, True, False])
    assert d.pairs == 2 and d.estimate.tolist() == [1.5]
    d = paired_quantile_diff([1.0], [2.0], rng=rng, keep=[False])
    assert d.pairs == 0 and np.isnan(d.estimate).all() and np.isnan(d.low).all()


def test_paired_names_must_be_swept_axes_of_a_grid():
    with pytest.raises(
        StudyError, match=r"pair.toml: study.paired = \['disturbance.hlod'\]: .*did you mean 'disturbance.hold'"
    ):
        _study(paired=["disturbance.hlod"])
    with pytest.raises(StudyError, match=r"'gains.k' is not swept; allowed is a list of swept names"):
        _study(paired=["gains.k"])
    with pytest.raises(StudyError, match=r"allowed is a list without repeated names"):
        _study(paired=["init.offset", "init.offset"])
    with pytest.raises(StudyError, match=r"allowed is \[\] with study.sweep_mode = 'zip'"):
        _study(sweep_mode="zip")
    with pytest.raises(StudyError, match=r"study.paired = 'init.offset': allowed is a list of swept names"):
        _study(paired="init.offset")
