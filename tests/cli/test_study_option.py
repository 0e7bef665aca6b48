"""``simulate`` and ``feasibility`` with ``--study STUDY.toml [--cell I]``: the study's cell (reference,
vehicle, plant, gains, levels), validated as ``sweep`` validates it, with its D-feasibility warning."""

import csv
import json
import math

import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax.analyses.trajectory import COLUMNS
from hovercraft_jax.cli import main
from hovercraft_jax.core.params import RunSettings, VehicleParams
from hovercraft_jax.core.reference import Circle
from hovercraft_jax.core.simulate import single_run
from hovercraft_jax.study.build import d_feasibility_warning, reference_margin

PLANT_STUDY = """\
[study]
seed = 5
vehicles = 4
duration = 0.4
transient = 0.2
[scenario]
"vehicle.m" = 0.8
"plant.m" = 1.2
"noise.level" = 0.01
"disturbance.level" = 0.02
"reference.radius" = 0.6
"""
#: two cells (the refusals below happen before any computation)
TWO_CELLS = PLANT_STUDY + '[sweep]\n"gains.k" = [1.0, 2.0]\n'


def _csv(path, dtype):
    """The trajectory CSV's columns (each value's text reads back exactly in the run's dtype)."""
    rows = list(csv.DictReader(path.read_text().splitlines()))
    return {c: np.asarray([r[c] for r in rows], dtype) for c in COLUMNS}


def test_plant_over_the_model_equals_single_run_with_model_bit_for_bit(tmp_path, capsys):
    """Acceptance: ``plant.m = 1.2`` with ``vehicle.m = 0.8`` is ``single_run(vehicle=1.2 kg, model=0.8 kg)``."""
    study = tmp_path / "plant.toml"
    study.write_text(PLANT_STUDY)
    out = tmp_path / "sim"
    assert main(["simulate", "--study", str(study), "--no-figures", "--out", str(out)]) == 0
    got = _csv(out / "trajectory.csv", jnp.result_type(float))
    # the start is the reference's (circle R = 0.6 m, v = 0.5 m/s, phase 0, the model's beta = 0.6/0.8)
    R, v, beta = 0.6, 0.5, 0.6 / 0.8
    start = [R, 0.0, math.atan2(beta * v, -(v**2) / R), 0.0, v, v / R]
    X0 = np.asarray([got[c][0] for c in ("x", "y", "theta", "vx", "vy", "omega")])
    np.testing.assert_allclose(X0, start, rtol=1e-6, atol=1e-7)
    kw = dict(reference=Circle(radius=0.6), X0=X0, seed=5, run=RunSettings(duration=0.4), noise=0.01, disturbance=0.02)
    want = single_run(vehicle=VehicleParams(m=1.2), model=VehicleParams(m=0.8), **kw)
    for c in COLUMNS:
        assert np.array_equal(got[c], want[c]), c
    matched = single_run(vehicle=VehicleParams(m=1.2), **kw)  # the controller knowing the true mass differs
    assert not np.array_equal(matched["x"], want["x"])
    # the sweep's D-feasibility warning for that cell, with the true plant's margin
    margin = reference_margin(Circle(radius=0.6), VehicleParams(m=1.2), duration=0.4)
    warning = d_feasibility_warning(f"{study}: cell 0", margin)
    assert warning is not None and warning in capsys.readouterr().err.splitlines()


def test_feasibility_of_a_study_cell_is_for_its_true_plant(tmp_path, capsys):
    study = tmp_path / "plant.toml"
    study.write_text(PLANT_STUDY)
    assert main(["feasibility", "--study", str(study), "--json"]) == 0
    io = capsys.readouterr()
    res = json.loads(io.out)
    plant = reference_margin(Circle(radius=0.6), VehicleParams(m=1.2), duration=0.4)
    model = reference_margin(Circle(radius=0.6), VehicleParams(m=0.8), duration=0.4)
    assert res["d_feasibility_margin"] == plant and plant < model  # less thrust per kg than the model believes
    assert (res["cell"], res["horizon"], res["for"], res["d_feasible"]) == (0, 0.4, "plant", False)
    assert "warning: " in io.err and "is not D-feasible" in io.err


BAD = '[study]\nduration = 0.4\ntransient = 0.2\n[scenario]\n"vehicle.m" = -1.0\n'


def test_a_bad_study_gives_the_sweeps_one_line_error(tmp_path, capsys):
    study = tmp_path / "bad.toml"
    study.write_text(BAD)
    lines = {}
    for argv in (
        ["sweep", str(study), "--out", str(tmp_path / "a")],
        ["simulate", "--study", str(study), "--out", str(tmp_path / "b")],
        ["feasibility", "--study", str(study)],
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1
        lines[argv[0]] = err[0].split(": error: ", 1)[1]
    assert lines["sweep"] == lines["simulate"] == lines["feasibility"]
    assert lines["sweep"].startswith(f"{study}: scenario.vehicle.m = -1.0: allowed is")
    assert not (tmp_path / "b").exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--cell", "5"], "--cell = 5: allowed is a cell index 0 .. 1"),
        (["simulate", "--radius", "2"], "--radius with --study"),
        (["simulate", "--noise", "0.1", "--duration", "4"], "--duration, --noise with --study"),
        (["feasibility", "--speed", "1"], "--speed with --study"),
        (["feasibility", "--cell", "-1"], "--cell = -1: allowed is a cell index 0 .. 1"),
    ],
)
def test_study_options_refuse_conflicts_and_missing_cells_in_one_line(tmp_path, capsys, argv, message):
    study = tmp_path / "plant.toml"
    study.write_text(TWO_CELLS)
    out = ["--out", str(tmp_path / "o")] if argv[0] == "simulate" else []
    assert main([argv[0], "--study", str(study), *argv[1:], *out]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "o").exists()


def test_cell_without_study_is_refused(capsys):
    assert main(["feasibility", "--radius", "1", "--speed", "0.5", "--cell", "0"]) == 2
    assert "--cell = 0: allowed only with --study" in capsys.readouterr().err
