"""``hovercraft-mc tune``: tuned.toml round-trips through ``sweep`` (which ignores the analysis
tables in one line), the Pareto front's files, and bad ``[tune]`` tables exit 2 with one line."""

import csv
import json
import subprocess
import sys
import tomllib

import pytest

from hovercraft_jax.cli import main

from ..analyses.test_tune import STUDY as TINY

# the shapes of tests/analyses/test_tune.py (3 candidates x 6 vehicles): the compiled batch is shared
STUDY = (
    TINY
    + """
[worstcase]
population = 4

[tune]
gains = ["lam", "lam_theta"]
bounds.lam_theta = [2.0, 12.0]
budget = 5
population = 3
min_converged = 0.5
vehicles = 6
validation_vehicles = 6
pareto_r0 = [0.1, 0.4]

[tune.quick]
budget = 3
"""
)


@pytest.fixture()
def study(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(STUDY)
    return path


def test_tuned_toml_round_trips_through_sweep(tmp_path, study, capsys):
    out = tmp_path / "t"
    assert main(["tune", str(study), "--out", str(out), "--no-figures"]) == 0
    err = capsys.readouterr().err
    assert "generation 1: best" in err and "ETA" in err
    tuned = tomllib.loads((out / "tuned.toml").read_text())
    assert "tune" not in tuned and "worstcase" not in tuned
    meta = json.loads((out / "meta.json").read_text())
    gains = meta["tune"]["tuned"]["gains"]
    assert tuned["scenario"]["gains.lam"] == gains["lam"] and tuned["scenario"]["gains.lam_theta"] == gains["lam_theta"]
    assert meta["tune"]["evaluations"] == 5 and meta["validation_seed"] != meta["seed"]
    cands = list(csv.DictReader((out / "candidates.csv").open()))
    assert len(cands) == 5 and [c["generation"] for c in cands] == ["0", "0", "0", "1", "1"]
    assert float(cands[0]["gains.lam"]) == 1.0 and float(cands[0]["gains.lam_theta"]) == 6.0  # the nominal gains
    val = list(csv.DictReader((out / "validation.csv").open()))
    assert [(v["gains"], v["cell"]) for v in val] == [
        ("default", "0"),
        ("default", "1"),
        ("tuned", "0"),
        ("tuned", "1"),
    ]
    assert all(float(v["ci_low"]) <= float(v["value"]) for v in val)

    swept = tmp_path / "s"
    assert main(["sweep", str(out / "tuned.toml"), "--out", str(swept), "--no-figures"]) == 0
    assert "ignores" not in capsys.readouterr().err
    stored = tomllib.loads((swept / "study.toml").read_text())
    assert stored["scenario"]["gains.lam"] == gains["lam"] and stored["study"]["converge_bound"] == 0.5
    assert len((swept / "summary.csv").read_text().splitlines()) == 3

    again = tmp_path / "s2"  # the original study: sweep ignores its analysis tables, in one line
    assert main(["sweep", str(study), "--out", str(again), "--no-figures"]) == 0
    notes = [line for line in capsys.readouterr().err.splitlines() if "ignores" in line]
    assert notes == [
        f"note: {study}: sweep ignores [worstcase], [tune] (read by hovercraft-mc worst-case, hovercraft-mc tune)"
    ]


def test_pareto_front_files(tmp_path, study):
    out = tmp_path / "p"
    assert main(["tune", str(study), "--out", str(out), "--pareto", "--quick"]) == 0
    rows = list(csv.DictReader((out / "pareto.csv").open()))
    assert [float(r["r0"]) for r in rows] == [0.1, 0.4] and all(r["evaluations"] == "3" for r in rows)
    assert (out / "pareto.png").stat().st_size > 1000
    assert {r["r0"] for r in csv.DictReader((out / "candidates.csv").open())} == {"0.1", "0.4"}


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (("budget = 5", "budget = 0"), "tune.budget = 0: allowed is an integer >= 1"),
        (("bounds.lam_theta = [2.0, 12.0]", "bounds.lam_theta = [12.0, 2.0]"), "tune.bounds.lam_theta = [12.0, 2.0]"),
        (('gains = ["lam", "lam_theta"]', 'gains = ["lam", "mu"]'), "tune.gains = ['lam', 'mu']: allowed is"),
        (("min_converged = 0.5", "objective = 'p90'"), "tune.objective = 'p90': allowed is one of 'ultimate_p90'"),
    ],
)
def test_bad_tune_table_exits_2_with_one_line(tmp_path, edit, needle, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(STUDY.replace(*edit))
    out = tmp_path / "o"
    assert main(["tune", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{path}: {needle}" in err[0]
    assert not out.exists()


def test_bad_budget_option_exits_2_in_a_fresh_process(tmp_path, study):
    proc = subprocess.run(
        [sys.executable, "-m", "hovercraft_jax.cli", "tune", str(study), "--budget", "0", "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert (
        proc.returncode == 2
        and proc.stderr.strip() == "hovercraft-mc tune: error: --budget = 0: allowed is an integer >= 1"
    )


def test_dry_run_estimates_the_search_and_writes_nothing(tmp_path, study, capsys):
    out = tmp_path / "dry"
    assert main(["tune", str(study), "--out", str(out), "--dry-run"]) == 0
    err = capsys.readouterr().err
    # 2 generations of 3 candidates x 6 vehicles x (50 + 50 samples) + the validation batch (3 x 6 x 100)
    assert "tuning over 2 cells x 6 vehicles" in err and "(5,400 vehicle-samples)" in err and "estimate: wall" in err
    assert not out.exists()
