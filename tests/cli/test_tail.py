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
