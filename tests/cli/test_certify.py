"""``hovercraft-mc certify``: a ``--quick`` run as a user makes it (a fresh process, float32) writes
certify.json, failing_cells.csv, each level's certificate and certify.png, consistent with one
another; ``--dry-run`` prints the plan and writes nothing; bad input (a grid that is not four
integers, an unknown chart, a study whose cell is not a reduced cell) is one line, exit 2, nothing
written."""

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hovercraft_jax.cli import main
from hovercraft_jax.study import load_run

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "studies" / "certify.toml"
#: the study's own level (noise and disturbance 0.05), then the default fallback levels
LEVELS = [0.05, 0.025, 0.01]


def _width_margin_columns() -> list[str]:
    return [f"{name}_{a}" for name in ("width", "margin") for a in range(4)]


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, subprocess.CompletedProcess]:
    """``hovercraft-mc certify studies/certify.toml --quick`` in a fresh process, in its default mode
    (float32: no JAX_ENABLE_X64; the tests' compilation cache kept, which holds no results)."""
    out = tmp_path_factory.mktemp("certify") / "out"
    keep = ("JAX_COMPILATION_CACHE_DIR", "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS")
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_") or k in keep}
    argv = ["certify", str(STUDY), "--quick", "--out", str(out)]
    proc = subprocess.run(
        [sys.executable, "-m", "hovercraft_jax.cli", *argv], capture_output=True, text=True, env=env, timeout=300
    )
    return out, proc


@pytest.mark.slow
def test_quick_run_in_the_default_mode_writes_consistent_files(quick_run):
    out, proc = quick_run
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr[-3000:]
    for name in ("certify.json", "failing_cells.csv", "certify.png", "study.toml", "meta.json"):
        assert (out / name).is_file(), name
    run = load_run(out)
    assert run.kind == "certify" and run.meta.complete and run.meta.x64 is False
    assert run.meta.figures == ("certify.png",)
    doc = json.loads((out / "certify.json").read_text())
    assert doc["format"] == "hovercraft-certify/1" and len(doc["cells"]) == 1
    cell = doc["cells"][0]
    levels = [lv["level"] for lv in cell["levels"]]
    closed = [lv["level"] for lv in cell["levels"] if lv["certified"]]
    # the study's level first, then each fallback, up to the first that closes
    assert levels == (LEVELS if not closed else LEVELS[: LEVELS.index(closed[0]) + 1]), levels
    assert cell["closes"] == (closed[0] if closed else None)
    assert (cell["interval"] is None) == (not closed)
    assert cell["found_adversary"] is None  # --quick runs no adversary
    rows = list(csv.DictReader((out / "failing_cells.csv").open()))
    for lv in cell["levels"]:
        assert lv["certified"] == (lv["U"] is not None) == (lv["failing_cells"] == 0)
        assert lv["final_cells"] >= lv["start_cells"] > 0 and lv["grid"]["shape"] == [10, 10, 10, 10]
        assert math.isfinite(lv["found_random"]) and lv["found_random"] > 0
        mine = [r for r in rows if float(r["level"]) == lv["level"]]
        assert len(mine) == lv["failing_cells"]
        for r in mine:  # every failing cell's image width and the set's room, per coordinate
            assert all(math.isfinite(float(r[c])) or float(r[c]) == -math.inf for c in _width_margin_columns())
            assert all(float(r[f"width_{a}"]) >= 0 for a in range(4))
            assert 0 <= int(r["exits"]) <= int(r["tries"]) and int(r["tries"]) > 0
        cert_json = out / lv["certificate"]["json"]
        assert cert_json.parent.name == f"cell0-level{lv['level']:g}"
        with np.load(out / lv["certificate"]["npz"]) as z:
            cells, depth = z["cells"], z["depth"]
        assert cells.shape == (lv["final_cells"], 4) and depth.shape == (lv["final_cells"],)
        assert int(np.sum(depth < 0)) == lv["failing_cells"]
        exported = json.loads(cert_json.read_text())
        assert exported["certified"] == lv["certified"] and exported["level"] == lv["level"]
        assert exported["grid"]["shape"] == [10, 10, 10, 10]
    lines = proc.stdout.splitlines()
    assert any(line.startswith("cell 0 level 0.05: ") for line in lines), lines
    assert lines[-1] == f"wrote {out / 'meta.json'}"


def test_dry_run_prints_the_plan_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["certify", str(STUDY), "--quick", "--dry-run", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(f"{STUDY}: 1 cell; grid 10x10x10x10 (state chart"), lines
    assert "check to depth 2 (screening 1)" in lines[0] and "adversary off" in lines[0]
    assert lines[1].startswith("cell 0: reduced cell R = 2 m, v = 0.5 m/s, lambda = beta = 0.75 1/s"), lines
    assert lines[1].endswith("levels 0.05, 0.025, 0.01 (up to the first that closes)"), lines
    assert lines[-1] == f"dry run: nothing written to {out}" and not out.exists()


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--cells", "3,3"], "--cells: expected four integers >= 2"),
        (["--cells", "40,40,40,1"], "--cells: expected four integers >= 2"),
        (["--chart", "polar"], "--chart: 'polar': allowed is one of state, law"),
        (["--chart", "stat"], "did you mean 'state'?"),
        (["--bound", "disc"], "did you mean 'disk'?"),
        (["--levels", "0.02,-1"], "--levels: expected comma-separated numbers > 0"),
        (["--depth", "30"], "--depth = 30: allowed is an integer 0 .. 20"),
        (["--tries", "0"], "--tries: expected an integer >= 1"),
    ],
)
def test_bad_options_are_one_line_and_write_nothing(tmp_path, capsys, extra, needle):
    out = tmp_path / "out"
    try:
        rc = main(["certify", str(STUDY), "--out", str(out), *extra])
    except SystemExit as stop:  # argparse's own checks
        rc = stop.code
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err, err
    assert not out.exists()


def test_a_cell_that_is_not_reduced_is_one_line(tmp_path, capsys):
    """studies/radius.toml's cells have lambda = 1 != beta = 0.75: no reduced cell."""
    out = tmp_path / "out"
    assert main(["certify", str(ROOT / "studies" / "radius.toml"), "--quick", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "radius.toml: cell 0: certify: the reduced cell needs gains.lam" in err, err
    assert not out.exists()


def test_a_non_empty_output_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "x").write_text("keep")
    assert main(["certify", str(STUDY), "--quick", "--out", str(out)]) == 2
    assert "not empty" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["x"]


def test_the_help_states_the_analysis_defaults():
    # --help answers without importing JAX, so it states the defaults as text: they must be the options'
    import argparse

    from hovercraft_jax.analyses.certify import CertifyOptions
    from hovercraft_jax.cli import certify as command

    parser = argparse.ArgumentParser()
    command.add_parser(parser.add_subparsers())
    helps = {a.dest: a.help for a in parser._subparsers._group_actions[0].choices["certify"]._actions}
    opts = CertifyOptions()
    assert f"default {','.join(str(n) for n in opts.cells)})" in helps["cells"]
    assert f"default {opts.check.depth})" in helps["depth"]
    assert f"default {opts.check.verdict_tries})" in helps["tries"]
    assert f"default {opts.check.rounds})" in helps["rounds"]
    assert f"default {','.join(f'{x:g}' for x in opts.levels)})" in helps["levels"]
