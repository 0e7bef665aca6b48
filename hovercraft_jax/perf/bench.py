"""Throughput benchmark: the JAX Monte Carlo engine against the NumPy oracle.

Scenario: the default radius-study cell (circle R = 2 m at v = 0.5 m/s, noise and
constant disturbance of amplitude 0.05 on every component, starts within 0.5 m and
0.5 rad of the reference), run through the real Monte Carlo path
(:func:`hovercraft_jax.mc.run_cell`, streaming metrics, no error trace).

Every configuration is measured in its own child process (``python -m
hovercraft_jax.perf.bench CONFIG-JSON``), so that the float32/float64 switch of JAX (a
global flag) and the device count (``XLA_FLAGS``, read once when JAX starts) can
differ between configurations and each one's peak resident memory
(``getrusage(RUSAGE_SELF).ru_maxrss``) is its own.  :func:`run_benchmark` starts the
children one after another and gathers their results.

A *step* is one vehicle-control-step: one vehicle through one control sample (noise
draw, flat reference, cascade law, Table 2, ``substeps`` RK4 steps, metrics).

Timing: for JAX, ``compile_s`` is an ahead-of-time lower + compile of the chunk
function (:func:`~hovercraft_jax.mc.compile_chunk`); then one warm-up call
(which compiles for the jit cache), then ``reps`` timed calls; the rate is computed
from the median wall time.  CPU time (all threads of the process) is recorded beside
it: on a shared machine the wall time depends on the other jobs, the CPU time much
less.  The NumPy oracle (float64 only) gets its noise sequence as an input, made
before the timed loop, and records full trajectories; at large ``N`` it is timed on
fewer samples (``samples_timed``), which is fine for a rate.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
import tomllib
from collections.abc import Callable
from typing import Any

import jax
import numpy as np

from ..core.params import RunSettings
from ..core.reference import Circle
from ..mc import Cell, compile_chunk, run_cell, trace_count
from ..oracle import oracle_rollout
from ..study.build import build_cell
from ..study.parse import parse_study
from ..util.provenance import package_version
from ..util.xla_flags import DEVICE_FLAG, VECTOR_FLAG, set_flag, vector_width

__all__ = [
    "CHILD_MODULE",
    "CHILD_MODULES",
    "SCENARIO",
    "FULL",
    "QUICK",
    "configurations",
    "measure",
    "run_benchmark",
    "machine_info",
    "bench_cell",
    "child_env",
    "rate_record",
    "timed_calls",
    "peak_rss_mb",
]

#: the module each child runs (``python -m CHILD_MODULE CONFIG-JSON``)
CHILD_MODULE = "hovercraft_jax.perf.bench"
#: children of another module, by ``impl`` (the rest run :data:`CHILD_MODULE`)
CHILD_MODULES = {
    "roofline": "hovercraft_jax.perf.roofline",
    "numba-f32": "hovercraft_jax.perf.numba_loop",
    "numba-f64": "hovercraft_jax.perf.numba_loop",
}

#: the study text of the benchmark scenario (the radius study's defaults at R = 2 m)
SCENARIO = """
[study]
name = "bench"
seed = 2013
vehicles = 1024
chunk = 1024
duration = 20.0
transient = 10.0

[scenario]
reference.kind = "circle"
reference.radius = 2.0
reference.speed = 0.5
noise.level = 0.05
disturbance.level = 0.05
disturbance.model = "constant"
init.offset = 0.5
init.heading = 0.5
"""

#: full benchmark: sizes, horizon, the horizon check, NumPy's step budget per run
FULL = {
    "vehicles": (1024, 8192, 65536),
    "horizon_s": 20.0,
    "horizon_check": (8192, (20.0, 80.0)),
    "numpy_max_steps": 8192 * 512,
    "reps": 3,
    "chunk": 16384,
    "one_device": (65536,),
    # where the run asks XLA:CPU for 512-bit vectors (the CLI's default on AVX-512 CPUs): the same
    # engine with XLA's default 256 bits, to show what the wider vectors buy in the same run
    "narrow_vectors": (8192, 65536),
    "impls": ("jax-f32", "jax-f64", "numpy", "numba-f32", "numba-f64"),
}
#: quick benchmark (CI): tiny sizes and horizon, no horizon check
QUICK = {
    "vehicles": (256,),
    "horizon_s": 2.0,
    "horizon_check": None,
    "numpy_max_steps": 256 * 50,
    "reps": 3,
    "chunk": 256,
    "one_device": (),
    "narrow_vectors": (),
    # float32 only: a smoke test of every kind of child (the float64 paths are tested on their
    # own: tests/perf/test_numba_loop.py, tests/test_oracle.py), each child costs a compile
    "impls": ("jax-f32", "numpy", "numba-f32"),
}


def bench_cell(horizon_s: float) -> Cell:
    """The benchmark's :class:`~hovercraft_jax.mc.Cell` for a horizon [s]
    (metric window: the second half).  Uses the current JAX precision."""
    data = tomllib.loads(SCENARIO)
    data["study"]["duration"] = float(horizon_s)
    data["study"]["transient"] = float(horizon_s) / 2
    study = parse_study(data, "bench.toml")
    return build_cell(study.cells()[0], study.settings)


def configurations(spec: dict[str, Any], devices: int) -> list[dict[str, Any]]:
    """The child configurations of a benchmark ``spec`` (:data:`FULL` or :data:`QUICK`)."""
    out = []
    T = float(spec["horizon_s"])
    for impl in spec["impls"]:
        for n in spec["vehicles"]:
            out.append({"impl": impl, "vehicles": n, "horizon_s": T})
    if spec["horizon_check"]:
        n, horizons = spec["horizon_check"]
        for T2 in horizons:
            if not any(c["impl"] == "jax-f32" and c["vehicles"] == n and c["horizon_s"] == T2 for c in out):
                out.append({"impl": "jax-f32", "vehicles": n, "horizon_s": float(T2)})
    for c in out:
        c["reps"] = spec["reps"]
        if c["impl"] == "numpy":
            n_samples = int(round(c["horizon_s"] / 0.04))
            c["samples"] = max(10, min(n_samples, spec["numpy_max_steps"] // c["vehicles"]))
        elif not c["impl"].startswith("numba"):  # JAX: chunks over devices (Numba: its own threads)
            c["chunk"] = min(spec["chunk"], c["vehicles"])
            c["devices"] = devices

    def extra(n: int, **kw: Any) -> dict[str, Any]:  # one more jax-f32 row of the same horizon
        return {
            "impl": "jax-f32",
            "vehicles": n,
            "horizon_s": T,
            "reps": spec["reps"],
            "chunk": min(spec["chunk"], n),
            **kw,
        }

    if devices > 1:  # the same engine on one device, to show what sharding buys
        out += [extra(n, devices=1) for n in spec["one_device"]]
    if vector_width(os.environ.get("XLA_FLAGS", "")) == 512:  # and with XLA's default vector width
        out += [extra(n, devices=devices, vector_width=256) for n in spec["narrow_vectors"]]
    return out


def machine_info() -> dict[str, Any]:
    """This machine and the JAX set-up of the calling process."""
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover
        load = None
    return {
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "processor": platform.processor(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "numpy": np.__version__,
        "package": package_version(),
        "backend": jax.default_backend(),
        "devices": [str(d) for d in jax.devices()],
        "device_count": jax.device_count(),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "load_average": load,
    }


def peak_rss_mb() -> float:
    kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # kilobytes on Linux
    return kb / 1024.0 if sys.platform != "darwin" else kb / 2**20


def timed_calls(fn: Callable[[], Any], reps: int) -> tuple[float, float, list[float], float, float]:
    """(first call wall s, median wall s, all wall s, median cpu s, first call cpu s) of ``fn``."""
    c0, t0 = time.process_time(), time.perf_counter()
    fn()
    first = time.perf_counter() - t0
    first_cpu = time.process_time() - c0
    walls, cpus = [], []
    for _ in range(reps):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return first, statistics.median(walls), walls, statistics.median(cpus), first_cpu


def rate_record(
    cfg: dict[str, Any], samples: int, timed: tuple, compile_s: float, compile_cpu: float
) -> dict[str, Any]:
    """The common keys of a benchmark row from ``timed`` = :func:`timed_calls`'s (first call, median
    wall, all walls, median CPU, first CPU) [s]: size, horizon, samples timed, the rate from the
    median wall time [steps/s], CPU time per step [µs], the compile and first-call times [s]."""
    first, med, walls, cpu, _ = timed
    steps = int(cfg["vehicles"]) * int(samples)
    return {
        "vehicles": int(cfg["vehicles"]),
        "horizon_s": cfg["horizon_s"],
        "samples_timed": int(samples),
        "steps_per_s": steps / med,
        "wall_s": med,
        "wall_all_s": walls,
        "cpu_s": cpu,
        "cpu_us_per_step": cpu / steps * 1e6,
        "compile_s": compile_s,
        "compile_cpu_s": compile_cpu,
        "first_call_s": first,
    }


def _measure_jax(cfg: dict[str, Any]) -> dict[str, Any]:
    if cfg["impl"] == "jax-f64":
        jax.config.update("jax_enable_x64", True)
    cell = bench_cell(cfg["horizon_s"])
    n = int(cfg["vehicles"])
    n_samples = cell.run.n_samples()
    devices = jax.devices()[: int(cfg.get("devices") or len(jax.devices()))]
    traces0 = trace_count()
    # compile time: an ahead-of-time lower + compile of the chunk function run_cell uses
    c0, t0 = time.process_time(), time.perf_counter()
    compile_chunk(cell, seed=2013, cell_index=0, vehicles=n, chunk=int(cfg["chunk"]), devices=devices)
    compile_s, compile_cpu = time.perf_counter() - t0, time.process_time() - c0

    def once() -> Any:
        return run_cell(cell, seed=2013, cell_index=0, vehicles=n, chunk=int(cfg["chunk"]), devices=devices)

    timed = timed_calls(once, int(cfg["reps"]))  # the first call compiles (again)
    return {
        **rate_record(cfg, n_samples, timed, compile_s, compile_cpu),
        "compilations": trace_count() - traces0,
        "chunk": int(cfg["chunk"]),
        "devices": len(devices),
        "dtype": "float64" if cfg["impl"] == "jax-f64" else "float32",
        "backend": jax.default_backend(),
        "vector_width": vector_width(os.environ.get("XLA_FLAGS", "")),
    }


def _measure_numpy(cfg: dict[str, Any]) -> dict[str, Any]:
    n = int(cfg["vehicles"])
    ns = int(cfg["samples"])
    rng = np.random.default_rng(0)
    # starts as the Monte Carlo draws them (disk of 0.5 m, heading +-0.5 rad about the reference)
    R, v = 2.0, 0.5
    r, a = 0.5 * np.sqrt(rng.uniform(size=n)), rng.uniform(0, 2 * math.pi, n)
    X0 = np.column_stack(
        [
            R + r * np.cos(a),
            r * np.sin(a),
            math.pi / 2 + rng.uniform(-0.5, 0.5, n),
            np.zeros(n),
            np.full(n, v),
            np.full(n, v / R),
        ]
    )
    ang = rng.uniform(0, 2 * math.pi, n)
    dist = np.column_stack([0.05 * np.cos(ang), 0.05 * np.sin(ang), rng.uniform(-0.05, 0.05, n)])
    noise = rng.uniform(-0.05, 0.05, (ns, n, 6))  # the input sequence, made before timing
    ref, run = Circle(radius=R, speed=v), RunSettings(duration=ns * 0.04)

    def once(k: int) -> Any:
        return oracle_rollout(X0, noise[:k], reference=ref, n_samples=k, run=run, disturbance=dist)

    t0 = time.perf_counter()
    once(min(ns, 10))  # warm-up
    warm = time.perf_counter() - t0
    walls, cpus = [], []
    for _ in range(int(cfg["reps"])):
        c0, t0 = time.process_time(), time.perf_counter()
        once(ns)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    timed = (warm, statistics.median(walls), walls, statistics.median(cpus), 0.0)
    return {**rate_record(cfg, ns, timed, 0.0, 0.0), "dtype": "float64"}


# a shared name by design: every benchmark child module runs as ``python -m MODULE CFG`` and
# prints ``measure(cfg)``, so the benchmark driver treats them alike
def measure(cfg: dict[str, Any]) -> dict[str, Any]:
    """Measure one configuration in this process (call it in a fresh process: the JAX
    precision and device count are fixed at start)."""
    res = _measure_numpy(cfg) if cfg["impl"] == "numpy" else _measure_jax(cfg)
    res["impl"] = cfg["impl"]
    res["peak_rss_mb"] = peak_rss_mb()
    if cfg["impl"] != "numpy":
        res["machine"] = machine_info()
    return res


def child_env(cfg: dict[str, Any], environ: Any) -> dict[str, str]:
    """The environment of the child process of ``cfg``: ``environ`` with the row's device count
    (``cfg["devices"]``) and, for a 256-bit row, its vector width put in ``XLA_FLAGS`` in place of
    the run's."""
    env = dict(environ)
    for key, flag in (("devices", DEVICE_FLAG), ("vector_width", VECTOR_FLAG)):
        if cfg.get(key):
            env["XLA_FLAGS"] = set_flag(env.get("XLA_FLAGS", ""), flag, int(cfg[key]))
    return env


def _child(cfg: dict[str, Any], timeout: float | None) -> dict[str, Any]:
    numba_row = cfg["impl"].startswith("numba")  # the compiled baseline: its own child, the `bench` extra
    module = CHILD_MODULES.get(cfg["impl"], CHILD_MODULE)
    if numba_row and importlib.util.find_spec("numba") is None:  # a row that says why it has no numbers
        nan = float("nan")
        keys = ("steps_per_s", "wall_s", "cpu_s", "cpu_us_per_step", "compile_s", "first_call_s", "peak_rss_mb")
        return {
            **{k: nan for k in keys},
            "impl": cfg["impl"],
            "vehicles": cfg["vehicles"],
            "horizon_s": cfg["horizon_s"],
            "samples_timed": 0,
            "skipped": 'numba is not installed: pip install -e ".[bench]"',
        }
    env = child_env(cfg, os.environ)
    proc = subprocess.run(
        [sys.executable, "-m", module, json.dumps(cfg)],
        capture_output=True,
        text=True,
        env=env,
        timeout=timeout,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"benchmark child {cfg} failed (exit {proc.returncode}): {proc.stderr.strip()[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run_benchmark(
    *,
    quick: bool = False,
    devices: int | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    timeout: float | None = None,
    roofline: bool = True,
) -> dict[str, Any]:
    """Run every configuration of :data:`QUICK` or :data:`FULL` in its own child process
    (and, with ``roofline``, the roofline child).

    devices: JAX devices of the JAX children (CPU: forced host devices; default: the
    calling process's ``jax.device_count()``).  Returns ``{"machine": ..., "results": [...],
    "roofline": ...}`` (the roofline child's counts and peaks, :mod:`hovercraft_jax.perf.roofline`).
    """
    spec = QUICK if quick else FULL
    nd = int(devices or jax.device_count())
    results = []
    t0 = time.perf_counter()
    machine = None
    for cfg in configurations(spec, nd):
        res = _child(cfg, timeout)
        m = res.pop("machine", None)
        if m is not None and (machine is None or m["device_count"] > machine["device_count"]):
            machine = m
        results.append(res)
        if progress:
            progress(res)
    # the roofline child: per-step counts of the compiled float32 chunk and this machine's peaks
    # (hovercraft_jax.perf.roofline), at N = 8192 (the quick run: its size)
    n_roof = 8192 if 8192 in spec["vehicles"] else spec["vehicles"][0]
    roof_cfg = {"impl": "roofline", "vehicles": n_roof, "horizon_s": float(spec["horizon_s"])}
    roof_cfg.update(chunk=min(spec["chunk"], n_roof), devices=nd, quick=quick)
    roof = _child(roof_cfg, timeout) if roofline else None
    if progress and roof is not None:
        progress(roof)
    if machine is None:
        machine = machine_info()
    machine = dict(machine)
    machine["parent_xla_flags"] = os.environ.get("XLA_FLAGS", "")
    return {
        "machine": machine,
        "quick": quick,
        "wall_s": time.perf_counter() - t0,
        "command": "hovercraft-mc bench" + (" --quick" if quick else ""),
        "results": results,
        "roofline": roof,
    }


if __name__ == "__main__":  # child process: one configuration, one JSON line on stdout
    print(json.dumps(measure(json.loads(sys.argv[1]))))
