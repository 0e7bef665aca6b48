"""What users run, as they run it: every command in a fresh process in the CLI's default float32
mode, and an own-craft journey from flight logs to the tail.

The journey: two logs of a hidden craft with fan lag (tau = 0.12 s; the example-log script's
craft, flown on other seeds) -> ``calibrate --fit-lag`` on one -> a study that reads the
calibrated vehicle, fan lag, camera noise and fitted disturbance from ``vehicle.toml`` ->
``sweep`` -> ``verify`` -> ``tune`` -> ``worst-case`` -> ``tail`` -> ``sensitivity`` -> ``replay`` of the
held-back log; beside it the commands the journey does not need (``simulate``, ``feasibility``, ``calibrate``
without ``--fit-lag``, ``plot``, every ``--help``, ``check-theorem6 --dry-run``).  Each step must
exit 0, write its files and print no traceback and no ``RuntimeWarning``.  Tiny settings: what is
checked is that the path joins, not the numbers (the other tests check those).  ``bench --quick``
runs its rows in fresh default-mode children of its own (tests/perf/test_bench.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

from hovercraft_jax.study import load_run

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
LOG_SCRIPT = ROOT / "studies" / "logs" / "make_example_log.py"
#: the hidden craft's fan time constant [s] and the 10 % the calibration must recover it within
TAU, TAU_RTOL = 0.12, 0.10
MASS, ARM = "0.8", "0.075"  # what the user weighs and measures (the script's craft: the defaults)

STUDY = """\
[study]
name = "own"
seed = 5
vehicles = 8
chunk = 8
duration = 6.0
transient = 3.0

[scenario]
vehicle.file = "cal/vehicle.toml"
noise.level = "file"
disturbance.vector = "file:log1"
reference.kind = "lissajous"
run.velocity = "fd"
init.offset = 0.05
init.heading = 0.05

[sweep]
reference.speed = [0.3, 0.4]

[tune]
budget = 4
vehicles = 8
validation_vehicles = 8

[worstcase]
population = 4
generations = 1
pieces = 2
sinusoids = 1
random_fixed = 8
"""


@dataclass(frozen=True)
class Step:
    argv: tuple[str, ...]
    returncode: int
    stdout: str
    stderr: str
    wall_s: float


def _env() -> dict[str, str]:
    """A user's environment (no JAX_* or HOVERCRAFT_* setting) but for the tests' compilation cache:
    the steps share compiled programs (every one: no minimum compile time), never results."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_", "HOVERCRAFT_"))}
    env["JAX_COMPILATION_CACHE_DIR"] = os.environ["JAX_COMPILATION_CACHE_DIR"]
    env["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"
    return env


def _run(cwd: Path, env: dict[str, str], *argv: str, python: bool = False) -> Step:
    cmd = [sys.executable, *argv] if python else [sys.executable, "-m", "hovercraft_jax.cli", *argv]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    return Step(tuple(argv), p.returncode, p.stdout, p.stderr, time.perf_counter() - t0)


def _stages() -> list[dict[str, tuple[str, ...]]]:
    """The steps (name -> argv), in stages: a stage's steps need only earlier stages' files."""
    logs = (
        f"import sys; sys.path.insert(0, {str(LOG_SCRIPT.parent)!r}); from make_example_log import example_log; "
        f"[example_log(f'log{{i}}.csv', seed=20 + i, duration=20.0, tau={TAU}) for i in (1, 2)]"
    )
    threshold = ("--threshold", "0.3", "--samples", "20", "--replicates", "2", "--coverage-reps", "0")
    return [
        {"make logs": ("-c", logs)},
        {
            "calibrate --fit-lag": ("calibrate", "log1.csv", "--mass", MASS, "--arm", ARM, "--fit-lag", "--out", "cal"),
            "calibrate": ("calibrate", "log2.csv", "--mass", MASS, "--arm", ARM, "--out", "cal2"),
            "simulate": ("simulate", "--duration", "2", "--out", "sim"),
            "feasibility": ("feasibility", "--radius", "1", "--speed", "0.5"),
            "check-theorem6 --dry-run": ("check-theorem6", "--quick", "--dry-run", "--out", "t6"),
            "--help": ("--help",),
        },
        {"sweep": ("sweep", "own.toml", "--out", "sw")},
        {
            "verify": ("verify", "sw"),
            "tune": ("tune", "own.toml", "--out", "tn"),
            "worst-case": ("worst-case", "own.toml", "--out", "wc"),
            "tail": ("tail", "own.toml", *threshold, "--crude-vehicles", "8", "--out", "tl"),
            "replay": ("replay", "log2.csv", "--study", "own.toml", "--vehicles", "8", "--vary", "lag", "--out", "rp"),
            "simulate --study": ("simulate", "--study", "own.toml", "--cell", "1", "--out", "sim2"),
            "feasibility --study": ("feasibility", "--study", "own.toml", "--json"),
            "plot compare": ("plot", "compare", "cmp.png", "reference.speed", "sw=own"),
            "sensitivity": ("sensitivity", "own.toml", "--samples", "8", "--out", "sn"),
        },
        {"plot worstcase": ("plot", "worstcase", "wc")},
    ]


@pytest.fixture(scope="module")
def journey(tmp_path_factory) -> tuple[Path, dict[str, Step]]:
    """Run every stage, its steps two at a time (the machine's two cores: each step is mostly
    one compiling thread), and return the folder and each step's result."""
    d = tmp_path_factory.mktemp("user")
    env = _env()
    steps: dict[str, Step] = {}
    for i, stage in enumerate(_stages()):
        if i == 2:
            (d / "own.toml").write_text(STUDY)
        with ThreadPoolExecutor(max_workers=2) as pool:
            futures = {n: pool.submit(_run, d, env, *argv, python=n == "make logs") for n, argv in stage.items()}
            steps.update({n: f.result() for n, f in futures.items()})
    return d, steps


#: each step's files (relative to the journey's folder)
FILES = {
    "make logs": ["log1.csv", "log2.csv"],
    "calibrate --fit-lag": ["cal/vehicle.toml", "cal/calibration.json", "cal/pose_log1.png", "cal/meta.json"],
    "sweep": ["sw/summary.csv", "sw/samples.npz", "sw/study.toml", "sw/meta.json"],
    "verify": [],
    "tune": ["tn/tuned.toml", "tn/candidates.csv", "tn/validation.csv", "tn/meta.json"],
    "worst-case": ["wc/worstcase.csv", "wc/history.csv", "wc/meta.json"],
    "tail": ["tl/tail.csv", "tl/crude.csv", "tl/tail.json", "tl/tail.png", "tl/meta.json"],
    "replay": ["rp/replay.json", "rp/replay.csv", "rp/replay_error.png", "rp/meta.json"],
    "calibrate": ["cal2/vehicle.toml", "cal2/calibration.json", "cal2/meta.json"],
    "simulate": ["sim/trajectory.csv", "sim/path.png", "sim/fans.png", "sim/meta.json"],
    "simulate --study": ["sim2/trajectory.csv", "sim2/meta.json"],
    "feasibility": [],
    "feasibility --study": [],
    "plot compare": ["cmp.png"],
    "sensitivity": ["sn/sensitivity.csv", "sn/sensitivity.json", "sn/sensitivity_heatmap.png", "sn/meta.json"],
    "plot worstcase": [],
    "check-theorem6 --dry-run": [],
    "--help": [],
}


@pytest.mark.parametrize("name", list(FILES))
def test_every_step_exits_0_writes_its_files_and_no_traceback_or_runtime_warning(journey, name):
    d, steps = journey
    s = steps[name]
    assert s.returncode == 0, f"{name}: exit {s.returncode}\n{s.stderr[-3000:]}"
    for bad in ("Traceback", "RuntimeWarning", "internal error"):
        assert bad not in s.stderr, f"{name}: {bad} on stderr:\n{s.stderr[-3000:]}"
    missing = [f for f in FILES[name] if not (d / f).is_file() or (d / f).stat().st_size == 0]
    assert not missing, f"{name}: missing {missing}"


def test_the_calibration_finds_the_lag_and_the_run_folder_holds_what_it_fitted(journey):
    d, steps = journey
    cal = tomllib.loads((d / "cal" / "vehicle.toml").read_text())
    tau = cal["actuator"]["tau"]
    assert tau == pytest.approx(TAU, rel=TAU_RTOL), steps["calibrate --fit-lag"].stdout
    resolved = tomllib.loads((d / "sw" / "study.toml").read_text())["scenario"]
    assert resolved["actuator.tau"] == tau and resolved["actuator.delay"] == cal["actuator"]["delay"]
    for name in ("J", "b_lin", "b_rot", "F_fwd", "F_rev"):
        assert resolved[f"vehicle.{name}"] == cal["vehicle"][name], name
    assert resolved["noise.level"] == cal["noise"]["level"] and resolved["noise.weights"] == cal["noise"]["weights"]
    fitted = cal["disturbance"]["log1"]
    assert resolved["disturbance.vector"] == [fitted["dx"], fitted["dy"], fitted["dtheta"]]
    assert "x64" not in " ".join(" ".join(s.argv) for s in steps.values())  # all in the default mode


def test_without_fit_lag_the_vehicle_file_has_ideal_fans(journey):
    d, _ = journey
    cal = tomllib.loads((d / "cal2" / "vehicle.toml").read_text())
    assert "actuator" not in cal and cal["noise"]["level"] > 0


def test_the_held_back_log_is_judged_with_and_without_the_fitted_lag(journey):
    d, _ = journey
    report = json.loads((d / "rp" / "replay.json").read_text())
    assert sorted(v["lag"] for v in report["variants"]) == ["fitted", "off"]
    assert "correction" in report and report["explanation"]


#: the run folder each step writes, and its kind
FOLDERS = {
    "calibrate --fit-lag": ("cal", "calibrate"),
    "calibrate": ("cal2", "calibrate"),
    "simulate": ("sim", "simulate"),
    "simulate --study": ("sim2", "simulate"),
    "sweep": ("sw", "sweep"),
    "tune": ("tn", "tune"),
    "worst-case": ("wc", "worst-case"),
    "tail": ("tl", "tail"),
    "replay": ("rp", "replay"),
    "sensitivity": ("sn", "sensitivity"),
}


@pytest.mark.parametrize("name", list(FOLDERS))
def test_every_run_folder_says_its_kind_the_command_as_typed_and_complete(journey, name):
    d, steps = journey
    folder, kind = FOLDERS[name]
    run = load_run(d / folder)
    meta = run.meta
    assert (run.kind, meta.complete, meta.command) == (kind, True, ("hovercraft-mc", *steps[name].argv))
    assert meta.x64 is False and meta.started <= meta.finished and meta.finished.endswith("Z")
    assert meta.cpu and set(meta.figures) <= set(run.files)
