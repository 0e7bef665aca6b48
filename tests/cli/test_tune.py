"""``hovercraft-mc tune``: tuned.toml round-trips through ``sweep`` (which ignores the analysis
tables in one line), the run folder's meta.json (kind "tune", complete, the command as typed), the
Pareto front's files, and bad ``[tune]`` tables exit 2 with one line."""

import subprocess
import sys
import tomllib

import pytest

from hovercraft_jax.cli import main
from hovercraft_jax.study.run_folder import load_run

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
    argv = ["tune", str(study), "--out", str(out), "--no-figures"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    err = captured.err
    assert "generation 1: best" in err and "ETA" in err
    wrote = ("tuned.toml", "candidates.csv", "validation.csv", "meta.json")
    assert captured.out.splitlines()[-4:] == [f"wrote {out / n}" for n in wrote]
    run = load_run(out)
    assert run.kind == "tune" and run.meta.complete and run.meta.command == ("hovercraft-mc", *argv)
    assert run.meta.figures == () and run.files == ("candidates.csv", "study.toml", "tuned.toml", "validation.csv")
    tuned = tomllib.loads(run.text("tuned.toml"))
    assert "tune" not in tuned and "worstcase" not in tuned
    meta = run.meta.fields
    assert meta["outputs"] == ["study.toml", "tuned.toml", "candidates.csv", "validation.csv"]
    assert meta["options"]["budget"] == 5 and meta["bounds"]["lam_theta"] == [2.0, 12.0] and meta["wall_s"] > 0
    gains = meta["tune"]["tuned"]["gains"]
    assert tuned["scenario"]["gains.lam"] == gains["lam"] and tuned["scenario"]["gains.lam_theta"] == gains["lam_theta"]
    assert meta["tune"]["evaluations"] == 5 and meta["validation_seed"] != meta["seed"]
    cands = run.table("candidates.csv")
    assert len(cands) == 5 and [c["generation"] for c in cands] == ["0", "0", "0", "1", "1"]
    assert float(cands[0]["gains.lam"]) == 1.0 and float(cands[0]["gains.lam_theta"]) == 6.0  # the nominal gains
    val = run.table("validation.csv")
    assert [(v["gains"], v["cell"]) for v in val] == [
        ("default", "0"),
        ("default", "1"),
        ("tuned", "0"),
        ("tuned", "1"),
    ]
    assert all(float(v["ci_low"]) <= float(v["value"]) for v in val)

    swept = tmp_path / "s"
    assert main(["sweep", str(out / "tuned.toml"), "--out", str(swept), "--no-figures"]) == 0
    assert "runs no analysis" not in capsys.readouterr().err
    stored = tomllib.loads((swept / "study.toml").read_text())
    assert stored["scenario"]["gains.lam"] == gains["lam"] and stored["study"]["converge_bound"] == 0.5
    assert len((swept / "summary.csv").read_text().splitlines()) == 3

    again = tmp_path / "s2"  # the original study: sweep checks and ignores its analysis tables, in one line
    assert main(["sweep", str(study), "--out", str(again), "--no-figures"]) == 0
    notes = [line for line in capsys.readouterr().err.splitlines() if "runs no analysis" in line]
    users = "hovercraft-mc worst-case, hovercraft-mc tune"
    assert notes == [f"note: {study}: sweep checks [worstcase], [tune] but runs no analysis (read by {users})"]

    bad = tmp_path / "bad.toml"  # a typo in a table sweep does not run: refused by sweep too, before any work
    bad.write_text(study.read_text().replace("[tune]", "[tune]\nbudgett = 3", 1))
    assert main(["sweep", str(bad), "--out", str(tmp_path / "s3")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"hovercraft-mc sweep: error: {bad}: tune.budgett = 3: unknown key; did you mean 'tune.budget'?"]
    assert not (tmp_path / "s3").exists()


def test_pareto_front_files(tmp_path, study):
    out = tmp_path / "p"
    argv = ["tune", str(study), "--out", str(out), "--pareto", "--quick"]
    assert main(argv) == 0
    run = load_run(out)
    assert run.kind == "tune" and run.meta.complete and run.meta.command == ("hovercraft-mc", *argv)
    assert run.meta.figures == ("pareto.png",) and sorted(run.meta.fields["pareto"]) == ["0.1", "0.4"]
    assert run.meta.fields["outputs"] == ["study.toml", "pareto.csv", "candidates.csv", "validation.csv"]
    rows = run.table("pareto.csv")
    assert [float(r["r0"]) for r in rows] == [0.1, 0.4] and all(r["evaluations"] == "3" for r in rows)
    assert (out / "pareto.png").stat().st_size > 1000
    assert {r["r0"] for r in run.table("candidates.csv")} == {"0.1", "0.4"}
    assert {r["r0"] for r in run.table("validation.csv")} == {"0.1", "0.4"}


def test_a_forced_run_removes_the_files_of_an_earlier_one(tmp_path, study, monkeypatch):
    """--force into the folder of a front: the tuning that replaces it leaves no pareto.csv behind,
    and meta.json stays incomplete when the search is interrupted."""
    import hovercraft_jax.cli.tune as tune_cli

    out = tmp_path / "f"
    out.mkdir()
    for name in ("pareto.csv", "pareto.png", "tiny_tune_search.png", "tuned.toml", "notes.txt"):
        (out / name).write_text("earlier run")

    def stop(*_args, **_kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(tune_cli, "tune", stop)
    assert main(["tune", str(study), "--out", str(out), "--force"]) == 130
    run = load_run(out)
    assert run.kind == "tune" and not run.meta.complete and run.meta.finished is None
    assert run.files == ("notes.txt", "study.toml") and run.meta.fields["options"]["budget"] == 5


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


@pytest.mark.slow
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
