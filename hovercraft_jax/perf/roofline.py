"""Roofline of the Monte Carlo engine: what one vehicle-control-step costs and how close
the benchmark's rate comes to what this machine can do.

**Counting** (:func:`~hovercraft_jax.perf.hlo_cost.step_counts`).  The chunk function
the benchmark times (:func:`~hovercraft_jax.mc.compile_chunk` of
:func:`~hovercraft_jax.perf.bench.bench_cell`, the same devices) is compiled; XLA's cost
model gives FLOPs, transcendentals and bytes with every while loop (the scan over the control
samples, threefry's rolled loops) at its trip count
(:func:`~hovercraft_jax.perf.hlo_cost.loop_cost`), and a count of the HLO text's
elementwise operations cross-checks and splits the FLOPs.  Per step: divided by the vehicles
per device times the samples (a sharded program is the per-device program).

**Peaks** (:func:`measure_peaks`), measured in the same process set-up as the engine rows
(float32, the same forced host devices): a chain of ``x * a + b`` on arrays that fit in L1
(FLOP/s, contracted to FMAs by the CPU back end), a chain of ``jnp.sin`` (calls/s) and
``y = a * y + b`` over an array larger than the last-level cache and over one that fits in L3
(bytes/s), each on one device
and on all devices at once (``shard_map``); each peak's work is counted by the same
:func:`loop_cost`, so peak and engine use one convention.

**Fractions** (:func:`roofline_fractions`): achieved rate = count per step x steps/s, over
the peak; the bound is the largest fraction if it reaches :data:`BOUND_THRESHOLD`, else
``overhead`` (neither compute, transcendentals nor memory traffic explain the time).
"""

from __future__ import annotations

import dataclasses
import json
import statistics
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import PartitionSpec as P

from ..mc import compile_chunk
from .bench import bench_cell, machine_info
from .hlo_cost import Cost, loop_cost, step_counts

__all__ = [
    "BOUND_THRESHOLD",
    "PEAK_SIZES",
    "Peak",
    "Fractions",
    "RooflineRow",
    "measure_peaks",
    "roofline_fractions",
    "measure",
    "roofline_rows",
]

#: pre-registered: a resource is "the bound" when the engine reaches this fraction of its peak
BOUND_THRESHOLD = 0.5

# ----------------------------------------------------------------------------- peaks


@dataclass(frozen=True)
class Peak:
    """A measured peak [``unit``/s]: on one device and on all ``devices`` at once, with the
    cores each run kept busy (process CPU time / wall time); ``per_core`` is the one-device
    rate per CPU-second."""

    unit: str
    array_bytes: int  # of each device's array
    one_device: float
    one_device_cores: float
    process: float
    process_cores: float
    devices: int
    per_core: float


#: micro-benchmark sizes (elements per device, loop trips, chain length) and timed repetitions.
#: FMA: 1024 elements (4 KB, in L1) and chains of 8 multiply-adds: long chains are latency-bound
#: (64 in a row ran at a fifth of the rate on this machine), short ones leave the out-of-order
#: core several elements' chains to overlap; an array of 4096 elements is split over XLA's
#: thread pool and ran slower per CPU-second
PEAK_SIZES = {
    "full": {
        "fma": (1024, 2**18, 8),
        "sin": (1024, 12288, 4),
        "memory": (2**24, 16, 1),  # 64 MiB: beyond the 32 MiB L3, main memory
        "memory_cache": (2**19, 1024, 1),  # 2 MiB: beyond L2, in L3, like the engine's arrays
        "reps": 3,
    },
    "quick": {
        "fma": (1024, 2**13, 8),
        "sin": (1024, 512, 4),
        "memory": (2**20, 8, 1),
        "memory_cache": (2**17, 64, 1),
        "reps": 2,
    },
}


def _fma_kernel(trips: int, chain: int) -> Callable[[jax.Array], jax.Array]:
    def kernel(x: jax.Array) -> jax.Array:
        def body(_: Any, y: jax.Array) -> jax.Array:
            for _k in range(chain):
                y = y * jnp.float32(0.999) + jnp.float32(0.001)
            return y

        return jax.lax.fori_loop(0, trips, body, x)

    return kernel


def _sin_kernel(trips: int, chain: int) -> Callable[[jax.Array], jax.Array]:
    def kernel(x: jax.Array) -> jax.Array:
        def body(_: Any, y: jax.Array) -> jax.Array:
            for _k in range(chain):
                y = jnp.sin(y)
            return y

        return jax.lax.fori_loop(0, trips, body, x)

    return kernel


def _mem_kernel(trips: int, chain: int) -> Callable[[jax.Array], jax.Array]:
    def kernel(x: jax.Array) -> jax.Array:  # y <- a y + b over an array beyond the caches, in place
        return jax.lax.fori_loop(0, trips, lambda _, y: y * jnp.float32(0.999) + jnp.float32(0.001), x)

    return kernel


def _run_kernel(
    make: Callable[[int, int], Callable[[jax.Array], jax.Array]],
    size: tuple[int, int, int],
    devices: list[Any],
    reps: int,
) -> tuple[Cost, float, float]:
    """(work of one call on all ``devices``, median wall s, median process CPU s) of a kernel
    run on every device at once, each on its own ``size[0]`` float32 elements."""
    n, trips, chain = size
    mesh = jax.sharding.Mesh(np.asarray(devices), ("d",))
    fn = jax.jit(jax.shard_map(make(trips, chain), mesh=mesh, in_specs=P("d"), out_specs=P("d")))
    x = jax.device_put(jnp.full((len(devices) * n,), 0.5, jnp.float32), jax.sharding.NamedSharding(mesh, P("d")))
    compiled = fn.lower(x).compile()
    work = loop_cost(compiled.as_text()).scaled(len(devices))  # the per-device program, on each device
    jax.block_until_ready(compiled(x))
    walls, cpus = [], []
    for _ in range(reps):
        c0, t0 = time.process_time(), time.perf_counter()
        jax.block_until_ready(compiled(x))
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return work, statistics.median(walls), statistics.median(cpus)


def measure_peaks(devices: list[Any] | None = None, *, quick: bool = False) -> dict[str, Peak]:
    """FMA throughput (FLOP/s), ``jnp.sin`` throughput (calls/s) and memory bandwidth (bytes/s)
    of this process, on its first device and on ``devices`` (default: all) at once."""
    devs = list(jax.devices() if devices is None else devices)
    sizes = PEAK_SIZES["quick" if quick else "full"]
    out = {}
    for name, make, field, unit in (
        ("fma", _fma_kernel, "flops", "FLOP"),
        ("sin", _sin_kernel, "transcendentals", "sin calls"),
        ("memory", _mem_kernel, "bytes", "bytes"),
        ("memory_cache", _mem_kernel, "bytes", "bytes"),
    ):
        size = sizes[name]
        rates = []
        for ds in (devs[:1], devs):
            work, wall, cpu = _run_kernel(make, size, ds, sizes["reps"])
            rates.append((getattr(work, field) / wall, cpu / wall))
        (r1, c1), (ra, ca) = rates
        out[name] = Peak(unit, 4 * size[0], r1, c1, ra, ca, len(devs), r1 / c1 if c1 > 0 else r1)
    return out


# ----------------------------------------------------------------------------- fractions


@dataclass(frozen=True)
class Fractions:
    """Achieved rates [per s], the peaks they are compared with, achieved / peak, the bound."""

    achieved: Cost
    peak: Cost
    fraction: Cost
    bound: str


def roofline_fractions(
    per_step: Cost, steps_per_s: float, peak: Cost, *, threshold: float = BOUND_THRESHOLD
) -> Fractions:
    """The engine's rates (``per_step`` x ``steps_per_s``) as fractions of ``peak``; the bound is
    the resource with the largest fraction (``compute``, ``transcendental``, ``memory``) if that
    fraction is at least ``threshold``, else ``overhead``."""
    achieved = per_step.scaled(steps_per_s)
    frac = Cost(
        achieved.flops / peak.flops, achieved.transcendentals / peak.transcendentals, achieved.bytes / peak.bytes
    )
    name, best = max(
        (("compute", frac.flops), ("transcendental", frac.transcendentals), ("memory", frac.bytes)), key=lambda t: t[1]
    )
    return Fractions(achieved, peak, frac, name if best >= threshold else "overhead")


def _peak_cost(peaks: Mapping[str, Mapping[str, float]], key: str, memory: str) -> Cost:
    return Cost(peaks["fma"][key], peaks["sin"][key], peaks[memory][key])


@dataclass(frozen=True)
class RooflineRow:
    """One float32 engine row of a benchmark report against the peaks: wall-clock rates against
    the process peaks (one-device peaks for a one-device row), rates per CPU-second against the
    per-core peaks; bytes against main memory (``memory``) and against L3 (``*_cache``)."""

    row: dict[str, Any]
    wall: Fractions
    cpu: Fractions
    wall_cache: Fractions
    cpu_cache: Fractions


def roofline_rows(report: Mapping[str, Any]) -> list[RooflineRow]:
    """A :class:`RooflineRow` for each float32 JAX row of a benchmark report at the
    roofline's horizon and device count (or one device)."""
    roof = report["roofline"]
    per_step = Cost(**roof["per_step"])
    peaks = roof["peaks"]
    out = []
    for r in report["results"]:
        if r["impl"] != "jax-f32" or r["horizon_s"] != roof["horizon_s"]:
            continue
        if r.get("devices") == roof["devices"]:
            key = "process"
        elif r.get("devices") == 1:
            key = "one_device"
        else:
            continue
        rate, cpu_rate = r["steps_per_s"], 1e6 / r["cpu_us_per_step"]
        f = [
            roofline_fractions(per_step, x, _peak_cost(peaks, k, mem))
            for mem in ("memory", "memory_cache")
            for x, k in ((rate, key), (cpu_rate, "per_core"))
        ]
        out.append(RooflineRow(r, *f))
    return out


# a shared name by design: every benchmark child module runs as ``python -m MODULE CFG`` and
# prints ``measure(cfg)``, so the benchmark driver treats them alike
def measure(cfg: dict[str, Any]) -> dict[str, Any]:
    """The roofline child: count the compiled chunk of ``cfg["vehicles"]`` vehicles (chunk
    ``cfg["chunk"]``, ``cfg["devices"]`` devices, horizon ``cfg["horizon_s"]`` s) and measure the
    peaks (``cfg["quick"]``: small micro-benchmarks).  Call it in a fresh process (float32)."""
    t0 = time.perf_counter()
    cell = bench_cell(float(cfg["horizon_s"]))
    n = int(cfg["vehicles"])
    devices = jax.devices()[: int(cfg.get("devices") or len(jax.devices()))]
    chunk = max(1, min(int(cfg["chunk"]), n))
    compiled = compile_chunk(cell, seed=2013, cell_index=0, vehicles=n, chunk=chunk, devices=devices)
    local = -(-chunk // len(devices))  # vehicles per device: the compiled program is one device's
    counts = step_counts(compiled, vehicles=local, samples=cell.run.n_samples())
    t1 = time.perf_counter()
    peaks = measure_peaks(devices, quick=bool(cfg.get("quick")))
    return {
        "impl": "roofline",
        "vehicles": n,
        "horizon_s": float(cfg["horizon_s"]),
        "chunk": chunk,
        "devices": len(devices),
        **dataclasses.asdict(counts),
        "peaks": {k: dataclasses.asdict(p) for k, p in peaks.items()},
        "count_s": t1 - t0,
        "peaks_s": time.perf_counter() - t1,
        "machine": machine_info(),
    }


if __name__ == "__main__":  # child process of the benchmark: one configuration, one JSON line
    print(json.dumps(measure(json.loads(sys.argv[1]))))
