"""Reliability: every bad input stops before computing with one line and exit 2,
no run loses finished work (signals, SIGKILL, full disk), results are reproducible
(`verify`, float32 vs float64).

One small study (5 cells) serves every test; the in-process runs share one compiled
function, the subprocess runs share a persistent compilation cache.
"""

import csv
import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import hovercraft_jax.cli.common as cli_common
import hovercraft_jax.util.io as hio
from hovercraft_jax.cli import main
from hovercraft_jax.study import store

STUDY = """\
[study]
name = "rel"
seed = 5
vehicles = 800
chunk = 200
duration = 12.0
transient = 6.0

[scenario]
noise.level = 0.02
disturbance.level = 0.02

[sweep]
"reference.radius" = [1.0, 1.5, 2.0, 3.0, 4.0]
"""
N_CELLS = 5

#: float32 and float64 runs draw different random numbers (uniform draws take 32 or 64
#: random bits), so their quantiles differ by Monte Carlo sampling error, not rounding.
#: Measured on this study (800 vehicles per cell, 5 cells): |p50 diff| <= 1.8 %,
#: |p90 diff| <= 3.5 % of the float64 value.  The bootstrap standard error of one run's
#: estimate is 0.8-1.2 % (p50) and 1.1-1.6 % (p90, 4 % in the R = 1 m cell), so the
#: difference of two independent runs has sigma ~ 1.4 % (p50) and ~ 2.1 % (p90): the
#: tolerances below are ~3.5-4 sigma.  (Within one precision results are bit-identical.)
F32_F64_REL_TOL = {"ultimate_p50": 0.05, "ultimate_p90": 0.08}


def _env(cache):
    env = dict(os.environ)
    env["JAX_COMPILATION_CACHE_DIR"] = str(cache)
    env["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"  # also the reference checks' small ops
    env["JAX_NUMPY_DTYPE_PROMOTION"] = "strict"  # the subprocess runs are strict too
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _cli(*args):
    return [sys.executable, "-m", "hovercraft_jax.cli", *map(str, args)]


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("rel")
    (d / "study.toml").write_text(STUDY)
    return d


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    return _env(tmp_path_factory.mktemp("jax-cache"))


SUBPROCESS_BAD = {
    "nan": ("nan-level", "scenario.noise.level"),
    "toml": ("malformed-toml", "line 3"),
    "unknown": ("unknown-scenario-key", "did you mean"),
}


@pytest.fixture(scope="module")
def background(work, env):
    """Subprocesses started early so that they run while the in-process reference compiles:
    the uninterrupted float32 run, and a few bad inputs."""
    procs = {
        "f32": subprocess.Popen(
            _cli("sweep", work / "study.toml", "--out", work / "f32", "--no-figures"),
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
    }
    for name, (case, _) in SUBPROCESS_BAD.items():
        (work / f"{name}.toml").write_text(BAD_STUDIES[case][0])
        procs[name] = subprocess.Popen(
            _cli("sweep", work / f"{name}.toml", "--out", work / f"out_{name}"),
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
    yield procs
    for p in procs.values():
        if p.poll() is None:
            p.kill()
            p.communicate()


@pytest.fixture(scope="module")
def f32_ref(work, background):
    """An uninterrupted float32 run (subprocess: the tests' own process runs in float64)."""
    p = background["f32"]
    _, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    return work / "f32"


@pytest.fixture(scope="module")
def ref(work):
    """An uninterrupted float64 run (in-process, strict promotion from conftest)."""
    out = work / "ref"
    assert main(["sweep", str(work / "study.toml"), "--out", str(out), "--x64", "--no-figures"]) == 0
    return out


def _listing(d):
    return sorted((str(p.relative_to(d)), p.stat().st_mtime_ns) for p in d.rglob("*")) if d.exists() else None


def _no_tmp(d):
    return not [p for p in d.rglob("*.tmp")]


# ----------------------------------------------------------------------------- 1. validation


def _edit(old, new):
    assert old in STUDY, old
    return STUDY.replace(old, new, 1)


def _add(table, line):
    return _edit(f"[{table}]\n", f"[{table}]\n{line}\n")


BAD_STUDIES = {
    "unknown-study-key": (_edit("seed = 5", "sede = 5"), ["study.sede", "did you mean 'study.seed'"]),
    "unknown-scenario-key": (_edit("noise.level", "noise.levle"), ["scenario.noise.levle", "did you mean"]),
    "top-level-study-key": ("vehicles = 10\n" + STUDY, ["vehicles = 10", "study.vehicles"]),
    "unknown-figures-key": (STUDY + "[figures]\nlogx = true\n", ["figures.logx", "did you mean 'figures.log_"]),
    "unknown-quick-key": (STUDY + "[quick]\nvehicls = 3\n", ["quick.vehicls", "quick.vehicles"]),
    "wrong-type-vehicles": (_edit("vehicles = 800", 'vehicles = "800"'), ["study.vehicles", "'800'", "integer"]),
    "float-vehicles": (_edit("vehicles = 800", "vehicles = 800.0"), ["study.vehicles", "800.0", "integer"]),
    "nan-level": (_edit("noise.level = 0.02", "noise.level = nan"), ["scenario.noise.level", "nan", "finite"]),
    "inf-duration": (_edit("duration = 12.0", "duration = inf"), ["study.duration", "inf", "finite"]),
    "negative-mass": (_add("scenario", "vehicle.m = -0.8"), ["scenario.vehicle.m", "-0.8", "> 0"]),
    "zero-inertia": (_add("scenario", "vehicle.J = 0.0"), ["scenario.vehicle.J", "0.0", "> 0"]),
    "inf-thrust": (_add("scenario", "vehicle.F_fwd = -inf"), ["scenario.vehicle.F_fwd", "-inf", "finite"]),
    "zero-Ts": (_add("scenario", "run.Ts = 0.0"), ["scenario.run.Ts", "> 0"]),
    "Ts-not-dividing": (_add("scenario", "run.Ts = 0.035"), ["scenario.run.Ts", "0.035", "divides"]),
    "zero-substeps": (_add("scenario", "run.substeps = 0"), ["scenario.run.substeps", "[1, 1000]"]),
    "float-substeps": (_add("scenario", "run.substeps = 2.5"), ["scenario.run.substeps", "2.5", "integer"]),
    "negative-duration": (_edit("duration = 12.0", "duration = -12.0"), ["study.duration", "-12.0", "> 0"]),
    "zero-vehicles": (_edit("vehicles = 800", "vehicles = 0"), ["study.vehicles", "= 0", "[1, "]),
    "transient-ge-duration": (
        _edit("transient = 6.0", "transient = 12.0"),
        ["study.transient", "12.0", "< study.duration"],
    ),
    "empty-axis": (_edit("[1.0, 1.5, 2.0, 3.0, 4.0]", "[]"), ["sweep.reference.radius", "non-empty"]),
    "scalar-axis": (_edit("[1.0, 1.5, 2.0, 3.0, 4.0]", "2.0"), ["sweep.reference.radius", "list"]),
    "non-monotone-axis": (
        _edit("[1.0, 1.5, 2.0, 3.0, 4.0]", "[1.0, 3.0, 2.0]"),
        ["sweep.reference.radius", "monotone"],
    ),
    "repeated-axis": (_edit("[1.0, 1.5, 2.0, 3.0, 4.0]", "[1.0, 1.0]"), ["sweep.reference.radius", "monotone"]),
    "nan-in-axis": (_edit("[1.0, 1.5, 2.0, 3.0, 4.0]", "[1.0, nan]"), ["sweep.reference.radius", "nan", "finite"]),
    "negative-level-axis": (
        _edit('"reference.radius" = [1.0, 1.5, 2.0, 3.0, 4.0]', "level = [-0.1, 0.1]"),
        ["sweep.level", "-0.1", ">= 0"],
    ),
    "negative-noise": (_edit("noise.level = 0.02", "noise.level = -0.02"), ["scenario.noise.level", ">= 0"]),
    "level-and-noise-level": (
        _edit('"reference.radius" = [1.0, 1.5, 2.0, 3.0, 4.0]', "level = [0.01, 0.1]"),
        ["scenario.noise.level", "sweep.level"],
    ),
    "zero-f_r": (
        _add("scenario", 'reference.kind = "lissajous"\nvehicle.b_lin = 0.0'),
        ["reference", "lissajous", "vehicle.b_lin = 0.0", "||f_r||", "t = 0 s"],
    ),
    "zip-lengths": (
        _edit("seed = 5", 'seed = 5\nsweep_mode = "zip"') + '"reference.speed" = [0.5, 0.6]\n',
        ["study.sweep_mode", "same length"],
    ),
    "figures-x-not-swept": (STUDY + '[figures]\nx = "reference.speed"\n', ["figures.x", "reference.speed"]),
    "figure-cell-out-of-range": (STUDY + "[figures]\npaths = [7]\n", ["figures.paths", "< 5"]),
    "name-with-slash": (_edit('name = "rel"', 'name = "../rel"'), ["study.name", "../rel"]),
    "bad-choice": (_add("scenario", 'run.velocity = "gps"'), ["scenario.run.velocity", "'gps'", "'state', 'fd'"]),
    "malformed-toml": (_edit("seed = 5", "seed = = 5"), ["malformed TOML", "line 3"]),
}


@pytest.mark.parametrize("case", list(BAD_STUDIES))
def test_bad_study_exits_2_naming_the_key_and_writes_nothing(tmp_path, capsys, case):
    text, needles = BAD_STUDIES[case]
    study = tmp_path / "bad.toml"
    study.write_text(text)
    out = tmp_path / "out"
    assert main(["sweep", str(study), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert str(study) in err, err
    for needle in needles:
        assert needle in err, (needle, err)
    assert not out.exists()


def _cli_cases(work, ref):
    """(argv, needle, folder whose contents must not change) for bad command-line input."""
    s = work / "study.toml"
    empty = work / "empty"
    empty.mkdir(exist_ok=True)
    a_file = work / "a_file"
    a_file.write_text("x")
    other = work / "other.toml"
    other.write_text(_edit("seed = 5", "seed = 6"))
    return {
        "vehicles-0": (["sweep", s, "--out", work / "o1", "--vehicles", "0"], "--vehicles = 0", None),
        "chunk-negative": (["sweep", s, "--out", work / "o1", "--chunk", "-5"], "--chunk = -5", None),
        "seed-negative": (["sweep", s, "--out", work / "o1", "--seed", "-1"], "--seed = -1", None),
        "missing-study": (["sweep", work / "nope.toml", "--out", work / "o1"], "nope.toml: no such file", None),
        "study-is-folder": (["sweep", work, "--out", work / "o1"], "is a folder", None),
        "out-not-empty": (["sweep", s, "--out", ref], "not empty", ref),
        "out-is-file": (["sweep", s, "--out", a_file], "not a folder", None),
        "out-under-file": (["sweep", s, "--out", a_file / "sub"], "not a folder", None),
        "resume-nothing": (["sweep", s, "--out", empty, "--resume"], "nothing to --resume", empty),
        "resume-and-force": (["sweep", s, "--out", ref, "--resume", "--force"], "--resume and --force", ref),
        "resume-other-study": (["sweep", other, "--out", ref, "--resume", "--x64"], "different study", ref),
        "resume-other-precision": (["sweep", s, "--out", ref, "--resume"], "--x64 = False", ref),
        "verify-no-meta": (["verify", empty], "meta.json: no such file", empty),
        "verify-cells-0": (["verify", ref, "--cells", "0"], "--cells = 0", ref),
    }


CLI_CASES = [
    "vehicles-0",
    "chunk-negative",
    "seed-negative",
    "missing-study",
    "study-is-folder",
    "out-not-empty",
    "out-is-file",
    "out-under-file",
    "resume-nothing",
    "resume-and-force",
    "resume-other-study",
    "resume-other-precision",
    "verify-no-meta",
    "verify-cells-0",
]


@pytest.mark.parametrize("case", CLI_CASES)
def test_bad_command_line_exits_2_and_changes_nothing(work, ref, capsys, case):
    argv, needle, keep = _cli_cases(work, ref)[case]
    before = _listing(keep) if keep else None
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err, err
    assert not (work / "o1").exists()
    if keep:
        assert _listing(keep) == before


def test_unwritable_out_folder_exits_2(work, tmp_path, capsys, monkeypatch):
    # as root every folder passes os.access, so simulate a read-only parent
    monkeypatch.setattr(cli_common.os, "access", lambda path, mode: Path(path) != tmp_path)
    out = tmp_path / "new"
    assert main(["sweep", str(work / "study.toml"), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--out" in err and "is not writable" in err, err
    assert not out.exists()


@pytest.mark.slow
def test_bad_input_in_a_subprocess_is_one_line_without_traceback(work, background):
    for name, (_, needle) in SUBPROCESS_BAD.items():
        p = background[name]
        _, err = p.communicate(timeout=120)
        assert p.returncode == 2, err
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
        assert needle in err and f"{name}.toml" in err, err
        assert not (work / f"out_{name}").exists()


def test_d_infeasible_reference_warns_with_margin_and_runs(tmp_path, capsys):
    study = tmp_path / "edge.toml"
    study.write_text(_edit("[1.0, 1.5, 2.0, 3.0, 4.0]", "[0.5]"))
    assert main(["sweep", str(study), "--out", str(tmp_path / "o"), "--x64", "--no-figures"]) == 0
    err = capsys.readouterr().err
    assert "cell 0 (reference.radius = 0.5): the reference is not D-feasible (margin -" in err
    assert str(study) in err


def test_divergence_is_counted_per_cell_in_meta_and_reported(tmp_path, capsys):
    study = tmp_path / "cap.toml"
    # starts up to 0.5 m off: with cap = 0.3 m some vehicles count as diverged at once
    study.write_text(
        _edit("[1.0, 1.5, 2.0, 3.0, 4.0]", "[2.0]").replace("transient = 6.0", "transient = 6.0\ncap = 0.3")
    )
    out = tmp_path / "o"
    assert main(["sweep", str(study), "--out", str(out), "--x64", "--no-figures"]) == 0
    health = json.loads((out / "meta.json").read_text())["health"]["0"]
    row = next(csv.DictReader((out / "summary.csv").read_text().splitlines()))
    assert 0 < health["diverged"] < 800 and health["nonfinite_metrics"] == 0
    assert float(row["diverged_frac"]) == health["diverged"] / 800
    captured = capsys.readouterr()
    assert f"cell 0 (reference.radius = 2.0): {health['diverged']}/800 vehicles diverged" in captured.err
    assert f"{health['diverged']} diverged vehicle(s)" in captured.out


# ----------------------------------------------------------------------------- 2. never lose finished work


def _wait_for(pred, proc, timeout=120.0):
    t0 = time.monotonic()
    while not pred():
        assert proc.poll() is None, "the sweep ended before it could be interrupted"
        assert time.monotonic() - t0 < timeout
        time.sleep(0.01)


def _cells(out):
    return sorted((out / "cells").glob("[0-9]*.npz"))


def _assert_valid(out):
    rows = list(csv.reader((out / "summary.csv").read_text().splitlines()))
    for p in _cells(out):
        with np.load(p) as z:
            assert z["ult"].shape == (800,)
    return len(rows) - 1


@pytest.mark.slow
def test_sigterm_and_sigkill_then_resume_gives_identical_summary(work, f32_ref, env):
    out = work / "killed"
    argv = _cli("sweep", work / "study.toml", "--out", out, "--no-figures")
    # SIGTERM: the current chunk finishes, the cell is abandoned, every file stays valid
    p = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: len(_cells(out)) >= 1, p)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 143, err
    assert "rerun with --resume" in err
    n_term = len(_cells(out))
    assert 1 <= n_term < N_CELLS and _assert_valid(out) == n_term and _no_tmp(out)
    meta = json.loads((out / "meta.json").read_text())
    assert meta["complete"] is False and meta["cells_done"] == n_term and meta["x64"] is False
    # SIGKILL while resuming: no chance to clean up, yet the finished cells are intact
    p = subprocess.Popen([*argv, "--resume"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: len(_cells(out)) > n_term, p)
    p.kill()
    p.communicate(timeout=60)
    n_kill = len(_cells(out))
    assert n_term < n_kill < N_CELLS, "SIGKILL came too late to interrupt the run"
    _assert_valid(out)
    # resume to the end: byte-identical to the uninterrupted run
    done = subprocess.run([*argv, "--resume"], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert (out / "summary.csv").read_bytes() == (f32_ref / "summary.csv").read_bytes()
    with np.load(out / "samples.npz") as a, np.load(f32_ref / "samples.npz") as b:
        assert sorted(a.files) == sorted(b.files)
        for k in a.files:
            assert np.array_equal(a[k], b[k]), k
    assert _no_tmp(out)
    meta = json.loads((out / "meta.json").read_text())
    assert meta["complete"] and set(meta["health"]) == {str(i) for i in range(N_CELLS)}
    assert all(h["vehicles"] == 800 and h["nonfinite_metrics"] == 0 for h in meta["health"].values())
    # and `verify` (float32, strict promotion) confirms a re-run cell of the resumed output
    ver = subprocess.run(_cli("verify", out, "--cells", "1"), env=env, capture_output=True, text=True, timeout=300)
    assert ver.returncode == 0, ver.stdout + ver.stderr
    assert "1/1 re-run cells match exactly (5/5 cells stored, float32, chunk 200)" in ver.stdout


def test_full_disk_fails_cleanly_and_resume_completes(work, ref, monkeypatch, capsys):
    out = work / "full"
    real = store.atomic_write_bytes

    def write_bytes(path, data):
        if Path(path).name != "00002.npz":
            return real(path, data)

        def partial_then_full(tmp):
            with open(tmp, "wb") as fh:
                fh.write(data[: len(data) // 2])  # a partial write, then the disk is full
            raise OSError(errno.ENOSPC, "No space left on device")

        hio.atomic_write_with(path, partial_then_full)

    monkeypatch.setattr(store, "atomic_write_bytes", write_bytes)
    argv = ["sweep", str(work / "study.toml"), "--out", str(out), "--x64", "--no-figures"]
    assert main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len([e for e in err if "error" in e]) == 1
    assert "no space left on device" in err[-1] and "00002.npz" in err[-1] and "--resume" in err[-1]
    assert [p.name for p in _cells(out)] == ["00000.npz", "00001.npz"] and _no_tmp(out)
    for name in ("00000.npz", "00001.npz"):
        with np.load(out / "cells" / name) as a, np.load(ref / "cells" / name) as b:
            assert all(np.array_equal(a[k], b[k]) for k in b.files)
    assert (out / "summary.csv").read_text().splitlines() == (ref / "summary.csv").read_text().splitlines()[:3]
    monkeypatch.setattr(store, "atomic_write_bytes", real)
    assert main([*argv, "--resume"]) == 0
    assert (out / "summary.csv").read_bytes() == (ref / "summary.csv").read_bytes()


def test_atomic_write_keeps_previous_version_on_full_disk(tmp_path):
    target = tmp_path / "f.txt"
    hio.atomic_write_text(target, "old")

    def full(tmp):
        raise OSError(errno.EDQUOT, "Disk quota exceeded")

    with pytest.raises(hio.DiskFullError, match="disk quota exceeded"):
        hio.atomic_write_with(target, full)
    assert target.read_text() == "old" and os.listdir(tmp_path) == ["f.txt"]


def test_force_discards_cells_of_an_earlier_run(work, ref, tmp_path):
    out = tmp_path / "o"
    shutil.copytree(ref, out)
    study = tmp_path / "s.toml"
    study.write_text(_edit("[1.0, 1.5, 2.0, 3.0, 4.0]", "[1.0]").replace("seed = 5", "seed = 9"))
    assert main(["sweep", str(study), "--out", str(out), "--x64", "--no-figures", "--force"]) == 0
    assert [p.name for p in _cells(out)] == ["00000.npz"]
    with np.load(out / "cells" / "00000.npz") as a, np.load(ref / "cells" / "00000.npz") as b:
        assert not np.array_equal(a["ult"], b["ult"])  # seed 9, not the earlier run's seed 5


# ----------------------------------------------------------------------------- 3. reproducibility


def test_verify_passes_on_a_fresh_run(ref, capsys):
    assert main(["verify", str(ref)]) == 0  # default: 2 cells, the first and the last
    out = capsys.readouterr().out
    assert "cell 0 (reference.radius = 1.0): OK" in out and "cell 4 (reference.radius = 4.0): OK" in out
    assert "2/2 re-run cells match exactly (5/5 cells stored, float64, chunk 200)" in out


def test_verify_reports_a_tampered_column(ref, tmp_path, capsys):
    out = tmp_path / "t"
    shutil.copytree(ref, out)
    lines = (out / "summary.csv").read_text().splitlines()
    header = lines[0].split(",")
    row = lines[1].split(",")
    j = header.index("ultimate_p90")
    row[j] = repr(float(row[j]) * (1 + 1e-12))
    (out / "summary.csv").write_text("\n".join([lines[0], ",".join(row), *lines[2:]]) + "\n")
    assert main(["verify", str(out), "--cells", "1"]) == 1
    text = capsys.readouterr().out
    assert "cell 0 (reference.radius = 1.0): MISMATCH" in text and "ultimate_p90: stored" in text
    assert "ultimate_p50" not in text and "MISMATCH in cell(s) 0" in text


@pytest.mark.slow
def test_float32_agrees_with_float64(f32_ref, ref):
    assert json.loads((f32_ref / "meta.json").read_text())["x64"] is False
    f32 = list(csv.DictReader((f32_ref / "summary.csv").read_text().splitlines()))
    f64 = list(csv.DictReader((ref / "summary.csv").read_text().splitlines()))
    assert len(f32) == len(f64) == N_CELLS
    for a, b in zip(f32, f64, strict=True):
        assert a["reference.radius"] == b["reference.radius"] and a["diverged_frac"] == b["diverged_frac"] == "0.0"
        for col in ("ultimate_p50", "ultimate_p90"):
            assert abs(float(a[col]) / float(b[col]) - 1) < F32_F64_REL_TOL[col], (col, a[col], b[col])
        assert abs(float(a["d_margin"]) - float(b["d_margin"])) < 1e-5  # the same reference, rounded
