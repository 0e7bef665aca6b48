"""The cluster options of ``sweep`` and ``check-theorem6`` (``--scheduler``/``--workers``/``--block``):
bad combinations are one line with exit status 2 before any work; ``sweep --workers 2`` in a fresh
process, in its default mode (float32), writes the bytes of a one-process float32 run of the study."""

import hashlib
import json
import os
import re
import subprocess
import sys

import jax
import numpy as np
import pytest

from hovercraft_jax.cli import main
from hovercraft_jax.study import run_study
from hovercraft_jax.study.parse import load_study

STUDY = """
[study]
name = "clc"
seed = 9
vehicles = 40
chunk = 40
duration = 2.0
transient = 1.0

[scenario]
noise.level = 0.02
disturbance.level = 0.02
run.substeps = 1

[sweep]
"reference.radius" = [1.0, 1.5, 2.0, 2.5]
"noise.level" = [0.01, 0.03]
"""


@pytest.mark.parametrize(
    ("options", "expected"),
    [
        (["--workers", "0"], "--workers = 0: allowed is an integer >= 1"),
        (["--workers", "2", "--scheduler", "tcp://h:8786"], "allowed is one of them"),
        (["--block", "8"], "--block = 8: allowed only with --scheduler or --workers"),
        (["--scheduler", "tcp://h"], "--scheduler = 'tcp://h': allowed is [PROTOCOL://]HOST:PORT"),
        (["--workers", "2", "--block", "0"], "--block = 0: allowed is an integer >= 1"),
    ],
)
@pytest.mark.parametrize("command", ["sweep", "check-theorem6"])
def test_bad_cluster_options_are_one_line_and_exit_2(command, options, expected, tmp_path, capsys):
    study = tmp_path / "s.toml"
    study.write_text(STUDY)
    argv = [command, *([str(study)] if command == "sweep" else []), "--out", str(tmp_path / "o"), *options]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err and not (tmp_path / "o").exists()


def test_cluster_options_with_a_process_group_are_refused(tmp_path, capsys, monkeypatch):
    study = tmp_path / "s.toml"
    study.write_text(STUDY)
    monkeypatch.setenv("HOVERCRAFT_COORDINATOR", "localhost:1234")
    monkeypatch.setenv("HOVERCRAFT_NUM_PROCESSES", "1")
    monkeypatch.setenv("HOVERCRAFT_PROCESS_ID", "0")
    monkeypatch.setattr("hovercraft_jax.cli.start_processes", lambda group: None)
    assert main(["sweep", str(study), "--out", str(tmp_path / "o"), "--workers", "2"]) == 2
    assert "--scheduler/--workers with a multi-process run" in capsys.readouterr().err


@pytest.mark.slow
def test_sweep_on_two_local_workers_in_a_fresh_process_writes_the_in_process_bytes(tmp_path):
    pytest.importorskip("distributed")  # the cluster extra
    study = tmp_path / "s.toml"
    study.write_text(STUDY)
    exe = [sys.executable, "-m", "hovercraft_jax.cli"]
    env = {k: v for k, v in os.environ.items() if not k.startswith("HOVERCRAFT_")}
    with jax.enable_x64(False):  # the one-process run, here in float32 (the CLI's default) too
        assert run_study(load_study(study), tmp_path / "one").finished
    cl = subprocess.run(
        [*exe, "sweep", str(study), "--out", str(tmp_path / "cl"), "--no-figures", "--workers", "2", "--block", "16"],
        env=env,
        capture_output=True,
        text=True,
    )
    assert cl.returncode == 0, cl.stderr
    assert re.search(
        r"cluster: local cluster, 2 worker process\(es\) at tcp://\S+ \(2 worker\(s\) connected\)", cl.stderr
    )
    for name in ("summary.csv", "samples.npz"):
        a, b = ((tmp_path / d / name).read_bytes() for d in ("one", "cl"))
        assert hashlib.sha256(a).digest() == hashlib.sha256(b).digest(), name
    meta = json.loads((tmp_path / "cl" / "meta.json").read_text())
    assert meta["x64"] is False and meta["cluster"]["workers"] == 2 and meta["cluster"]["tasks"] == 8 * 3
    assert np.load(tmp_path / "cl" / "samples.npz")["ult"].dtype == np.float32
