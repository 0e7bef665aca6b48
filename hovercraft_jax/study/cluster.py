"""Sweep cells as tasks on a Dask cluster (``pip install "hovercraft-jax[cluster]"``).

A task is one *block*: the vehicles ``[start, start + n)`` of one cell (a cell larger than a block
is split, so a cell of 10^6 vehicles spreads over the cluster too).  Vehicle ``i`` of cell ``c``
draws everything from ``vehicle_key(seed, c, i)`` whatever its chunk, device or process
(:mod:`hovercraft_jax.mc.engine`), so the blocks of a cell, concatenated in vehicle order, are
the arrays one process computes, bit for bit.  Workers only compute: **the client alone writes
the run folder** (:mod:`.sweep` through :class:`~.run_folder.RunFolder`), so the lock, the cell
checksums, ``--resume`` and ``verify`` are those of an in-process run.

* Dask reschedules the task of a worker that died (killed, pre-empted, out of memory); the
  result is the same bytes.  Each task start is logged as a scheduler event, so the run counts
  the tasks that ran more than once (:attr:`DaskExecutor.stats`).
* A task that raises stops the run with one line naming the cell, its vehicles and the cause;
  the cells finished before are kept (``--resume``).
* Workers must build every cell: the client ships every file of ``meta.json``'s ``inputs`` (their
  bytes, with the recorded SHA-256) and each worker checks them before any work
  (:func:`prepare_inputs`): a file at its recorded path must have the recorded hash; one missing
  there is written from the shipped bytes (a worker without the client's file system).
* At connect, and again in every task (for workers that join later), a worker whose package,
  JAX, jaxlib, NumPy or Python version differs from the client's is refused with one line.

``distributed`` is imported when an executor starts, never by importing this module.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib
import importlib.util
import math
import os
import platform
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import jax
import numpy as np

from ..util.io import atomic_write_bytes
from ..util.xla_flags import DEVICE_FLAG, set_flag
from .adaptive import AdaptiveRule, Stopping, decide
from .parse import Study
from .sweep import run_cell_config

__all__ = [
    "ClusterError",
    "ClusterOptions",
    "Block",
    "WorkerSetup",
    "DaskExecutor",
    "package_versions",
    "version_mismatch",
    "prepare_inputs",
    "run_block",
    "blocks_of",
    "merge_blocks",
    "worker_setup",
    "tasks_of",
    "cluster_size",
]

#: the scheduler event topic each task start is logged under (its key and process id)
EVENT_TOPIC = "hovercraft-task-start"
#: the distributions whose versions a worker must share with the client
VERSIONED = ("hovercraft-jax", "jax", "jaxlib", "numpy")


class ClusterError(Exception):
    """The cluster could not run the work: no scheduler at the address, a worker of another
    version, an input file that differs, a task that raised.  One line, exit status 1."""


@dataclasses.dataclass(frozen=True)
class ClusterOptions:
    """Where the tasks run: ``scheduler`` (``tcp://host:8786``, an existing Dask scheduler) or
    ``workers`` (a ``LocalCluster`` of that many worker processes on this machine, one thread
    each); ``block``: the most vehicles per task (None: the study's chunk)."""

    scheduler: str | None = None
    workers: int | None = None
    block: int | None = None

    def __post_init__(self) -> None:
        if (self.scheduler is None) == (self.workers is None):
            raise ValueError("ClusterOptions: allowed is exactly one of scheduler and workers")


@dataclasses.dataclass(frozen=True)
class Block:
    """One task: vehicles ``start .. start + vehicles - 1`` of cell ``cell``, run as ``request``
    vehicles (>= ``vehicles``, cut after: every block of a run then has one compiled shape) in
    chunks of ``chunk``; ``round``: the adaptive round it belongs to (0 without one)."""

    cell: int
    start: int
    vehicles: int
    request: int
    chunk: int
    round: int = 0


@dataclasses.dataclass(frozen=True)
class WorkerSetup:
    """What every task carries besides its block: the study, the client's precision (``x64``),
    its versions (:func:`package_versions`), the run's ``inputs`` records (``meta.json``'s: label ->
    ``{"path", "sha256"}``) and their bytes (label -> bytes); ``devices``: the CPU devices a
    worker of a ``LocalCluster`` was given (None: the worker's own); ``uid``: this setup, made once
    on the client (a worker keeps the study's cells under it)."""

    study: Study
    x64: bool
    versions: Mapping[str, str]
    inputs: Mapping[str, Mapping[str, Any]]
    files: Mapping[str, bytes]
    devices: int | None = None
    uid: str = dataclasses.field(default_factory=lambda: os.urandom(8).hex())

    @property
    def token(self) -> str:
        """A digest of the setup's inputs and versions (a worker prepares each setup once)."""
        h = hashlib.sha256(repr(sorted(self.versions.items())).encode())
        for label in sorted(self.inputs):
            h.update(f"{label}\0{self.inputs[label].get('path')}\0{self.inputs[label].get('sha256')}".encode())
        return h.hexdigest()[:16]


@functools.cache
def package_versions() -> dict[str, str]:
    """The versions a worker must share with the client: :data:`VERSIONED` and Python's major.minor
    (read once per process: the metadata look-ups cost milliseconds, and a task pays them)."""
    meta = importlib.import_module("importlib.metadata")
    out = {}
    for name in VERSIONED:
        try:
            out[name] = meta.version(name)
        except meta.PackageNotFoundError:
            out[name] = "not installed"
    out["python"] = ".".join(platform.python_version_tuple()[:2])
    return out


def version_mismatch(client: Mapping[str, str], worker: Mapping[str, str], where: str) -> str | None:
    """One line naming the first version in which ``worker`` (at ``where``) differs from ``client``
    (None: they agree)."""
    for name, want in client.items():
        got = worker.get(name)
        if got != want:
            return (
                f"worker {where}: {name} {got} but the client has {want}; allowed is a worker with the "
                "client's versions (install the same environment on every worker)"
            )
    return None


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def prepare_inputs(inputs: Mapping[str, Mapping[str, Any]], files: Mapping[str, bytes]) -> list[str]:
    """Check, on a worker, every input file of a run against ``meta.json``'s ``inputs`` (label ->
    ``{"path", "sha256"}``): a file at its path must have the recorded SHA-256; a missing one is
    written there from ``files`` (the client's bytes, checked against the same hash first).
    Returns the labels written; :class:`ClusterError` (one line naming the file) otherwise."""
    written = []
    for label, rec in sorted(inputs.items()):
        path, want = Path(str(rec.get("path"))), rec.get("sha256")
        try:
            have = _sha256(path.read_bytes()) if path.is_file() else None
        except OSError:
            have = None
        if have == want:
            continue
        if have is not None:
            raise ClusterError(
                f"{path}: differs on worker {platform.node()} from the file the client read as {label!r} "
                "(its SHA-256 is not meta.json's); allowed is the same file on every host"
            )
        data = files.get(label)
        if data is None or _sha256(data) != want:
            raise ClusterError(
                f"{path}: the client shipped no intact copy of {label!r}; allowed is the file meta.json hashes"
            )
        atomic_write_bytes(path, data)
        written.append(label)
    return written


#: per worker process: the setups already prepared (token -> labels written)
_PREPARED: dict[str, list[str]] = {}
#: per worker process: the cells of the last setup's study (its uid -> cells), built once
_CELLS: dict[str, list[Any]] = {}


def _worker_ready(setup: WorkerSetup) -> None:
    """Refuse another version; apply the client's precision; check the inputs once per setup."""
    bad = version_mismatch(setup.versions, package_versions(), f"{platform.node()} (pid {os.getpid()})")
    if bad:
        raise ClusterError(bad)
    if bool(jax.config.read("jax_enable_x64")) != setup.x64:
        jax.config.update("jax_enable_x64", setup.x64)
    if setup.token not in _PREPARED:
        _PREPARED[setup.token] = prepare_inputs(setup.inputs, setup.files)


def run_block(setup: WorkerSetup, block: Block) -> dict[str, np.ndarray]:
    """A task, on a worker: the per-vehicle arrays of ``block`` (its ``vehicles`` rows of
    :func:`~.sweep.run_cell_config` from ``block.start``), after :func:`_worker_ready`."""
    try:
        worker = importlib.import_module("distributed").get_worker()
        worker.log_event(EVENT_TOPIC, {"key": worker.get_current_task(), "pid": os.getpid()})
    except ValueError:  # not on a Dask worker (called directly)
        pass
    _worker_ready(setup)
    study = setup.study
    if setup.uid not in _CELLS:
        _CELLS.clear()
        _CELLS[setup.uid] = study.cells()
    cfg = _CELLS[setup.uid][block.cell]
    res = run_cell_config(study, block.cell, cfg, chunk=block.chunk, vehicles=block.request, start=block.start)
    assert res is not None  # no stop() is passed
    return {k: np.asarray(v[: block.vehicles]) for k, v in res.items()}


def blocks_of(cell: int, start: int, vehicles: int, *, block: int, chunk: int, rnd: int = 0) -> list[Block]:
    """The blocks of vehicles ``start .. start + vehicles - 1`` of ``cell``: at most ``block`` each,
    every one requesting at least one chunk (``min(chunk, block)``, one compiled shape for all)."""
    size = max(1, int(block))
    ch = max(1, min(int(chunk), size))
    return [
        Block(cell, s, min(size, start + vehicles - s), max(min(size, start + vehicles - s), ch), ch, rnd)
        for s in range(start, start + vehicles, size)
    ]


def merge_blocks(parts: Sequence[tuple[Block, Mapping[str, np.ndarray]]]) -> dict[str, np.ndarray]:
    """The arrays of a cell's blocks concatenated in vehicle order (the arrays of one run of them all)."""
    ordered = sorted(parts, key=lambda p: p[0].start)
    return {k: np.concatenate([np.asarray(a[k]) for _, a in ordered]) for k in ordered[0][1]}


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text.splitlines()[0]}" if text else type(exc).__name__


def _distributed() -> Any:
    """The ``distributed`` package (:class:`ClusterError` naming the extra when it is missing)."""
    try:
        return importlib.import_module("distributed")
    except ImportError:
        raise ClusterError(
            'the cluster options need Dask\'s "distributed": allowed is an install with the cluster extra '
            '(pip install "hovercraft-jax[cluster]")'
        ) from None


def worker_setup(study: Study, inputs: Mapping[str, Mapping[str, Any]], devices: int | None = None) -> WorkerSetup:
    """The :class:`WorkerSetup` of ``study`` for a run whose ``meta.json`` records ``inputs``: each
    recorded file's bytes read here, on the client, and shipped with the tasks."""
    files = {}
    for label, rec in inputs.items():
        try:
            files[label] = Path(str(rec.get("path"))).read_bytes()
        except OSError as exc:
            raise ClusterError(f"{rec.get('path')}: cannot be read to ship to the workers ({exc})") from None
    return WorkerSetup(study, bool(jax.config.read("jax_enable_x64")), package_versions(), dict(inputs), files, devices)


@dataclasses.dataclass
class _Cell:
    """A cell in flight: its round, the blocks still out in that round, every block back so far."""

    round: int = 0
    out: int = 0
    parts: list[tuple[Block, dict[str, np.ndarray]]] = dataclasses.field(default_factory=list)
    t0: float = 0.0


class DaskExecutor:
    """Blocks of cells as Dask tasks (a context manager: it starts or joins the cluster on enter
    and leaves it on exit).  ``log`` gets one line on connect (the workers, and the dashboard
    address where bokeh is installed).  ``stats``: tasks submitted, task starts seen and tasks
    that ran more than once (a worker died under them), read after the run."""

    def __init__(self, options: ClusterOptions, *, log: Callable[[str], None] | None = None) -> None:
        self.options = options
        self.log = log
        self.client: Any = None
        self.cluster: Any = None
        self.devices: int | None = None
        self.run_id = os.urandom(4).hex()
        self.keys: set[str] = set()
        self.stats: dict[str, int] = {"tasks": 0, "task_starts": 0, "tasks_rerun": 0}

    # ------------------------------------------------------------------ connect
    def __enter__(self) -> DaskExecutor:
        dd = _distributed()
        opts = self.options
        bokeh = importlib.util.find_spec("bokeh") is not None
        try:
            if opts.workers is not None:
                self.devices = max(1, jax.local_device_count() // int(opts.workers))
                env = {"XLA_FLAGS": set_flag(os.environ.get("XLA_FLAGS", ""), DEVICE_FLAG, self.devices)}
                self.cluster = dd.LocalCluster(
                    n_workers=int(opts.workers),
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=":0",  # a free port (none is served without bokeh)
                    silence_logs=40,
                    env=env,
                )
                self.client = dd.Client(self.cluster)
            else:
                self.client = dd.Client(opts.scheduler, timeout="30s")
                self.client.wait_for_workers(1, timeout=120)
        except (OSError, TimeoutError) as exc:
            self.__exit__(None, None, None)
            where = opts.scheduler or f"a LocalCluster of {opts.workers} workers"
            raise ClusterError(f"cannot reach {where}: {_first_line(exc)}") from None
        self.check_versions()
        if self.log is not None:
            where = self.options.scheduler or f"local cluster, {opts.workers} worker process(es)"
            where += f" at {self.client.scheduler.address}" if self.options.scheduler is None else ""
            dash = f"; dashboard {self.client.dashboard_link}" if bokeh else ""
            self.log(f"cluster: {where} ({self.workers()} worker(s) connected){dash}")
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        self.client = self.cluster = None

    def workers(self) -> int:
        """The workers connected now."""
        return len(self.client.scheduler_info(n_workers=-1)["workers"])

    def worker_pids(self) -> dict[str, int]:
        """Worker address -> its process id (each worker asked)."""
        return {a: int(p) for a, p in self.client.run(os.getpid).items()}

    def worker_devices(self) -> int:
        """The fewest JAX devices of a connected worker."""
        return min(self.client.run(jax.local_device_count).values())

    def check_versions(self) -> None:
        """Refuse (:class:`ClusterError`, one line) a connected worker whose versions differ from this process's."""
        mine = package_versions()
        for addr, theirs in sorted(self.client.run(package_versions).items()):
            bad = version_mismatch(mine, theirs, addr)
            if bad:
                raise ClusterError(bad)

    def setup(self, study: Study, inputs: Mapping[str, Mapping[str, Any]]) -> WorkerSetup:
        """The :class:`WorkerSetup` the tasks of ``study`` carry (see :func:`worker_setup`)."""
        return worker_setup(study, inputs, self.devices)

    def block_size(self, study: Study, chunk: int | None) -> int:
        """The most vehicles per task: the option, else the run's chunk."""
        return int(self.options.block or chunk or study.settings.chunk)

    # ------------------------------------------------------------------ tasks
    def _submit(self, setup_f: Any, blocks: Sequence[Block], pending: dict[Any, Block]) -> None:
        for b in blocks:
            # unique per submission: a key Dask has seen names that task's result (another study's)
            key = f"hovercraft-{self.run_id}-{self.stats['tasks']}-c{b.cell}-v{b.start}"
            self.keys.add(key)
            pending[self.client.submit(run_block, setup_f, b, key=key, pure=False)] = b
            self.stats["tasks"] += 1

    def _finished(self, pending: dict[Any, Block]) -> list[tuple[Block, Any]]:
        """The blocks of ``pending`` that finished, with their arrays (waiting up to half a second
        for one; [] if none did), removed from it; :class:`ClusterError` for a task that failed."""
        dd = _distributed()
        try:
            done, _ = dd.wait(list(pending), timeout=0.5, return_when="FIRST_COMPLETED")
        except TimeoutError:
            return []
        out = []
        for f in done:
            if f.status in ("lost", "pending"):
                # its result lived on a worker that died after it finished: Dask recomputes it
                continue
            b = pending.pop(f)
            if f.status != "finished":
                exc = f.exception() if f.status == "error" else None
                why = _first_line(exc) if exc is not None else f"task {f.status}"
                label = f"cell {b.cell} ({b.vehicles} vehicles from {b.start})"
                raise ClusterError(f"{label}: {why}")
            out.append((b, f.result()))
        return out

    def run_cells(
        self,
        setup: WorkerSetup,
        todo: Sequence[int],
        *,
        chunk: int | None = None,
        stop: Callable[[], bool] | None = None,
        on_block: Callable[[Block], None] | None = None,
    ) -> Iterator[tuple[int, dict[str, np.ndarray], Stopping | None, float]]:
        """Run the cells ``todo`` of ``setup.study`` as the sweep runs them (the study's vehicles,
        or with ``study.target_ci`` the adaptive rounds, each round's blocks in parallel and the
        next round submitted when the rule says so); yield ``(cell, arrays, stopping, wall_s)`` as
        each cell finishes, in the order they finish.  Returns early (tasks cancelled) when
        ``stop()`` turns true; ``on_block(block)`` after each block."""
        study = setup.study
        s = study.settings
        rule = AdaptiveRule.of(s)
        rounds = rule.rounds() if rule is not None else [(0, int(s.vehicles))]
        size, ch = self.block_size(study, chunk), int(chunk or s.chunk)
        setup_f = self.client.scatter(setup, broadcast=True, hash=False)
        pending: dict[Any, Block] = {}
        cells = {i: _Cell(t0=time.perf_counter()) for i in todo}

        def start_round(i: int, r: int) -> None:
            blocks = blocks_of(i, *rounds[r], block=size, chunk=ch, rnd=r)
            cells[i].round, cells[i].out = r, len(blocks)
            self._submit(setup_f, blocks, pending)

        for i in todo:
            start_round(i, 0)
        try:
            while pending:
                if stop is not None and stop():
                    return
                for b, arrays in self._finished(pending):
                    c = cells[b.cell]
                    c.parts.append((b, arrays))
                    c.out -= 1
                    if on_block is not None:
                        on_block(b)
                    if c.out:
                        continue
                    merged = merge_blocks(c.parts)
                    got = None if rule is None else decide(merged["ult"], merged["diverged"], rule)
                    if rule is not None and got is None:
                        start_round(b.cell, c.round + 1)
                        continue
                    yield b.cell, merged, got, time.perf_counter() - c.t0
        finally:
            for f in pending:
                f.cancel()
            self.count_reruns()

    def run_blocks(
        self, setup: WorkerSetup, parts: Sequence[tuple[int, int, int]], *, chunk: int, block: int | None = None
    ) -> list[dict[str, np.ndarray]]:
        """The arrays of each ``(cell, start, vehicles)`` of ``parts`` of ``setup.study``, each split
        into blocks of at most ``block`` (default :meth:`block_size`) run in parallel."""
        size = int(block or self.block_size(setup.study, chunk))
        setup_f = self.client.scatter(setup, broadcast=True, hash=False)
        pending: dict[Any, Block] = {}
        owner: dict[tuple[int, int], int] = {}
        for j, (i, start, n) in enumerate(parts):
            blocks = blocks_of(i, start, n, block=size, chunk=chunk)
            owner |= {(b.cell, b.start): j for b in blocks}
            self._submit(setup_f, blocks, pending)
        got: list[list[tuple[Block, dict[str, np.ndarray]]]] = [[] for _ in parts]
        try:
            while pending:
                for b, arrays in self._finished(pending):
                    got[owner[(b.cell, b.start)]].append((b, arrays))
        finally:
            for f in pending:
                f.cancel()
            self.count_reruns()
        return [merge_blocks(g) for g in got]

    def count_reruns(self) -> None:
        """Update :attr:`stats` from the scheduler's task-start events of this executor's tasks."""
        try:
            events = self.client.get_events(EVENT_TOPIC)
        except (OSError, TimeoutError, RuntimeError):  # the scheduler is gone: keep the last count
            return
        starts: dict[str, int] = {}
        for _, msg in events:
            key = msg.get("key") if isinstance(msg, dict) else None
            if key in self.keys:
                starts[key] = starts.get(key, 0) + 1
        self.stats["task_starts"] = sum(starts.values())
        self.stats["tasks_rerun"] = sum(1 for n in starts.values() if n > 1)

    def counts(self) -> dict[str, int]:
        """The task counts so far (:attr:`stats`, a copy): ``since`` of :meth:`record`."""
        self.count_reruns()
        return dict(self.stats)

    def record(self, study: Study, chunk: int | None, *, since: Mapping[str, int] | None = None) -> dict[str, Any]:
        """``meta.json``'s ``cluster``: where the tasks ran, the block size and the task counts
        (those since :meth:`counts` gave ``since``: one run's on an executor that ran others before)."""
        before = since or {}
        return {
            "scheduler": self.options.scheduler or "local",
            "workers": self.workers(),
            "devices_per_worker": self.devices,
            "block": self.block_size(study, chunk),
            **{k: v - int(before.get(k, 0)) for k, v in self.stats.items()},
        }


def tasks_of(study: Study, block: int, cells: int | None = None) -> int:
    """Tasks of a run of ``study`` at ``block`` vehicles per task (adaptive: at the most)."""
    n = int(study.settings.vehicles)
    rule = AdaptiveRule.of(study.settings)
    per_cell = sum(math.ceil(v / block) for _, v in rule.rounds()) if rule else math.ceil(n / block)
    return per_cell * (len(study.cells()) if cells is None else cells)


def cluster_size(options: ClusterOptions) -> tuple[int, int]:
    """(workers, devices per worker) the options give: for ``workers``, without starting them (the
    split :class:`DaskExecutor` makes); for a scheduler, counted on its connected workers now."""
    if options.workers is not None:
        return int(options.workers), max(1, jax.local_device_count() // int(options.workers))
    with DaskExecutor(options) as ex:
        return ex.workers(), ex.worker_devices()
