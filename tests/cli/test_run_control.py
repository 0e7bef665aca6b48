"""Controlling long runs: a second SIGINT stops at once, the output folder is probed before
any compile, ``--dry-run`` estimates (its accuracy is measured, not asserted: a wall time depends
on the machine's load), per-chunk progress with the compile time apart, ``worst-case`` states its
defaults, ``--version``."""

import os
import re
import signal
import subprocess
import sys
import time

import jax
import pytest

import hovercraft_jax.cli.common as cli_common
import hovercraft_jax.cli.worst_case as cli_worst_case
from hovercraft_jax.analyses.worstcase.cost import SearchProbe
from hovercraft_jax.cli import main
from hovercraft_jax.study import load_stored_study, parse_study, read_toml, run_study
from hovercraft_jax.util.provenance import package_version

SMALL = """\
[study]
name = "est"
seed = 4
vehicles = 512
chunk = 128
duration = 4.04
transient = 2.0

[scenario]
noise.level = 0.02
disturbance.level = 0.02

[sweep]
"reference.radius" = [1.5, 3.0]
"""


@pytest.fixture
def small(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    return path


def _catches_sigterm(pid):
    """Whether process ``pid`` has its own SIGTERM handler (the sweep installs it with SIGINT's)."""
    with open(f"/proc/{pid}/status") as fh:
        mask = next(int(line.split()[1], 16) for line in fh if line.startswith("SigCgt:"))
    return bool(mask & (1 << (signal.SIGTERM - 1)))


@pytest.mark.slow
def test_second_sigint_stops_at_once_with_130_in_5_of_5_tries(small, tmp_path):
    """Five tiny sweeps; each gets SIGINT twice as soon as its handlers are in place (mostly while
    it compiles the reference checks: the main thread is inside XLA), try 0 once it is compiling
    the chunk function. Each must exit 130 within a second of the second signal, leaving no
    temporary file and, where it wrote one, a valid study.toml."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "JAX_NUMPY_DTYPE_PROMOTION": "strict", "HOVERCRAFT_CPU_DEVICES": "1"}
    argv = [sys.executable, "-m", "hovercraft_jax.cli", "sweep", str(small), "--no-figures", "--out"]
    procs = [
        subprocess.Popen([*argv, str(tmp_path / f"o{k}")], env=env, stderr=subprocess.PIPE, text=True) for k in range(5)
    ]
    try:
        order = [*range(1, 5), 0]
        for k in order:
            p = procs[k]
            t0 = time.monotonic()
            while not _catches_sigterm(p.pid):
                assert p.poll() is None and time.monotonic() - t0 < 60
                time.sleep(0.01)
            if k == 0:
                line = ""
                while "compiling" not in line:
                    line = p.stderr.readline()
                    assert line or p.poll() is None, "the sweep ended before it could be interrupted"
            p.send_signal(signal.SIGINT)
            time.sleep(0.05)
            t0 = time.monotonic()
            p.send_signal(signal.SIGINT)
            p.wait(timeout=10)
            assert time.monotonic() - t0 < 1.0 and p.returncode == 130, (k, p.returncode)
            assert "Traceback" not in p.stderr.read()
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    for k in range(5):
        out = tmp_path / f"o{k}"
        assert not list(tmp_path.rglob(".*.tmp"))
        if (out / "study.toml").exists():
            assert load_stored_study(out).settings.vehicles == 512
    assert (tmp_path / "o0" / "study.toml").exists()  # try 0 was interrupted inside the run


def test_unwritable_out_fails_at_once_with_one_line_and_leaves_nothing(small, tmp_path, capsys, monkeypatch):
    t0 = time.perf_counter()
    assert main(["sweep", str(small), "--out", "/proc/h16-no-such/out"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "cannot write there" in err and "--resume" not in err, err
    assert time.perf_counter() - t0 < 2.0  # before any compile

    def failing_fsync(fd):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(cli_common.os, "fsync", failing_fsync)
    out = tmp_path / "new" / "deep" / "out"
    assert main(["sweep", str(small), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Input/output error" in err, err
    assert not (tmp_path / "new").exists()


def _seconds(text):
    m = re.search(r"wall ~ ([0-9.,]+) (s|min|h)", text)
    assert m, text
    return float(m.group(1).replace(",", "")) * {"s": 1, "min": 60, "h": 3600}[m.group(2)]


def test_dry_run_prints_its_estimate_and_progress_is_per_chunk(small, tmp_path, capsys):
    jax.clear_caches()  # as in a fresh process: the probe compiles
    out = tmp_path / "o"
    assert main(["sweep", str(small), "--out", str(out), "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert "2 cells x 512 vehicles, 4,137 simulated vehicle-seconds" in text, text
    assert "peak memory ~" in text and "disk ~" in text and not out.exists()
    assert _seconds(text) > 0 and "1 compilation(s)" in text, text  # the two cells share one chunk shape
    jax.clear_caches()
    events = []
    res = run_study(parse_study(read_toml(small), str(small)), out, progress=events.append)
    assert res.complete and res.compilations == 1
    chunks = [e for e in events if not e.compiling]
    assert events[0].compiling and len(chunks) >= 8  # 4 chunks per cell, each reported
    first = chunks[0]
    assert first.rate is None and first.eta is None and first.compile_s > 0  # compile apart, no ETA yet
    assert chunks[-1].rate > 0 and chunks[-1].vehicles_done == 1024
    assert len([e for e in events if e.estimate is not None]) == 1


def test_worst_case_without_table_states_its_defaults_and_estimates(small, tmp_path, capsys, monkeypatch):
    # the search's probe as measured (compiling its batches costs seconds: analyses/worstcase/cost.py's
    # counting is what is checked here); the Monte Carlo probe runs (its chunk is the sweep test's)
    sp = SearchProbe(128, 0.01, 1000, 0.05, 2, float("nan"), 3.0, 0.0, draws_s=0.02, trace_s=0.004, trace_compile_s=2.0)
    monkeypatch.setattr(cli_worst_case, "probe_search", lambda study, opts, i: sp)
    out = tmp_path / "wc"
    assert main(["worst-case", str(small), "--out", str(out), "--dry-run"]) == 0
    cap = capsys.readouterr()
    assert "no [worstcase] table: using the defaults population=128, generations=25" in cap.err, cap.err
    assert "search=noise and disturbance (the disturbance alone where noise.level = 0)" in cap.err, cap.err
    assert "estimate: wall ~" in cap.out and "dry run: nothing written" in cap.out and not out.exists()
    # per cell: the seeding draws (1000 at 0.05 s, noise searched: a batch size of its own) and 25 generations
    # of 128 at 0.01 s, a mean of 0.6 s / 26 = 12 ms; 2 traces (its worst, searched noise: one compilation;
    # its own draw's: the probe's); one set of random draws (0.05 s to score, 0.02 s to draw)
    assert "search batches 52 x 12 ms + traces 4 x 4 ms + random constant draws 2 x 70 ms" in cap.out, cap.out
    assert "2 compilation(s) ~ 5.0 s" in cap.out, cap.out  # the seeding batch (3.0 s) and the noise trace (2.0 s)


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"hovercraft-mc {package_version()}"
