"""``hovercraft-mc sensitivity``: a run writes its run
folder (kind "sensitivity": the table, the document, a bar chart per cell and the heat map);
bad input exits 2 with one line."""

import csv
import json

import pytest

from hovercraft_jax.cli import main
from hovercraft_jax.study.run_folder import load_run

STUDY = """
[study]
name = "tiny_sensitivity"
seed = 3
vehicles = 8
chunk = 256
duration = 3.0
transient = 1.0

[scenario]
reference.kind = "circle"
reference.speed = 0.5
noise.level = 0.05
disturbance.level = 0.05
init.offset = 0.3
init.heading = 0.3
spread.gains = 0.2
run.substeps = 1

[sweep]
"reference.radius" = [1.0, 2.0]

[sensitivity]
inputs = ["gains", "disturbance", "start", "noise", "dummy"]
samples = 64
resamples = 49
"""


@pytest.fixture()
def study(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(STUDY)
    return path


def test_a_run_writes_the_run_folder(tmp_path, study, capsys):
    # in process (x64); the journey of tests/cli/test_user_path.py runs it in a fresh float32 process
    out = tmp_path / "s"
    assert main(["sensitivity", str(study), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "2 cells x 5 input groups, N = 64: 448 runs per cell" in err
    assert "cell 2/2: chunk 2/2 (256 runs each)" in err
    run = load_run(out)
    assert run.kind == "sensitivity" and run.meta.complete
    assert {"sensitivity.csv", "sensitivity.json"} <= set(run.files)
    names = {p.rsplit("/", 1)[-1] for p in map(str, run.meta.figures)}
    assert names == {"sensitivity_cell0.png", "sensitivity_cell1.png", "sensitivity_heatmap.png"}
    with open(out / "sensitivity.csv") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == [
        "cell",
        "reference.radius",
        "output",
        "input",
        "S1",
        "S1_ci_low",
        "S1_ci_high",
        "ST",
        "ST_ci_low",
        "ST_ci_high",
        "runs",
    ]
    assert len(rows) == 2 * 3 * 5 and {r["runs"] for r in rows} == {"448"}
    dummy = [r for r in rows if r["input"] == "dummy" and r["ST"] != "nan"]
    assert dummy and all(float(r["ST"]) == 0.0 and float(r["S1"]) == 0.0 for r in dummy)
    doc = json.loads((out / "sensitivity.json").read_text())
    assert doc["inputs"] == ["gains", "disturbance", "start", "noise", "dummy"] and len(doc["cells"]) == 2


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ('inputs = ["vehicle.m"]', "sensitivity.inputs = ['vehicle.m']: 'vehicle.m' is not drawn by the study"),
        ("samples = 100", "sensitivity.samples = 100: allowed is a power of 2"),
        ("resample = 10", "sensitivity.resample = 10: unknown key; did you mean 'sensitivity.resamples'?"),
        ('outputs = ["ultimat"]', "sensitivity.outputs = ['ultimat']: allowed is a list of distinct outputs"),
    ],
    ids=["undrawn", "samples", "typo", "output"],
)
def test_bad_tables_exit_2_with_one_line(tmp_path, capsys, table, message):
    bad = tmp_path / "bad.toml"
    bad.write_text(STUDY.split("[sensitivity]")[0] + "[sensitivity]\n" + table + "\n")
    assert main(["sensitivity", str(bad), "--out", str(tmp_path / "o"), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_bad_samples_option_exits_2(tmp_path, study, capsys):
    assert main(["sensitivity", str(study), "--out", str(tmp_path / "o"), "--samples", "48"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--samples = 48: allowed is a power of 2" in err[0]
