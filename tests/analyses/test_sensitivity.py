"""The ``sensitivity`` analysis on small hovercraft cells: the point estimates equal SALib's
on the same design outputs, a group nothing reads gets exactly 0, a study with one random group
gives it all the variance, and the indices are consistent within their intervals; the input
groups are the study's draws, one map from names to input columns."""

import numpy as np
import pytest
from SALib.analyze.sobol import first_order, total_order

from hovercraft_jax.analyses.sensitivity import (
    INPUT_GROUPS,
    SensitivityOptions,
    design_outputs,
    design_rows,
    drawn_groups,
    group_mask,
    resolve_groups,
    sensitivity_cell,
    study_groups,
)
from hovercraft_jax.mc import INPUT_COLUMNS, NOISE_COLUMN, PIECE_COLUMN, run_mixed
from hovercraft_jax.mc.draws import UNIFORM_SIZES
from hovercraft_jax.study import parse_study
from hovercraft_jax.study.build import build_cell

SCENARIO = {
    "reference": {"kind": "circle", "speed": 0.5, "radius": 1.5},
    "noise": {"level": 0.05},
    "disturbance": {"level": 0.05, "model": "constant"},
    "spread": {"gains": 0.2, "vehicle": 0.1, "fan_tau": 0.3, "fan_gain": 0.1},
    "actuator": {"tau": 0.05},
    "run": {"substeps": 1},  # one RK4 step per period: a shorter compilation
    "init": {"offset": 0.5, "heading": 0.5},
}
STUDY = {"name": "sens", "seed": 11, "vehicles": 8, "chunk": 1024, "duration": 3.0, "transient": 1.0}


def _study(**scenario):
    return parse_study({"study": STUDY, "scenario": {**SCENARIO, **scenario}}, "sens.toml")


def test_groups_are_the_draws_columns_once_each():
    cols = [c for g in INPUT_GROUPS.values() for c in g]
    assert sorted(cols) == list(range(INPUT_COLUMNS))  # every input column in exactly one group
    # vehicle uniforms come first in VehicleUniforms (8: the 7 parameters, then F_rev/F_fwd)
    assert dict(UNIFORM_SIZES)["vehicle"] == 8 and INPUT_GROUPS["vehicle.m"] == (0,)
    assert INPUT_GROUPS["vehicle.rev_ratio"] == (7,) and INPUT_GROUPS["gains.lam"] == (8,)
    assert INPUT_GROUPS["fan.tau"] == (27,) and INPUT_GROUPS["fan.gain"] == (28, 29)
    assert INPUT_GROUPS["disturbance"] == (*range(13, 21), PIECE_COLUMN) and INPUT_GROUPS["noise"] == (NOISE_COLUMN,)
    assert not group_mask("dummy").any() and group_mask("gains").sum() == 5
    cell = build_cell(_study().cells()[0], _study().settings)
    drawn = drawn_groups(cell)
    assert "vehicle.rev_ratio" not in drawn and {"fan.tau", "fan.gain", "noise", "start", "disturbance"} <= set(drawn)
    assert len(drawn) == 7 + 5 + 5
    quiet = build_cell(_study(noise={"level": 0.0}, actuator={"tau": 0.0}).cells()[0], _study().settings)
    assert "noise" not in drawn_groups(quiet) and "fan.tau" not in drawn_groups(quiet)
    with pytest.raises(ValueError, match="'vehicle.rev_ratio' is not drawn"):
        resolve_groups(["vehicle.rev_ratio"], [cell])
    with pytest.raises(ValueError, match="repeats 'gains.k'"):
        resolve_groups(["gains", "gains.k"], [cell])


def test_design_rows_follow_the_pick_and_freeze_layout():
    a, b, m = design_rows(4, ["noise", "dummy"])
    assert list(a) == [0, 1, 2, 3, 4, 5, 6, 7, 0, 1, 2, 3, 0, 1, 2, 3]
    assert list(b) == [0, 1, 2, 3, 4, 5, 6, 7, 4, 5, 6, 7, 4, 5, 6, 7]
    assert not m[:8].any() and m[8:12, NOISE_COLUMN].all() and m[8:12].sum() == 4 and not m[12:].any()


@pytest.fixture(scope="module")
def cell_result():
    study = _study()
    opts = SensitivityOptions(
        inputs=("vehicle", "gains", "fan", "disturbance", "start", "noise", "dummy"), samples=256, resamples=199
    )
    return study, opts, sensitivity_cell(study, 0, opts, study_groups(study, opts))


def test_point_estimates_equal_salibs_on_the_same_design_outputs(cell_result):
    study, opts, r = cell_result
    cell = build_cell(study.cells()[0], study.settings)
    n, groups = 256, r.groups
    a, b, m = design_rows(n, groups)
    res = run_mixed(cell, seed=study.settings.seed, cell_index=0, a=a, b=b, from_b=m, chunk=1024)
    ys, _ = design_outputs(
        res, n, cap=float(cell.cap), converge_bound=float(study.settings.converge_bound), exceed_quantile=0.9
    )
    checked = 0
    for o, out in enumerate(r.outputs):
        y = ys[out]
        fa, fb, fab = y[:n], y[n : 2 * n], y[2 * n :].reshape(len(groups), n)
        if np.var(np.r_[fa, fb]) == 0:
            continue
        c = np.mean(np.r_[fa, fb])  # SALib's estimators on the outputs centred as scipy centres them
        for g in range(len(groups)):
            s1 = first_order(fa - c, fab[g] - c, fb - c)
            st = total_order(fa - c, fab[g] - c, fb - c)
            assert abs(s1 - r.estimate.first[o, g]) <= 1e-10 and abs(st - r.estimate.total[o, g]) <= 1e-10
            checked += 1
    assert checked >= 2 * len(groups)


def test_dummy_is_exactly_zero_and_indices_are_consistent_within_intervals(cell_result):
    _, _, r = cell_result
    e = r.estimate
    d = r.groups.index("dummy")
    for x in (e.first, e.first_low, e.first_high, e.total, e.total_low, e.total_high):
        assert np.all(x[~e.constant, d] == 0.0)
    for o in np.flatnonzero(~e.constant):
        assert np.sum(e.first_low[o]) <= 1.0
        assert np.all(e.total_high[o] >= e.first_low[o])
        assert np.all((e.first_low[o] <= e.first[o]) & (e.first[o] <= e.first_high[o]))
    assert r.runs == 256 * (len(r.groups) + 2)


def test_the_only_random_group_gets_st_above_095():
    # noise alone: no spreads, no disturbance, a fixed start
    study = _study(
        spread={"gains": 0.0, "vehicle": 0.0, "fan_tau": 0.0, "fan_gain": 0.0},
        disturbance={"level": 0.0, "model": "constant"},
        init={"offset": 0.0, "heading": 0.0},
    )
    opts = SensitivityOptions(inputs=None, outputs=("ultimate",), samples=2048, resamples=99)
    groups = study_groups(study, opts)
    assert groups == ("noise",)
    r = sensitivity_cell(study, 0, opts, groups)
    assert r.estimate.total[0, 0] >= 0.95 and r.estimate.first[0, 0] >= 0.95


def _committed():
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "results" / "sensitivity"
    return sorted(p.parent for p in root.rglob("sensitivity.csv"))


@pytest.mark.parametrize("folder", _committed(), ids=lambda p: p.name)
def test_committed_tables_are_consistent_within_their_intervals(folder):
    import csv
    import json

    doc = json.loads((folder / "sensitivity.json").read_text())
    with open(folder / "sensitivity.csv") as f:
        rows = list(csv.DictReader(f))
    n_groups = len(doc["inputs"])
    for c in doc["cells"]:
        assert c["runs"] == c["samples"] * (n_groups + 2)
        for out, by_input in c["indices"].items():
            if out in c["constant_outputs"]:
                continue
            s1_low = [v["S1_ci_low"] for v in by_input.values()]
            assert sum(s1_low) <= 1.0, (c["cell"], out)  # sum S1 <= 1 within the intervals
            for name, v in by_input.items():
                assert v["ST_ci_high"] >= v["S1_ci_low"], (c["cell"], out, name)  # ST >= S1 within them
            if "dummy" in by_input:
                assert all(by_input["dummy"][k] == 0.0 for k in by_input["dummy"])
    assert len(rows) == len(doc["cells"]) * len(doc["outputs"]) * n_groups
