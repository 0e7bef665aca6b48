"""``hovercraft-mc tail``: bad input is one line on stderr, exit status 2, nothing written; ``--dry-run``
estimates and writes nothing."""

import os
import re
import subprocess
import sys

import pytest

from hovercraft_jax.cli import main

STUDY = """
[study]
name = "t"
vehicles = 4
chunk = 4
duration = 2.0
transient = 1.0
[scenario]
reference.kind = "circle"
disturbance.model = "{model}"
disturbance.level = 0.05
"""


@pytest.mark.parametrize(
    ("model", "extra", "needle"),
    [
        ("constant", ["--threshold", "60"], "study.cap"),
        ("constant", ["--threshold", "-1"], "--threshold"),
        ("constant", ["--threshold", "0.2", "--samples", "15"], "--samples"),
        ("constant", ["--threshold", "0.2", "--cells", "3"], "--cells"),
        ("constant", ["--threshold", "0.2", "--max-levels", "0"], "--max-levels"),
        ("piecewise", ["--threshold", "0.2"], "disturbance.model = 'piecewise'"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, model, extra, needle):
    study = tmp_path / "s.toml"
    study.write_text(STUDY.format(model=model))
    out = tmp_path / "out"
    try:
        rc = main(["tail", str(study), "--out", str(out), *extra])
    except SystemExit as stop:  # argparse's own checks
        rc = stop.code
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err, err
    assert not out.exists()


def test_non_empty_output_folder_is_refused(tmp_path, capsys):
    study = tmp_path / "s.toml"
    study.write_text(STUDY.format(model="constant"))
    out = tmp_path / "out"
    out.mkdir()
    (out / "x").write_text("keep")
    assert main(["tail", str(study), "--out", str(out), "--threshold", "0.2"]) == 2
    assert "not empty" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["x"]


@pytest.mark.slow
def test_dry_run_in_the_default_mode_prints_the_estimate_and_writes_nothing(tmp_path):
    """As a user runs it: a fresh process, float32 (the CLI's default); the probes of a subset level
    and of the coverage check (no crude Monte Carlo: its probe is the sweep's, tested there)."""
    study = tmp_path / "s.toml"
    study.write_text(STUDY.format(model="constant") + "run.substeps = 1\n")
    out = tmp_path / "out"
    argv = ["tail", str(study), "--threshold", "0.2", "--samples", "20", "--replicates", "2"]
    argv += ["--coverage-reps", "3", "--crude-vehicles", "0", "--dry-run", "--out", str(out)]
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_")}
    p = subprocess.run([sys.executable, "-m", "hovercraft_jax.cli", *argv], capture_output=True, text=True, env=env)
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    lines = p.stdout.splitlines()
    assert re.match(r".*s\.toml: 1 cells x 2 runs x ~\d levels x 20 samples = ~\d+ simulations", lines[0]), lines
    assert lines[1].startswith("estimate: wall ~ ") and "subset levels" in lines[1] and "peak memory ~" in lines[1]
    assert "coverage repetitions 3 x" in lines[1] and "crude Monte Carlo 0 vehicles per cell" in lines[0], lines
    assert lines[-1] == f"dry run: nothing written to {out}" and not out.exists()


def test_a_run_writes_its_folder_through_the_run_folder(tmp_path, monkeypatch, capsys):
    """The command's wiring, on the hand-made results of tests/analyses/test_tail.py (the analysis
    itself is tested there): meta.json of kind "tail", complete, with the command as typed, the
    plan's fields, the figure and the outputs; tail.json without the provenance; the progress lines."""
    import dataclasses

    import hovercraft_jax.cli.tail as tail_cli
    from hovercraft_jax.study.run_folder import load_run

    from ..analyses.test_tail import _hand_run

    def fake(plan, progress):
        tr = _hand_run(tmp_path)
        r = dataclasses.replace(tr.results[0], cell=0)
        progress.level(0, 1, 2, 0.25, 0.5, 0.4)
        progress.cell(0, r)
        progress.coverage(50, 200)
        return dataclasses.replace(tr, plan=plan, results=(r,))

    monkeypatch.setattr(tail_cli, "run_tail", fake)
    study = tmp_path / "s.toml"
    study.write_text(STUDY.format(model="constant"))
    out = tmp_path / "out"
    argv = ["tail", str(study), "--threshold", "0.3", "0.2", "--samples", "20", "--replicates", "2"]
    argv += ["--coverage-reps", "4", "--crude-vehicles", "8", "--out", str(out)]
    assert main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[:3] == [
        "cell 0 (1/1) run 2/2 level 2: b = 0.2500 m, beta = 0.500, acceptance = 0.40",
        "cell 0 (1/1): 2 runs, 2 levels at most, 80 simulations in 1.5 s; crude Monte Carlo 8 vehicles in 0.2 s",
        "coverage check: 50/200 repetitions",
    ]
    assert lines[-5:] == [f"wrote {out / n}" for n in ("tail.csv", "crude.csv", "tail.json", "tail.png", "meta.json")]
    r = load_run(out)
    assert r.kind == "tail" and r.meta.complete and r.meta.command == ("hovercraft-mc", *argv)
    assert r.meta.figures == ("tail.png",) and r.files == (
        "crude.csv", "study.toml", "tail.csv", "tail.json", "tail.png"
    )  # fmt: skip
    f = r.meta.fields
    assert f["outputs"] == ["study.toml", "tail.csv", "crude.csv", "tail.json"] and f["wall_s"] == 2.0
    assert f["thresholds"] == [0.2, 0.3] and f["replicates"] == 2 and f["crude_vehicles"] == 8
    assert f["options"]["n"] == 20 and f["coverage_reps"] == 4 and f["cells"] == [0] and f["study"] == str(study)
    doc = r.json("tail.json")
    assert doc["thresholds"] == [0.2, 0.3] and doc["crude_vehicles"] == 8 and "jax" not in doc and "x64" not in doc
    assert [c["cell"] for c in doc["cells"]] == [0] and r.study().settings.name == "t"


def test_an_interrupted_run_leaves_its_folder_incomplete(tmp_path, monkeypatch, capsys):
    import hovercraft_jax.cli.tail as tail_cli
    from hovercraft_jax.study.run_folder import load_run

    def stop(*_args, **_kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(tail_cli, "run_tail", stop)
    study = tmp_path / "s.toml"
    study.write_text(STUDY.format(model="constant"))
    out = tmp_path / "out"
    assert main(["tail", str(study), "--threshold", "0.2", "--out", str(out)]) == 130
    r = load_run(out)
    assert r.kind == "tail" and not r.meta.complete and r.meta.finished is None and r.files == ("study.toml",)
