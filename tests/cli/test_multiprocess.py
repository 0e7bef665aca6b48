"""A multi-process sweep (README.md, "Devices and clusters"): two processes on 127.0.0.1, one CPU
device each, joined by the HOVERCRAFT_COORDINATOR / _NUM_PROCESSES / _PROCESS_ID variables, write
the same summary.csv and samples.npz, byte for byte, as a one-process run (the test's own) of the same
study (a vehicle's numbers do not depend on the device that runs it, nor on the chunk, which the
engine rounds to a multiple of the global device count); bad variables are refused before anything
runs."""

import json
import os
import socket
import subprocess
import sys
import time

import pytest

from hovercraft_jax.cli import main
from hovercraft_jax.cli.processes import PROCESS_VARS, ProcessGroup, process_group

TINY = """\
[study]
name = "mp"
seed = 7
vehicles = 64
chunk = 32
duration = 2.0
transient = 1.0

[scenario]
noise.level = 0.02
disturbance.model = "none"
run.substeps = 1

[sweep]
"reference.radius" = [1.5, 3.0]
"""
#: the three sweeps (run at once) take ~55 CPU-seconds, so >= ~28 s on two idle cores (one RK4
#: step per period and no disturbance compile faster; the noise and the drawn initial states still
#: differ per vehicle); a run still going after this is killed (a shared machine's load has
#: stretched the test to 100 s)
DEADLINE_S = 300


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in (*PROCESS_VARS, "XLA_FLAGS")}
    return {**env, "JAX_PLATFORMS": "cpu", "HOVERCRAFT_CPU_DEVICES": "1", "PYTHONUNBUFFERED": "1", **extra}


@pytest.mark.slow
def test_two_processes_write_what_one_process_writes(tmp_path):
    study = tmp_path / "tiny.toml"
    study.write_text(TINY)
    port = _free_port()
    runs = {
        f"p{i}": _env(
            HOVERCRAFT_COORDINATOR=f"127.0.0.1:{port}", HOVERCRAFT_NUM_PROCESSES="2", HOVERCRAFT_PROCESS_ID=str(i)
        )
        for i in range(2)
    }
    procs = {}
    try:
        for name, env in runs.items():
            with open(tmp_path / f"{name}.log", "w") as log:
                argv = [sys.executable, "-m", "hovercraft_jax.cli", "sweep", str(study), "--no-figures", "--x64"]
                procs[name] = subprocess.Popen(
                    [*argv, "--out", str(tmp_path / name)], env=env, stdout=log, stderr=subprocess.STDOUT
                )
        # the one-process reference runs here (float64, as the tests run), beside the group (this process's devices: a
        # vehicle's numbers do not depend on them)
        assert main(["sweep", str(study), "--no-figures", "--out", str(tmp_path / "one")]) == 0
        t_end = time.monotonic() + DEADLINE_S
        for p in procs.values():
            p.wait(timeout=max(1.0, t_end - time.monotonic()))
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
    logs = {name: (tmp_path / f"{name}.log").read_text() for name in procs}
    for name, p in procs.items():
        assert p.returncode == 0, f"{name}: exit {p.returncode}\n{logs[name][-3000:]}"
    # the group's mesh spans both processes' devices; the reference has one device
    devices = {name: json.loads((tmp_path / name / "meta.json").read_text())["devices"] for name in (*procs, "one")}
    assert devices["p0"] == devices["p1"] == 2
    for f in ("summary.csv", "samples.npz"):
        ref = (tmp_path / "one" / f).read_bytes()
        assert (tmp_path / "p0" / f).read_bytes() == ref, f
        assert (tmp_path / "p1" / f).read_bytes() == ref, f
    assert (tmp_path / "one" / "summary.csv").read_text().count("\n") == 3  # a header and the two cells


GOOD = {"HOVERCRAFT_COORDINATOR": "127.0.0.1:8476", "HOVERCRAFT_NUM_PROCESSES": "2", "HOVERCRAFT_PROCESS_ID": "1"}


def test_the_variables_name_the_group():
    assert process_group({}) is None
    assert process_group(GOOD) == ProcessGroup(coordinator="127.0.0.1:8476", num_processes=2, process_id=1)
    assert process_group({**GOOD, "HOVERCRAFT_COORDINATOR": "[::1]:9000"}).coordinator == "[::1]:9000"


@pytest.mark.parametrize(
    ("change", "says"),
    [
        ({"HOVERCRAFT_NUM_PROCESSES": "two"}, "HOVERCRAFT_NUM_PROCESSES = 'two': allowed is an integer >= 1"),
        ({"HOVERCRAFT_NUM_PROCESSES": "0"}, "HOVERCRAFT_NUM_PROCESSES = '0': allowed is an integer >= 1"),
        ({"HOVERCRAFT_PROCESS_ID": "2"}, "HOVERCRAFT_PROCESS_ID = '2': allowed is an integer 0 .. 1"),
        ({"HOVERCRAFT_PROCESS_ID": "-1"}, "HOVERCRAFT_PROCESS_ID = '-1': allowed is an integer 0 .. 1"),
        ({"HOVERCRAFT_COORDINATOR": "host0"}, "HOVERCRAFT_COORDINATOR = 'host0': allowed is HOST:PORT"),
        ({"HOVERCRAFT_COORDINATOR": "host0:99999"}, "HOVERCRAFT_COORDINATOR = 'host0:99999': allowed is HOST:PORT"),
        ({"HOVERCRAFT_COORDINATOR": None}, "set without HOVERCRAFT_COORDINATOR: allowed is all of"),
        (
            {"HOVERCRAFT_COORDINATOR": None, "HOVERCRAFT_PROCESS_ID": None},
            "HOVERCRAFT_NUM_PROCESSES set without HOVERCRAFT_COORDINATOR, HOVERCRAFT_PROCESS_ID",
        ),
    ],
)
def test_bad_variables_exit_2_with_one_line_and_write_nothing(tmp_path, monkeypatch, capsys, change, says):
    study = tmp_path / "tiny.toml"
    study.write_text(TINY)
    for k, v in {**GOOD, **change}.items():
        if v is None:
            monkeypatch.delenv(k, raising=False)
        else:
            monkeypatch.setenv(k, v)
    assert main(["sweep", str(study), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("hovercraft-mc sweep: error: ") and says in err, err
    assert not (tmp_path / "out").exists()


def test_other_commands_refuse_a_group(monkeypatch, capsys):
    for k, v in GOOD.items():
        monkeypatch.setenv(k, v)
    assert main(["feasibility", "--radius", "2", "--speed", "0.5"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "a multi-process run is made by sweep only" in err, err
