"""The data of the general-trajectory and comparison figures."""

import numpy as np
import pytest

from hovercraft_jax.analyses.general import compare_series, input_regions
from hovercraft_jax.core.params import VehicleParams
from hovercraft_jax.study.run_folder import RunFolder, RunFolderError


def test_input_regions_of_the_default_vehicle():
    v = VehicleParams()
    r = input_regions(v)
    u1, u2 = r.feasible
    assert u1[0] == u1[-1] and u2[0] == u2[-1]  # closed outline
    assert np.max(u1) == 2 * v.F_fwd / v.m and np.min(u1) == -2 * v.F_rev / v.m
    bx, by = r.d_feasible
    assert np.max(bx) == v.F_fwd / v.m and np.max(by) == min(v.F_fwd, v.F_rev) * v.l / v.J
    a1, a2 = r.actions
    assert len(a1) == len(a2) == 9 and (0.0, 0.0) in set(zip(a1.tolist(), a2.tolist(), strict=True))
    # every fan action lies in the feasible set: |u1| m / 2 + |u2| J / (2 l) <= F (F_fwd = F_rev here)
    assert np.all(np.abs(a1) * v.m / 2 + np.abs(a2) * v.J / (2 * v.l) <= v.F_fwd * (1 + 1e-12))


def test_compare_series_sorts_and_filters(tmp_path):
    folder = tmp_path / "s"
    rows = [
        {"x": "2.0", "k": "a", "ultimate_p50": "0.2", "ultimate_p90": "0.3", "ultimate_max": "0.4"},
        {"x": "1.0", "k": "a", "ultimate_p50": "0.1", "ultimate_p90": "0.2", "ultimate_max": "0.3"},
        {"x": "1.5", "k": "b", "ultimate_p50": "9", "ultimate_p90": "9", "ultimate_max": "9"},
    ]
    with RunFolder(folder, "sweep").open(command=["hovercraft-mc", "sweep"]) as run:
        run.write_table("summary.csv", rows)
    s = compare_series([folder], ["lab"], x="x", where={"k": "a"})["lab"]
    assert s.x.tolist() == [1.0, 2.0]
    assert (s.p50.tolist(), s.p90.tolist(), s.max.tolist()) == ([0.1, 0.2], [0.2, 0.3], [0.3, 0.4])
    with pytest.raises(ValueError, match="X = 'y': not a column of .*summary.csv; allowed: x, k, ultimate_p50"):
        compare_series([folder], ["lab"], x="y")
    with RunFolder(tmp_path / "t", "tail").open(command=["hovercraft-mc", "tail"]) as run:
        run.write_table("summary.csv", rows)
    with pytest.raises(
        RunFolderError, match="t: a tail run folder; allowed is the --out folder of hovercraft-mc sweep"
    ):
        compare_series([tmp_path / "t"], ["lab"], x="x")
