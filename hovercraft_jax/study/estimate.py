"""Up-front estimates of a run: cells, vehicles, simulated vehicle-seconds, wall time, peak
memory and disk.

:func:`probe` times a short run of one cell (its first cell, at the study's chunk size, for a
short horizon) and measures what a vehicle costs (:class:`Rates`); :func:`extrapolate` scales
that linearly in vehicle-samples to a whole study (:class:`Estimate`).  A real sweep feeds
:func:`extrapolate` with the rates of its own first chunks (:func:`rates_from_run`), so the
estimate at the start of a run and ``--dry-run``'s are the same computation.

Model: wall = compile + vehicle-samples x seconds per vehicle-sample (padding of the last chunk
included); memory = the process after compiling + every cell's per-vehicle results (a sweep
keeps them for ``samples.npz``) twice (the stacked copy) + two chunks in flight; disk = the
compressed cell files + ``samples.npz`` (the same arrays again, traces only for the band cells).
Figures are not included.
"""

from __future__ import annotations

import dataclasses
import io
import math
import resource
import time
from collections.abc import Sequence
from dataclasses import dataclass

import jax
import numpy as np

from ..mc import run_cell, trace_count
from .adaptive import AdaptiveRule
from .build import build_cell
from .parse import Study

__all__ = [
    "Rates",
    "Estimate",
    "probe",
    "rates_from_run",
    "extrapolate",
    "combine",
    "SweepClock",
    "PROBE_VEHICLE_SAMPLES",
]

#: the work of a probe: about this many vehicle-samples per chunk (a second or two on 2 cores)
PROBE_VEHICLE_SAMPLES = 400_000


@dataclass(frozen=True)
class Rates:
    """What a vehicle costs, measured: ``s_per_vehicle_sample`` [s] (steady state),
    ``compile_s`` [s] (one compilation of the chunk function), ``bytes_per_vehicle`` (its
    per-vehicle results in memory, without the trace), ``trace_bytes_per_point`` (per vehicle and
    trace point), ``disk_bytes_per_vehicle`` (compressed, without the trace),
    ``disk_trace_bytes_per_point``, ``base_bytes`` (the process's peak resident memory so far)
    and ``basis`` (how it was measured)."""

    s_per_vehicle_sample: float
    compile_s: float
    bytes_per_vehicle: float
    trace_bytes_per_point: float
    disk_bytes_per_vehicle: float
    disk_trace_bytes_per_point: float
    base_bytes: float
    basis: str


@dataclass(frozen=True)
class Estimate:
    """The estimate of a run: ``cells``, ``vehicles`` (per cell; the largest where it varies),
    ``vehicle_seconds`` [s] simulated, ``vehicle_samples``, ``compilations``, ``compile_s``,
    ``wall_s`` [s], ``peak_memory_bytes``, ``disk_bytes`` and the :class:`Rates` it comes from."""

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


def probe(study: Study, *, chunk: int | None = None, budget: int = PROBE_VEHICLE_SAMPLES) -> Rates:
    """Time a short run of the first cell of ``study``: one chunk of ``min(chunk, vehicles)``
    vehicles (compile + run), then a second one (steady state), over a horizon of about
    ``budget / chunk`` control samples (at most the study's)."""
    s = study.settings
    cfg = study.cells()[0]
    cell = build_cell(cfg, s)
    te = _trace_every(study)
    n_full = cell.run.n_samples()
    size = max(2, min(int(chunk or s.chunk), int(s.vehicles)))
    n = min(n_full, max(25, budget // size))
    if te:
        n = min(n_full, max(te, n // te * te))
    short = dataclasses.replace(cell, run=dataclasses.replace(cell.run, duration=n * float(cell.run.Ts)))
    stamps: list[tuple[int, float, int]] = []
    t0 = time.perf_counter()
    res = run_cell(
        short,
        seed=s.seed,
        cell_index=0,
        vehicles=2 * size,
        chunk=size,
        trace_every=te,
        on_chunk=lambda done, total, sz: stamps.append((done, time.perf_counter(), sz)),
    )
    assert res is not None
    times = {d: t for d, t, _ in stamps}
    size = stamps[-1][2]
    # chunk 1 is queued while chunk 0 runs: its steady time is the gap between the two fetches
    steady = max(times[2] - times[1], 1e-9)
    compile_s = max(times[0] - t0, 0.0)  # chunk 0 is queued once its function is compiled
    basis = f"probe: 2 chunks of {size} vehicles x {n} samples of cell 0"
    return rates_from_run(res, steady_s=steady, vehicle_samples=size * n, compile_s=compile_s, basis=basis)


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


def extrapolate(
    study: Study,
    rates: Rates,
    *,
    chunk: int | None = None,
    devices: int | None = None,
    extra_vehicle_samples: int = 0,
    extra_compilations: int = 0,
    cells: Sequence[int] | None = None,
) -> Estimate:
    """The estimate of running ``cells`` (default: all) of ``study`` at ``rates`` over ``devices``
    (default: every device; the chunk is rounded as :func:`~hovercraft_jax.mc.run_cell` does; an
    adaptive study, ``study.target_ci``, at its most vehicles ``study.vehicles``, in its rounds);
    ``extra_vehicle_samples``: further work at the same rate, ``extra_compilations`` further
    functions compiled once each (e.g. a worst-case search's)."""
    s = study.settings
    cfgs = study.cells()
    idx = range(len(cfgs)) if cells is None else list(cells)
    devices = jax.device_count() if devices is None else int(devices)
    rule = AdaptiveRule.of(s)  # an adaptive sweep: estimated at its most vehicles, round by round
    calls = [int(s.vehicles)] if rule is None else rule.requests(int(chunk or s.chunk))
    size = max(2 * devices, min(int(chunk or s.chunk), calls[0]))
    size = -(-size // devices) * devices
    padded = sum(math.ceil(n / size) * size for n in calls)
    samples, vseconds, trace_points, shapes = 0, 0.0, 0, set()
    for i in idx:
        n = int(round(float(s.duration) / float(cfgs[i].run.Ts)))
        samples += padded * n
        vseconds += s.vehicles * float(s.duration)
        te = _trace_every(study, i)
        trace_points += (n // te) if te else 0
        shapes.add((n, te))
    samples += int(extra_vehicle_samples)
    n_cells = len(idx)
    compute = samples * rates.s_per_vehicle_sample
    compilations = len(shapes) + int(extra_compilations)
    wall = compilations * rates.compile_s + compute
    per_cell = s.vehicles * rates.bytes_per_vehicle
    traces = s.vehicles * rates.trace_bytes_per_point * trace_points
    trace_per_cell = trace_points / max(n_cells, 1)
    in_flight = 2 * size * (rates.bytes_per_vehicle + rates.trace_bytes_per_point * trace_per_cell)
    memory = rates.base_bytes + 2 * n_cells * per_cell + traces + in_flight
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
        wall_s=wall,
        peak_memory_bytes=memory,
        disk_bytes=disk,
        rates=rates,
    )


def combine(estimates: Sequence[Estimate]) -> Estimate:
    """The estimate of running several studies one after the other in one process (times and
    disk add up; memory is the largest, since each sweep's results are released)."""
    if not estimates:
        raise ValueError("estimates: allowed is at least one")
    e0 = estimates[0]
    return Estimate(
        cells=sum(e.cells for e in estimates),
        vehicles=max(e.vehicles for e in estimates),
        vehicle_seconds=sum(e.vehicle_seconds for e in estimates),
        vehicle_samples=sum(e.vehicle_samples for e in estimates),
        compilations=sum(e.compilations for e in estimates),
        compile_s=sum(e.compile_s for e in estimates),
        wall_s=sum(e.wall_s for e in estimates),
        peak_memory_bytes=max(e.peak_memory_bytes for e in estimates),
        disk_bytes=sum(e.disk_bytes for e in estimates),
        rates=e0.rates,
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
