"""``hovercraft-mc report``: the command writes one file, refuses to replace one without --force (exit
2, one line), and runs in a fresh process in its default mode."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from hovercraft_jax.cli import main

ROOT = Path(__file__).resolve().parents[2]
RADIUS = ROOT / "results" / "radius"
TUNE = ROOT / "results" / "tune" / "experiment"


def test_report_writes_refuses_and_replaces(tmp_path, capsys):
    out = tmp_path / "r.html"
    assert main(["report", str(RADIUS), str(TUNE), "--out", str(out)]) == 0
    first = out.read_text(encoding="utf-8")
    assert first.count('<section class="run"') == 2
    assert f"wrote {out}" in capsys.readouterr().out
    assert main(["report", str(RADIUS), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists; allowed is a new file, or --force to replace it" in err
    assert out.read_text(encoding="utf-8") == first  # untouched
    assert main(["report", str(RADIUS), "--out", str(out), "--force"]) == 0
    assert out.read_text(encoding="utf-8").count('<section class="run"') == 1


def test_report_of_a_folder_that_is_no_run_is_one_line(tmp_path, capsys):
    assert main(["report", str(tmp_path), "--out", str(tmp_path / "r.html")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "meta.json: no such file" in err
    assert not (tmp_path / "r.html").exists()


@pytest.mark.slow  # a fresh process imports JAX through the study layer: over 10 s on a loaded machine
def test_report_in_a_fresh_process(tmp_path):
    out = tmp_path / "t.html"
    cmd = [sys.executable, "-m", "hovercraft_jax.cli", "report", str(TUNE), "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"wrote {out} (") and out.stat().st_size > 10_000
