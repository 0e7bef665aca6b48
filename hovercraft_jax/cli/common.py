"""Shared CLI helpers: one-line errors with exit status 2, option parsers, the shared option
groups (``--out/--force/--resume/--quick/--no-figures/--x64/--dry-run``), the one output-folder
check (with a write probe), the signal handling of long runs and the text of an estimate."""

from __future__ import annotations

import argparse
import importlib
import math
import os
import signal
import sys
import threading
import time
from pathlib import Path
from types import ModuleType, TracebackType
from typing import Any, NoReturn

from ..util.clock import process_age

__all__ = [
    "figure_module",
    "UsageError",
    "OneLineParser",
    "positive_float",
    "nonneg_float",
    "float_triple",
    "enable_x64",
    "add_output_options",
    "positive_count",
    "eprint",
    "add_dry_run",
    "add_study_options",
    "study_cell",
    "StopOnSignal",
    "estimate_lines",
    "wall_parts",
    "command_seconds",
    "human_bytes",
    "human_seconds",
    "add_cluster_options",
    "cluster_options",
]


#: when this module was imported: the start where /proc cannot tell the process's
_IMPORTED = time.perf_counter()


def command_seconds() -> float:
    """Seconds this process has run so far [s] (from /proc; elsewhere since the CLI was imported):
    what a fresh ``hovercraft-mc`` process spends before its work (the interpreter, the imports,
    the validation), which an estimate counts as setup.  In a process that ran other work first
    (a test session) it over-counts."""
    return process_age() or time.perf_counter() - _IMPORTED


class UsageError(Exception):
    """Bad input found by a command: reported as one line, exit status 2."""


class OneLineParser(argparse.ArgumentParser):
    """``argparse`` parser whose errors are one line (no usage dump) and exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def positive_float(text: str) -> float:
    value = _float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def nonneg_float(text: str) -> float:
    value = _float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return value


def float_triple(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected x,y,theta (three numbers), got {text!r}")
    return tuple(_float(p) for p in parts)  # type: ignore[return-value]


def figure_module(name: str) -> ModuleType:
    """``hovercraft_jax.figures.<name>``, imported on first use with the Agg backend set (matplotlib
    loads slowly: a command pays for it only when it draws)."""
    importlib.import_module("hovercraft_jax.figures.common").use_agg()
    return importlib.import_module(f"hovercraft_jax.figures.{name}")


def enable_x64(on: bool) -> None:
    """Switch JAX to float64 (must run before any array is made)."""
    if on:
        import jax  # lazy: set before any array is made, only when asked

        jax.config.update("jax_enable_x64", True)


def eprint(*args: Any, end: str = "\n", flush: bool = False) -> None:
    print(*args, file=sys.stderr, end=end, flush=flush)


def add_output_options(
    p: argparse.ArgumentParser,
    *,
    what: str = "output folder",
    resume: bool = False,
    quick: str | None = None,
    figures: bool = True,
    x64: bool = True,
) -> None:
    """The options every writing command shares: ``--out DIR`` and ``--force``, and on request
    ``--resume``, ``--quick`` (with its help text), ``--no-figures`` and ``--x64``."""
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help=what)
    p.add_argument("--force", action="store_true", help="write into a non-empty DIR, replacing its results")
    if resume:
        p.add_argument("--resume", action="store_true", help="continue an interrupted run in DIR")
    if quick is not None:
        p.add_argument("--quick", action="store_true", help=quick)
    if figures:
        p.add_argument("--no-figures", action="store_true", help="skip the figures")
    if x64:
        p.add_argument("--x64", action="store_true", help="run in float64")


def add_dry_run(p: argparse.ArgumentParser) -> None:
    """``--dry-run``: validate, time short probes, print the estimate, write nothing."""
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="validate, then print cells, vehicles, simulated vehicle-seconds and the estimated wall time, "
        "peak memory and disk (from short timed probes, one of each kind of work); writes nothing",
    )


def add_study_options(p: argparse.ArgumentParser, what: str) -> None:
    """``--study STUDY.toml`` and ``--cell I``: ``what`` (e.g. "simulate one vehicle of") one cell
    of a study file, validated as ``sweep`` validates it."""
    p.add_argument(
        "--study",
        type=Path,
        default=None,
        metavar="STUDY.toml",
        help=f"{what} cell I of a study file (its reference, vehicle, plant, gains, run settings, levels; "
        "validated as sweep validates it); the options marked 'not with --study' are then refused",
    )
    p.add_argument("--cell", type=int, default=None, metavar="I", help="the cell of --study (default 0)")


def study_cell(args: argparse.Namespace, conflicts: tuple[str, ...], overrides: dict[str, Any] | None = None) -> Any:
    """``(study, i)`` for the options of :func:`add_study_options`: the study
    loaded and validated as ``sweep`` loads it (``overrides``: ``[study]`` values from options, e.g.
    ``seed``), ``i`` the cell; :class:`UsageError` for an option of ``conflicts`` (dest names) given
    with ``--study``, ``--cell`` without it, or a cell that does not exist; None without ``--study``."""
    if args.study is None:
        if args.cell is not None:
            raise UsageError(f"--cell = {args.cell}: allowed only with --study (a cell of a study file)")
        return None
    given = [c for c in conflicts if getattr(args, c) is not None]
    if given:
        names = ", ".join("--" + c.replace("_", "-") for c in given)
        raise UsageError(
            f"{names} with --study = {str(args.study)!r}: allowed is --study alone (the study sets "
            "these; edit its [scenario], or drop --study)"
        )
    from ..analyses.study_file import load_study_file  # the study layer loads JAX: only with --study

    study = load_study_file(args.study, overrides=overrides)
    n = len(study.cells())
    i = 0 if args.cell is None else args.cell
    if not 0 <= i < n:
        raise UsageError(
            f"--cell = {args.cell}: allowed is a cell index 0 .. {n - 1} ({args.study} has {n} cell{'s' * (n != 1)})"
        )
    return study, i


class StopOnSignal:
    """SIGINT/SIGTERM during a long run: the first asks the run to stop between chunks (calling
    the object says whether it was asked); a second stops the process at once (within
    milliseconds, even while the main thread waits on XLA) with exit status 130 (SIGINT) or 143
    (SIGTERM).  Every file is written atomically, so the files left are valid; the run folder's
    lock is released by the OS.  A context manager (restores the previous handlers).

    ``interrupt=True`` (commands that cannot stop between chunks): the first signal stops at
    once too, as ``KeyboardInterrupt`` (SIGINT, exit 130) or ``SystemExit(143)`` (SIGTERM)."""

    def __init__(self, message: str, *, interrupt: bool = False) -> None:
        self.message = message
        self.interrupt = interrupt
        self.signum: int | None = None
        self._count = 0
        self._old: dict[int, Any] = {}
        self._wakeup_old = -1
        self._fds: tuple[int, int] | None = None

    def __call__(self) -> bool:
        return self.signum is not None

    @property
    def status(self) -> int:
        """The exit status of a stopped run: 130 (SIGINT) or 143 (SIGTERM)."""
        return 128 + int(self.signum or signal.SIGINT)

    def _handler(self, signum: int, frame: Any) -> None:
        if self.signum is None:
            self.signum = signum
            print(f"\n{self.message}", file=sys.stderr, flush=True)
            if self.interrupt:
                if signum == signal.SIGINT:
                    raise KeyboardInterrupt
                raise SystemExit(128 + signum)

    def _watch(self, fd: int) -> None:
        """Read the signal numbers the C-level handler writes (no need for the main thread)."""
        while True:
            try:
                data = os.read(fd, 16)
            except OSError:
                return
            if not data:
                return
            for signum in data:
                if signum not in (signal.SIGINT, signal.SIGTERM):
                    continue
                self._count += 1
                if self._count >= 2:
                    try:
                        os.write(2, b"\nsecond signal: stopped at once; finished cells are kept (use --resume)\n")
                    finally:
                        os._exit(128 + signum)

    def __enter__(self) -> StopOnSignal:
        for s in (signal.SIGINT, signal.SIGTERM):
            self._old[s] = signal.signal(s, self._handler)
        r, w = os.pipe()
        os.set_blocking(w, False)
        self._fds = (r, w)
        self._wakeup_old = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        threading.Thread(target=self._watch, args=(r,), daemon=True, name="second-signal").start()
        return self

    def __exit__(self, tp: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        signal.set_wakeup_fd(self._wakeup_old)
        for s, h in self._old.items():
            signal.signal(s, h)
        if self._fds is not None:
            os.close(self._fds[1])  # the watcher reads EOF and ends
            self._fds = None


def human_bytes(n: float) -> str:
    """``n`` bytes as text (``12.3 MB``)."""
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if abs(n) < 1000 or unit == "TB":
            return f"{n:,.0f} {unit}" if unit == "B" else f"{n:,.1f} {unit}"
        n /= 1000
    return f"{n:.1f} TB"  # pragma: no cover


def human_seconds(t: float) -> str:
    """``t`` seconds as text (``42 s``, ``3.5 min``, ``2.1 h``, ``4.0 days``)."""
    if t < 120:
        return f"{t:.1f} s" if t < 10 else f"{t:.0f} s"
    if t < 7200:
        return f"{t / 60:.1f} min"
    if t < 3 * 86400:
        return f"{t / 3600:.1f} h"
    return f"{t / 86400:.1f} days"


def _per_call(t: float) -> str:
    """A short time as text (``12 ms``, ``0.25 s``)."""
    return f"{t * 1000:.0f} ms" if t < 0.1 else f"{t:.2f} s" if t < 10 else human_seconds(t)


def wall_parts(est: Any) -> str:
    """What an :class:`~hovercraft_jax.study.run_cost.Estimate`'s wall time is made of, as text:
    the setup (start, validation, probes), the compilations, the Monte Carlo chunks and each
    other kind of work (calls x seconds per call)."""
    r = est.rates
    parts = []
    if est.setup_s > 0:
        parts.append(f"setup and probes {human_seconds(est.setup_s)}")
    parts.append(f"{est.compilations} compilation(s) ~ {human_seconds(est.compile_s)}")
    if r.s_per_vehicle_sample > 0:
        parts.append(
            f"Monte Carlo ~ {human_seconds(est.monte_carlo_s)} at "
            f"{1 / max(r.s_per_vehicle_sample, 1e-30):,.0f} vehicle-samples/s"
        )
    for c in est.costs:
        if c.calls:
            parts.append(f"{c.label} {c.calls:,.0f} x {_per_call(c.call_s)}")
    return " + ".join(parts)


def estimate_lines(est: Any, *, what: str = "", head: str | None = None) -> list[str]:
    """The text of an :class:`~hovercraft_jax.study.run_cost.Estimate` (two lines; ``head``
    replaces the first, the work counted in cells and vehicles)."""
    r = est.rates
    first = head or (
        f"{what}{est.cells} cells x {est.vehicles:,} vehicles, {est.vehicle_seconds:,.0f} simulated vehicle-seconds "
        f"({est.vehicle_samples:,} vehicle-samples)"
    )
    return [
        first,
        f"estimate: wall ~ {human_seconds(est.wall_s)} ({wall_parts(est)}), "
        f"peak memory ~ {human_bytes(est.peak_memory_bytes)}, disk ~ {human_bytes(est.disk_bytes)} "
        f"(from {r.basis}; figures not included)",
    ]


def positive_count(name: str, value: int | None) -> None:
    """Refuse ``--name`` < 1 (None: not given)."""
    if value is not None and value < 1:
        raise UsageError(f"--{name} = {value}: allowed is an integer >= 1")


def add_cluster_options(p: argparse.ArgumentParser) -> None:
    """``--scheduler ADDRESS`` / ``--workers N`` (one of them) and ``--block B``: the cells' blocks
    run as tasks on a Dask cluster (the ``cluster`` extra; docs/how-to/cluster.md), this process
    alone writing the output folder."""
    g = p.add_argument_group('cluster (pip install "hovercraft-jax[cluster]"; docs/how-to/cluster.md)')
    g.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run the cells as tasks on the Dask scheduler at ADDRESS (tcp://host:8786; started with "
        "`dask scheduler` and `dask worker`, dask-jobqueue, ...); this process writes every file",
    )
    g.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="run the cells as tasks on a local Dask cluster of N worker processes (one thread each, each "
        "with its share of the CPU devices)",
    )
    g.add_argument(
        "--block",
        type=int,
        default=None,
        metavar="B",
        help="with --scheduler/--workers: the most vehicles per task (default: the chunk); a larger cell "
        "is split into blocks that run in parallel (the results are the same, bit for bit)",
    )


def cluster_options(args: argparse.Namespace, *, group: bool = False) -> Any:
    """The :class:`~hovercraft_jax.study.cluster.ClusterOptions` of :func:`add_cluster_options`
    (None: neither option given); :class:`UsageError` for both, a count < 1, ``--block`` alone, an
    address that is not ``[PROTOCOL://]HOST:PORT``, or with ``group`` (a ``jax.distributed`` process
    group is set up: one or the other)."""
    from ..study.cluster import ClusterOptions  # the study layer loads JAX: only when asked

    positive_count("workers", args.workers)
    positive_count("block", args.block)
    if args.scheduler is not None and args.workers is not None:
        raise UsageError(
            f"--scheduler = {args.scheduler!r} with --workers = {args.workers}: allowed is one of them "
            "(an existing scheduler, or a local cluster of N workers)"
        )
    if args.scheduler is None and args.workers is None:
        if args.block is not None:
            raise UsageError(f"--block = {args.block}: allowed only with --scheduler or --workers")
        return None
    if args.scheduler is not None:
        _, _, port = args.scheduler.rpartition("://")[2].rpartition(":")
        if not (port.isdigit() and 1 <= int(port) <= 65535):
            raise UsageError(
                f"--scheduler = {args.scheduler!r}: allowed is [PROTOCOL://]HOST:PORT, e.g. tcp://host:8786"
            )
    if group:
        raise UsageError(
            "--scheduler/--workers with a multi-process run (HOVERCRAFT_NUM_PROCESSES set): allowed is one "
            "of them (Dask tasks, or one jax.distributed program)"
        )
    return ClusterOptions(scheduler=args.scheduler, workers=args.workers, block=args.block)
