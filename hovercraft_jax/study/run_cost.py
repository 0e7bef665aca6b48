"""Up-front estimates of a run: cells, vehicles, simulated vehicle-seconds, wall time, peak
memory and disk.

:func:`probe` times a short run of one cell (its first cell, at the study's chunk size, for a
short horizon or the study's whole one) and measures what a vehicle costs (:class:`Rates`);
:func:`extrapolate` scales that linearly in vehicle-samples to a whole study (:class:`Estimate`).
A real sweep feeds :func:`extrapolate` with the rates of its own first chunks
(:func:`rates_from_run`), so the estimate at the start of a run and ``--dry-run``'s are the same
computation.  Work that is not a Monte Carlo chunk (a search's batches, a gradient, a
subset-simulation level) is priced by a probe of its own, in the analysis that does it, and
added as a :class:`Cost` (:func:`with_costs`).

Model: wall = setup (what the process spent before the run: start, validation and, where the
run repeats them, the probes) + one compilation per distinct compiled shape
(:func:`compile_key`; one process compiles a shape once, whatever study asks for it) + vehicle-
samples x seconds per vehicle-sample (padding of the last chunk included) + cells x the fixed
cost of a cell (its launch and fetch, margin and summary) + compressing every result twice (its
cell file and ``samples.npz``) + the :class:`Cost` s;
memory = the process after compiling + every cell's per-vehicle results (a sweep keeps them for
``samples.npz``) twice (the stacked copy) + two chunks in flight; disk = the compressed cell
files + ``samples.npz`` (the same arrays again, traces only for the band cells).  Figures are
not included.
"""

from __future__ import annotations

import dataclasses
import io
import math
import resource
import time
from collections.abc import Callable, Collection, Hashable, Sequence
from dataclasses import dataclass
from typing import Any

import jax
import numpy as np

from ..mc import run_cell, trace_count, with_trajectory
from .adaptive import AdaptiveRule
from .build import build_cell, cell_margin, cell_summary
from .parse import Study

__all__ = [
    "Rates",
    "WorkCost",
    "Estimate",
    "probe",
    "rates_from_run",
    "extrapolate",
    "with_costs",
    "work_estimate",
    "combine_estimates",
    "compile_key",
    "time_calls",
    "SweepClock",
    "on_workers",
    "TASK_OVERHEAD_S",
    "CLUSTER_START_S",
    "PROBE_VEHICLE_SAMPLES",
]

#: the work of a probe: about this many vehicle-samples per chunk (a second or two on 2 cores)
PROBE_VEHICLE_SAMPLES = 400_000
#: chunks a probe runs: the first compiles, the median of the others' times is the steady state
PROBE_CHUNKS = 4


@dataclass(frozen=True)
class Rates:
    """What a vehicle costs, measured: ``s_per_vehicle_sample`` [s] (steady state),
    ``compile_s`` [s] (one compilation of the chunk function), ``bytes_per_vehicle`` (its
    per-vehicle results in memory, without the trace), ``trace_bytes_per_point`` (per vehicle and
    trace point), ``disk_bytes_per_vehicle`` (compressed, without the trace),
    ``disk_trace_bytes_per_point``, ``base_bytes`` (the process's peak resident memory so far),
    ``basis`` (how it was measured), ``cell_s`` [s] (the fixed cost of one cell: launching and
    fetching its chunks, its summary row), ``key`` (the :func:`compile_key` of the probe's
    compiled chunk function, ``None``: not known) and ``compress_s_per_byte`` [s/B] (writing
    arrays into a compressed file, per byte of the arrays)."""

    s_per_vehicle_sample: float
    compile_s: float
    bytes_per_vehicle: float
    trace_bytes_per_point: float
    disk_bytes_per_vehicle: float
    disk_trace_bytes_per_point: float
    base_bytes: float
    basis: str
    cell_s: float = 0.0
    key: Hashable | None = None
    compress_s_per_byte: float = 0.0


@dataclass(frozen=True)
class WorkCost:
    """One kind of work besides the Monte Carlo chunks, priced by its own probe: ``calls`` of
    ``call_s`` [s] each (steady state) and ``compilations`` of ``compile_s`` [s] each."""

    label: str
    calls: float
    call_s: float
    compilations: int = 0
    compile_s: float = 0.0

    @property
    def wall_s(self) -> float:
        """Seconds of this work [s]."""
        return self.calls * self.call_s + self.compilations * self.compile_s


@dataclass(frozen=True)
class Estimate:
    """The estimate of a run: ``cells``, ``vehicles`` (per cell; the largest where it varies),
    ``vehicle_seconds`` [s] simulated, ``vehicle_samples``, ``compilations``, ``compile_s``
    [s] (all of them), ``wall_s`` [s], ``peak_memory_bytes``, ``disk_bytes`` and the
    :class:`Rates` it comes from; ``setup_s`` [s] (the process's own start, validation and
    probes, repeated by the run), ``monte_carlo_s`` [s] (the chunks' compute and the cells'
    fixed cost), ``costs`` (the other kinds of work), ``compile_keys`` (the distinct compiled
    chunk shapes) and ``extra_compilations`` (other functions compiled once each)."""

    cells: int
    vehicles: int
    vehicle_seconds: float
    vehicle_samples: int
    compilations: int
    compile_s: float
    wall_s: float
    peak_memory_bytes: float
    disk_bytes: float
    rates: Rates
    setup_s: float = 0.0
    monte_carlo_s: float = 0.0
    costs: tuple[WorkCost, ...] = ()
    compile_keys: frozenset = frozenset()
    extra_compilations: int = 0


def time_calls(fn: Callable[[], Any], *, repeat_s: float = 0.5, most: int = 5) -> tuple[float, float]:
    """(seconds of the first call, steady seconds per call) of ``fn`` (its result waited for):
    the first compiles; then calls until ``repeat_s`` seconds are spent (at least one, at most
    ``most``), their median the steady state [s] (a short call timed once is noise)."""

    def once() -> float:
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        return time.perf_counter() - t0

    first = once()
    times = [once()]
    while sum(times) < repeat_s and len(times) < most:
        times.append(once())
    return first, float(np.median(times))


def compile_key(cell: Any, n_samples: int, trace_every: int, size: int) -> Hashable:
    """What the compiled chunk function of ``cell`` depends on: the cell's pytree structure (its
    static fields) and leaf types, the horizon ``n_samples``, ``trace_every`` and the chunk
    ``size``.  Two cells with the same key share one compilation in a process."""
    leaves, treedef = jax.tree_util.tree_flatten(with_trajectory(cell))
    return (treedef, tuple(jax.typeof(x) for x in leaves), int(n_samples), int(trace_every), int(size))


def _rss_bytes() -> float:
    return float(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024.0  # Linux: KiB


def _split_sizes(arrays: dict[str, np.ndarray], n: int) -> tuple[float, float, float, float]:
    """(bytes per vehicle, trace bytes per point, compressed bytes per vehicle, compressed trace
    bytes per point) of a cell's results for ``n`` vehicles."""
    plain = {k: v for k, v in arrays.items() if k != "trace"}
    mem = sum(v.nbytes for v in plain.values()) / n
    buf = io.BytesIO()
    np.savez_compressed(buf, **plain)
    disk = len(buf.getvalue()) / n
    tr = arrays.get("trace")
    if tr is None or tr.size == 0:
        return mem, 0.0, disk, 0.0
    buf = io.BytesIO()
    np.savez_compressed(buf, trace=tr)
    return mem, tr.nbytes / tr.size, disk, len(buf.getvalue()) / tr.size


def _trace_every(study: Study, i: int = 0) -> int:
    s = study.settings
    return int(round(s.trace_dt / study.cells()[i].run.Ts)) if s.trace_dt else 0


def _cell_host_s(study: Study, res: dict[str, np.ndarray]) -> tuple[float, float]:
    """(seconds [s] of a cell's work outside its chunks, as the sweep does it: the cell built, its
    margin and its summary row; seconds per byte of compressing its arrays into a file), timed
    on the second of two passes."""
    s, cfg = study.settings, study.cells()[0]
    spent = per_byte = 0.0
    for _ in range(2):
        t0 = time.perf_counter()
        build_cell(cfg, s)
        margin = cell_margin(cfg, s)
        cell_summary(res, s, margin)
        t1 = time.perf_counter()
        np.savez_compressed(io.BytesIO(), **res)
        spent = t1 - t0
        per_byte = (time.perf_counter() - t1) / max(sum(v.nbytes for v in res.values()), 1)
    return spent, per_byte


def probe(
    study: Study, *, chunk: int | None = None, budget: int | None = PROBE_VEHICLE_SAMPLES, traces: bool = True
) -> Rates:
    """Time a short run of the first cell of ``study``: one chunk of ``min(chunk, vehicles)``
    vehicles (compile + run), then :data:`PROBE_CHUNKS` - 1 more (steady state), over a horizon of about
    ``budget / chunk`` control samples (at most the study's; ``budget = None``: the study's, so
    that a run in the same process reuses the compilation); then one chunk alone and the
    cell's host work (:attr:`Rates.cell_s`).  ``traces``: with the study's error trace."""
    s = study.settings
    cfg = study.cells()[0]
    cell = build_cell(cfg, s)
    te = _trace_every(study) if traces else 0
    n_full = cell.run.n_samples()
    size = max(2, min(int(chunk or s.chunk), int(s.vehicles)))
    n = n_full if budget is None else min(n_full, max(25, budget // size))
    if te:
        n = min(n_full, max(te, n // te * te))
    short = dataclasses.replace(cell, run=dataclasses.replace(cell.run, duration=n * float(cell.run.Ts)))
    stamps: list[tuple[int, float, int]] = []

    def run(vehicles: int, on_chunk: Any = None) -> dict[str, np.ndarray]:
        got = run_cell(
            short, seed=s.seed, cell_index=0, vehicles=vehicles, chunk=size, trace_every=te, on_chunk=on_chunk
        )
        assert got is not None
        return got

    t0 = time.perf_counter()
    res = run(PROBE_CHUNKS * size, lambda done, total, sz: stamps.append((done, time.perf_counter(), sz)))
    times = {d: t for d, t, _ in stamps}
    size = stamps[-1][2]
    # chunk c + 1 is queued while chunk c runs: a steady chunk's time is the gap between two fetches
    steady = max(float(np.median([times[c + 1] - times[c] for c in range(1, PROBE_CHUNKS)])), 1e-9)
    compile_s = max(times[0] - t0, 0.0)  # chunk 0 is queued once its function is compiled
    t1 = time.perf_counter()
    run(size)
    launch = max(time.perf_counter() - t1 - steady, 0.0)  # one chunk alone: its launch and fetch
    basis = f"probe: {PROBE_CHUNKS} chunks of {size} vehicles x {n} samples of cell 0"
    rates = rates_from_run(res, steady_s=steady, vehicle_samples=size * n, compile_s=compile_s, basis=basis)
    host_s, per_byte = _cell_host_s(study, res)
    return dataclasses.replace(
        rates, cell_s=launch + host_s, compress_s_per_byte=per_byte, key=compile_key(short, n, te, size)
    )


def rates_from_run(
    arrays: dict[str, np.ndarray], *, steady_s: float, vehicle_samples: int, compile_s: float, basis: str
) -> Rates:
    """:class:`Rates` from a real run: a finished cell's ``arrays``, the steady-state seconds
    ``steady_s`` of ``vehicle_samples`` vehicle-samples, and the compile time seen."""
    n = len(next(iter(arrays.values())))
    mem, tr_mem, disk, tr_disk = _split_sizes(arrays, n)
    return Rates(
        s_per_vehicle_sample=steady_s / max(vehicle_samples, 1),
        compile_s=compile_s,
        bytes_per_vehicle=mem,
        trace_bytes_per_point=tr_mem,
        disk_bytes_per_vehicle=disk,
        disk_trace_bytes_per_point=tr_disk,
        base_bytes=_rss_bytes(),
        basis=basis,
    )


def _chunk_size(study: Study, chunk: int | None, devices: int) -> tuple[int, list[int]]:
    """(chunk size as :func:`~hovercraft_jax.mc.run_cell` rounds it, the vehicles of each run
    of a cell: one, or an adaptive study's rounds at its most vehicles)."""
    s = study.settings
    rule = AdaptiveRule.of(s)
    calls = [int(s.vehicles)] if rule is None else rule.requests(int(chunk or s.chunk))
    size = max(2 * devices, min(int(chunk or s.chunk), calls[0]))
    return -(-size // devices) * devices, calls


def extrapolate(
    study: Study,
    rates: Rates,
    *,
    chunk: int | None = None,
    devices: int | None = None,
    extra_vehicle_samples: int = 0,
    extra_compilations: int = 0,
    cells: Sequence[int] | None = None,
    compiled: Collection[Hashable] = (),
    traces: bool = True,
) -> Estimate:
    """The estimate of running ``cells`` (default: all) of ``study`` at ``rates`` over ``devices``
    (default: every device; the chunk is rounded as :func:`~hovercraft_jax.mc.run_cell` does; an
    adaptive study, ``study.target_ci``, at its most vehicles ``study.vehicles``, in its rounds);
    ``extra_vehicle_samples``: further work at the same rate, ``extra_compilations`` further
    functions compiled once each; ``compiled``: :func:`compile_key` s the run finds compiled
    (e.g. the probe's, where the run repeats it in its process); ``traces``: the cells keep the
    study's error trace."""
    s = study.settings
    cfgs = study.cells()
    idx = range(len(cfgs)) if cells is None else list(cells)
    devices = jax.device_count() if devices is None else int(devices)
    size, calls = _chunk_size(study, chunk, devices)
    padded = sum(math.ceil(n / size) * size for n in calls)
    samples, vseconds, trace_points, keys = 0, 0.0, 0, set()
    for i in idx:
        n = int(round(float(s.duration) / float(cfgs[i].run.Ts)))
        samples += padded * n
        vseconds += s.vehicles * float(s.duration)
        te = _trace_every(study, i) if traces else 0
        trace_points += (n // te) if te else 0
        keys.add(compile_key(build_cell(cfgs[i], s), n, te, size))
    samples += int(extra_vehicle_samples)
    n_cells = len(idx)
    # the cell files and samples.npz compress every per-vehicle array once each
    plain_bytes = s.vehicles * (n_cells * rates.bytes_per_vehicle + rates.trace_bytes_per_point * trace_points)
    mc_s = samples * rates.s_per_vehicle_sample + n_cells * len(calls) * rates.cell_s
    mc_s += 2 * plain_bytes * rates.compress_s_per_byte
    fresh = frozenset(keys) - frozenset(compiled)
    compilations = len(fresh) + int(extra_compilations)
    per_cell = s.vehicles * rates.bytes_per_vehicle
    traces_b = s.vehicles * rates.trace_bytes_per_point * trace_points
    trace_per_cell = trace_points / max(n_cells, 1)
    in_flight = 2 * size * (rates.bytes_per_vehicle + rates.trace_bytes_per_point * trace_per_cell)
    memory = rates.base_bytes + 2 * n_cells * per_cell + traces_b + in_flight
    bands = [i for i in study.figures.bands if i in set(idx)]
    disk_cells = n_cells * s.vehicles * rates.disk_bytes_per_vehicle
    disk_traces = s.vehicles * rates.disk_trace_bytes_per_point * trace_points
    disk_band_traces = disk_traces * len(bands) / max(n_cells, 1)
    disk = 2 * disk_cells + disk_traces + disk_band_traces
    return Estimate(
        cells=n_cells,
        vehicles=int(s.vehicles),
        vehicle_seconds=vseconds,
        vehicle_samples=samples,
        compilations=compilations,
        compile_s=compilations * rates.compile_s,
        wall_s=compilations * rates.compile_s + mc_s,
        peak_memory_bytes=memory,
        disk_bytes=disk,
        rates=rates,
        monte_carlo_s=mc_s,
        compile_keys=fresh,
        extra_compilations=int(extra_compilations),
    )


def work_estimate(
    basis: str, *, cells: int = 0, vehicles: int = 0, vehicle_seconds: float = 0.0, vehicle_samples: int = 0
) -> Estimate:
    """An estimate with no Monte Carlo chunks (``cells``, ``vehicles``, ``vehicle_seconds`` and
    ``vehicle_samples``: the work's own counts), for :func:`with_costs` to add the work priced by
    its own probes; ``basis``: how those were measured; memory: the process's peak so far."""
    rates = Rates(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, _rss_bytes(), basis)
    return Estimate(
        cells=int(cells),
        vehicles=int(vehicles),
        vehicle_seconds=float(vehicle_seconds),
        vehicle_samples=int(vehicle_samples),
        compilations=0,
        compile_s=0.0,
        wall_s=0.0,
        peak_memory_bytes=rates.base_bytes,
        disk_bytes=0.0,
        rates=rates,
    )


def with_costs(
    est: Estimate,
    costs: Sequence[WorkCost] = (),
    *,
    setup_s: float = 0.0,
    memory_bytes: float = 0.0,
    disk_bytes: float = 0.0,
) -> Estimate:
    """``est`` with further work ``costs``, the process's ``setup_s`` [s] (what the run spends
    before its work: start-up, validation and the probes it repeats), ``memory_bytes`` more
    peak memory and ``disk_bytes`` more output."""
    costs = (*est.costs, *costs)
    extra_compile = sum(c.compilations * c.compile_s for c in costs)
    mc_compile = (len(est.compile_keys) + est.extra_compilations) * est.rates.compile_s
    return dataclasses.replace(
        est,
        setup_s=est.setup_s + float(setup_s),
        costs=tuple(costs),
        compilations=len(est.compile_keys) + est.extra_compilations + sum(c.compilations for c in costs),
        compile_s=mc_compile + extra_compile,
        wall_s=est.setup_s + float(setup_s) + mc_compile + est.monte_carlo_s + sum(c.wall_s for c in costs),
        peak_memory_bytes=max(est.peak_memory_bytes, est.rates.base_bytes + float(memory_bytes)),
        disk_bytes=est.disk_bytes + float(disk_bytes),
    )


def combine_estimates(estimates: Sequence[Estimate]) -> Estimate:
    """The estimate of running several studies one after the other in one process (times and
    disk add up, a chunk shape several of them share is compiled once; memory is the largest,
    since each sweep's results are released)."""
    if not estimates:
        raise ValueError("estimates: allowed is at least one")
    e0 = estimates[0]
    keys = frozenset().union(*(e.compile_keys for e in estimates))
    extra = sum(e.extra_compilations for e in estimates)
    mc_compile = (len(keys) + extra) * e0.rates.compile_s
    costs = tuple(c for e in estimates for c in e.costs)
    setup = sum(e.setup_s for e in estimates)
    mc = sum(e.monte_carlo_s for e in estimates)
    return Estimate(
        cells=sum(e.cells for e in estimates),
        vehicles=max(e.vehicles for e in estimates),
        vehicle_seconds=sum(e.vehicle_seconds for e in estimates),
        vehicle_samples=sum(e.vehicle_samples for e in estimates),
        compilations=len(keys) + extra + sum(c.compilations for c in costs),
        compile_s=mc_compile + sum(c.compilations * c.compile_s for c in costs),
        wall_s=setup + mc_compile + mc + sum(c.wall_s for c in costs),
        peak_memory_bytes=max(e.peak_memory_bytes for e in estimates),
        disk_bytes=sum(e.disk_bytes for e in estimates),
        rates=e0.rates,
        setup_s=setup,
        monte_carlo_s=mc,
        costs=costs,
        compile_keys=keys,
        extra_compilations=extra,
    )


class SweepClock:
    """Chunk timing of a sweep: compile time apart, the steady-state rate (vehicles/s) from the
    chunks that compiled nothing, and the run's estimate once (after its first steady chunk) for
    the cells ``todo``; ``done_vehicles``: the vehicles of the finished cells."""

    def __init__(self, study: Study, todo: list[int], done_vehicles: int, chunk: int | None) -> None:
        self.study, self.todo, self.chunk = study, todo, chunk
        self.t0 = time.perf_counter()
        self.compile_s = 0.0
        self.steady_s = 0.0
        self.steady_vehicles = 0
        self.steady_samples = 0
        self.done_vehicles = done_vehicles
        self.estimated = False
        self.cell_start = self.t0
        self.last = self.t0
        self.traces = trace_count()

    def start_cell(self) -> None:
        self.cell_start = self.last = time.perf_counter()
        self.traces = trace_count()

    def chunk_done(self, done: int, size: int, n_samples: int) -> float:
        """Record a chunk event (``done = 0``: chunk 0 queued, i.e. compiled); returns its time."""
        now = time.perf_counter()
        if done == 0:
            if trace_count() != self.traces:  # this cell compiled the chunk function
                self.compile_s += now - self.cell_start
                self.traces = trace_count()
                self.last = now
            return now
        dt = now - self.last
        self.last = now
        self.steady_s += dt
        self.steady_vehicles += size
        self.steady_samples += size * n_samples
        return now

    @property
    def rate(self) -> float | None:
        return self.steady_vehicles / self.steady_s if self.steady_vehicles and self.steady_s > 0 else None

    def estimate(self, arrays: dict[str, np.ndarray] | None) -> Estimate | None:
        if self.estimated or arrays is None or not self.steady_samples:
            return None
        self.estimated = True
        rates = rates_from_run(
            arrays,
            steady_s=self.steady_s,
            vehicle_samples=self.steady_samples,
            compile_s=self.compile_s,
            basis="the run's first chunks",
        )
        return extrapolate(self.study, rates, chunk=self.chunk, cells=self.todo)


#: the fixed cost of one task on a Dask cluster [s] (submitting it, shipping its block's arrays
#: back, merging; measured with a local cluster of 2 workers on the project's 2-core machine,
#: docs/how-to/cluster.md): what a block adds to its vehicles' compute
TASK_OVERHEAD_S = 0.05
#: starting a local cluster of worker processes and their first imports [s] (measured there)
CLUSTER_START_S = 8.0


def on_workers(
    est: Estimate,
    *,
    workers: int,
    worker_devices: int,
    tasks: int,
    task_s: float = TASK_OVERHEAD_S,
    start_s: float = CLUSTER_START_S,
) -> Estimate:
    """``est`` (a run on this process's devices) run as ``tasks`` tasks on ``workers`` Dask workers
    of ``worker_devices`` devices each, every device as fast as one of this process's: the Monte
    Carlo time scaled by this process's devices over the cluster's, each worker compiling once
    (in parallel: the compile time is one worker's), ``task_s`` [s] per task spread over the
    workers and ``start_s`` [s] to start or join the cluster.  An estimate: it does not know the
    workers' own speed or network."""
    speedup = max(1, int(workers)) * max(1, int(worker_devices)) / max(1, jax.device_count())
    mc_s = est.monte_carlo_s / speedup
    overhead = WorkCost("tasks", calls=int(tasks) / max(1, int(workers)), call_s=float(task_s))
    others = sum(c.wall_s for c in est.costs)
    return dataclasses.replace(
        est,
        monte_carlo_s=mc_s,
        setup_s=est.setup_s + float(start_s),
        costs=(*est.costs, overhead),
        wall_s=est.setup_s + float(start_s) + est.compile_s + mc_s + others + overhead.wall_s,
    )
