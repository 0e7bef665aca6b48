"""``hovercraft-mc replay``: its files (meta.json: kind, command, the log's and the study's SHA-256,
the provenance), verdict and variant table in a fresh float32 process, ``--vary none`` is the
study's own variant alone, ``--offset`` moves the reference, and a bad log or option exits 2
with one line and writes nothing."""

import csv
import hashlib
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from hovercraft_jax.analyses.replay import CSV_COLUMNS, ReplayOptions, replay
from hovercraft_jax.cli import main
from hovercraft_jax.study.flightlog import read_log, write_log
from hovercraft_jax.study.run_folder import load_run

# the study and shapes of tests/analyses/test_replay.py (64 vehicles, 500 rows): one compilation
from ..analyses.test_replay import ROWS, on_circle, study_file, tiny_study, write_flight


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


@pytest.mark.slow
def test_replay_quick_in_float32_writes_its_files_and_the_variants(tmp_path):
    # as a user runs it: a fresh process in the default float32 mode, --quick (16 vehicles)
    study = study_file(tmp_path)
    log = write_flight(tmp_path / "own.csv", 1.0, 1)
    out = tmp_path / "out"
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    cmd = [sys.executable, "-m", "hovercraft_jax.cli", "replay", str(log), "--study", str(study), "--quick"]
    proc = subprocess.run([*cmd, "--out", str(out)], capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr and "RuntimeWarning" not in proc.stderr, proc.stderr
    text = proc.stdout
    assert "percentile of the simulated runs'" in text and "Under the 4 assumption variants" in text
    for name in ("replay.json", "replay.csv", "replay_error.png", "replay_switching.png"):
        assert (out / name).stat().st_size > 0, name
    doc = json.loads((out / "replay.json").read_text())
    run = load_run(out)
    assert run.meta.x64 is False and doc["vehicles"] == 16 and doc["cell"] == 0
    # the provenance is the run folder's meta.json (no "meta" in replay.json), with the files read
    assert "meta" not in doc and run.kind == "replay" and run.meta.complete
    assert run.meta.command == ("hovercraft-mc", *cmd[3:], "--out", str(out))
    inputs = run.meta.fields["inputs"]
    assert inputs[str(log)]["sha256"] == hashlib.sha256(log.read_bytes()).hexdigest()
    assert inputs[str(study)]["sha256"] == hashlib.sha256(study.read_bytes()).hexdigest()
    assert run.meta.fields["options"]["vary"] == ["velocity", "lag", "disturbance"]
    assert run.meta.figures == ("replay_error.png", "replay_switching.png")
    assert run.meta.fields["outputs"] == ["replay.json", "replay.csv"]
    # the tiny study has no fan lag (its two lag levels coincide) and a disturbance: 2 x 1 x 2 variants
    got = [(v["velocity"], v["lag"], v["disturbance"], v["own"]) for v in doc["variants"]]
    assert got == [
        ("state", "off", "zero", False),
        ("state", "off", "fitted", False),
        ("fd", "off", "zero", False),
        ("fd", "off", "fitted", True),
    ]
    assert doc["correction"] == {
        "method": "bonferroni",
        "comparisons": 4,
        "typical_range": [1.25, 98.75],
        "uncorrected_range": [5.0, 95.0],
    }
    assert len(doc["coinciding"]) == 1 and doc["coinciding"][0].startswith("fan lag")
    own = doc["variants"][3]
    # the top level is the study's own variant by the single-comparison rule
    assert own["error_percentile"] == doc["verdict"]["error_percentile"]
    assert own["typical_uncorrected"] == doc["verdict"]["typical"]
    for v in doc["variants"]:
        lo, hi = v["typical_range"]
        inside = v["inside_fraction"] >= 0.5
        assert v["typical"] == (lo <= v["error_percentile"] <= hi and lo <= v["switching_percentile"] <= hi and inside)
    table = [line.split() for line in text.splitlines()]
    for v in doc["variants"]:  # one printed row per variant: its settings, percentiles and verdict
        cells = ["*"] * v["own"] + [v["velocity"], "off", v["disturbance"]]
        (row,) = [t for t in table if t[: len(cells)] == cells]
        assert f"{v['error_percentile']:.5g}" in row and f"{v['switching_percentile']:.5g}" in row
        assert " ".join(row).endswith(
            ("typical" if v["typical"] else "NOT typical")
            + " "
            + ("typical" if v["typical_uncorrected"] else "NOT typical")
        )
    rows = _rows(out / "replay.csv")
    assert len(rows) == ROWS and tuple(rows[0]) == CSV_COLUMNS
    q = np.asarray([[float(r[f"p{p}"]) for p in (5, 25, 50, 75, 95)] for r in rows])
    assert np.all(np.diff(q, axis=1) >= 0)  # the quantiles are ordered at every sample
    inside = np.asarray([int(r["inside"]) for r in rows], bool)
    e = np.asarray([float(r["log_error"]) for r in rows])
    np.testing.assert_array_equal(inside, (e >= q[:, 0]) & (e <= q[:, 4]))


def test_the_study_s_own_variant_alone_is_today_s_replay(tmp_path, capsys):
    # --vary none: one comparison, the uncorrected rule, no table; the numbers are the own variant's
    study = study_file(tmp_path)
    log = write_flight(tmp_path / "own.csv", 1.0, 1)
    out = tmp_path / "out"
    assert main(["replay", str(log), "--study", str(study), "--vary", "none", "--no-figures", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Verdict: typical of the model" in text and "assumption variants" not in text
    doc = json.loads((out / "replay.json").read_text())
    want = replay(read_log(log), tiny_study(), ReplayOptions(vary=())).comparison.verdict
    assert doc["verdict"]["typical"] is True and doc["vary"] == []
    assert load_run(out).meta.fields["options"]["vary"] == []
    assert doc["verdict"]["error_percentile"] == want.error_percentile
    assert doc["verdict"]["switching_percentile"] == want.switching_percentile
    assert doc["correction"]["comparisons"] == 1 and doc["correction"]["typical_range"] == [5.0, 95.0]
    (v,) = doc["variants"]
    assert v["own"] and v["typical"] == v["typical_uncorrected"] == doc["verdict"]["typical"]


def test_offset_says_where_on_the_reference_the_log_starts(tmp_path, capsys):
    # a log flown exactly on the reference from its t = 3 s, fans idle
    study = study_file(tmp_path)
    t = np.arange(ROWS) * 0.04
    p = on_circle(t + 3.0)
    write_log(tmp_path / "ref.csv", t, np.column_stack([p, np.zeros(ROWS)]), np.zeros((ROWS, 2)))
    base = ["replay", str(tmp_path / "ref.csv"), "--study", str(study), "--no-figures", "--vary", "none"]
    assert main([*base, "--offset", "3", "--out", str(tmp_path / "a")]) == 0
    assert main([*base, "--out", str(tmp_path / "b")]) == 0
    capsys.readouterr()
    on = np.asarray([float(r["log_error"]) for r in _rows(tmp_path / "a" / "replay.csv")])
    off = np.asarray([float(r["log_error"]) for r in _rows(tmp_path / "b" / "replay.csv")])
    np.testing.assert_allclose(on, 0.0, atol=1e-6)
    # without the offset the log leads the reference by 3 s of arc: a chord 2 R sin(w 3 / 2)
    np.testing.assert_allclose(off, 2 * 1.5 * np.sin(0.5 / 1.5 * 3.0 / 2), rtol=1e-5)
    assert json.loads((tmp_path / "a" / "replay.json").read_text())["start_s"] == 3.0


def _bad_command(tmp_path):
    text = (tmp_path / "own.csv").read_text().splitlines()
    text[3] = text[3].rsplit(",", 2)[0] + ",2,0"
    (tmp_path / "bad.csv").write_text("\n".join(text) + "\n")
    return "bad.csv", [], r"bad\.csv: row 4: cs = 2: allowed is -1, 0 or 1"


def _slow_period(tmp_path):
    write_log(tmp_path / "bad.csv", np.arange(300) * 0.05, np.zeros((300, 3)), np.zeros((300, 2)))
    return "bad.csv", [], r"bad\.csv: row 2: period 0\.05 s: allowed is the study's run\.Ts = 0\.04 s"


def _segment(tmp_path):
    return "own.csv", ["--segment", "1"], r"own\.csv: --segment = 1: allowed is 0 to 0"


def _vehicles(tmp_path):
    return "own.csv", ["--vehicles", "1"], r"--vehicles = 1: allowed is an integer >= 2"


def _vary(tmp_path):
    return "own.csv", ["--vary", "lag,fans"], r"--vary = lag,fans: allowed is a comma-separated subset of velocity"


@pytest.mark.parametrize("case", [_bad_command, _slow_period, _segment, _vehicles, _vary])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, case):
    study = study_file(tmp_path)
    write_flight(tmp_path / "own.csv", 1.0, 1)
    name, extra, message = case(tmp_path)
    out = tmp_path / "out"
    assert main(["replay", str(tmp_path / name), "--study", str(study), "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("hovercraft-mc replay: error: "), err
    assert re.search(message, lines[0]), lines[0]
    assert not out.exists()
