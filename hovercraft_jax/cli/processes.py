"""A multi-process run (README.md, "Devices and clusters"): three environment variables name
the process group; the CLI joins it (``jax.distributed.initialize``) after parsing the command
line and before any JAX computation.  Then ``jax.devices()`` lists the devices of every
process, the engine splits each chunk's vehicles over all of them and gathers the results to
every process (:func:`hovercraft_jax.mc.engine.run_cell`), so each process writes the same
complete output.

    HOVERCRAFT_COORDINATOR=HOST:PORT   process 0's host (as the others reach it) and a free port
    HOVERCRAFT_NUM_PROCESSES=N         the number of processes, N >= 1
    HOVERCRAFT_PROCESS_ID=I            this process, 0 <= I < N

All three or none.  The CPU backend's cross-process collectives (the gather) use gloo."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from .common import UsageError

__all__ = ["PROCESS_VARS", "ProcessGroup", "ProcessStartError", "process_group", "start_processes"]

COORDINATOR, NUM_PROCESSES, PROCESS_ID = PROCESS_VARS = (
    "HOVERCRAFT_COORDINATOR",
    "HOVERCRAFT_NUM_PROCESSES",
    "HOVERCRAFT_PROCESS_ID",
)


class ProcessStartError(Exception):
    """The process group could not be formed (e.g. a process did not come within JAX's
    initialization timeout, 300 s): reported as one line, exit status 1."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class ProcessGroup:
    """A multi-process run: ``coordinator`` ``HOST:PORT`` of process 0's coordination service,
    ``num_processes`` processes, this one ``process_id``."""

    coordinator: str
    num_processes: int
    process_id: int


def _integer(name: str, text: str, allowed: str, low: int, high: int | None = None) -> int:
    value = int(text) if text.strip().isdigit() else -1
    if value < low or (high is not None and value > high):
        raise UsageError(f"{name} = {text!r}: allowed is {allowed}")
    return value


def process_group(environ: Mapping[str, str]) -> ProcessGroup | None:
    """The process group the variables :data:`PROCESS_VARS` of ``environ`` name (None where
    none is set); :class:`UsageError` for a partial set or a bad value."""
    given = {k: environ[k] for k in PROCESS_VARS if k in environ}
    if not given:
        return None
    missing = [k for k in PROCESS_VARS if k not in given]
    if missing:
        raise UsageError(
            f"{', '.join(given)} set without {', '.join(missing)}: allowed is all of {', '.join(PROCESS_VARS)} "
            "(a multi-process run) or none"
        )
    n = _integer(NUM_PROCESSES, given[NUM_PROCESSES], "an integer >= 1 (the number of processes)", 1)
    i = _integer(PROCESS_ID, given[PROCESS_ID], f"an integer 0 .. {n - 1} ({NUM_PROCESSES} = {n})", 0, n - 1)
    address = given[COORDINATOR].strip()
    host, _, port = address.rpartition(":")
    if not host or not (port.isdigit() and 1 <= int(port) <= 65535):
        raise UsageError(
            f"{COORDINATOR} = {given[COORDINATOR]!r}: allowed is HOST:PORT (process 0's host, a port 1 .. 65535)"
        )
    return ProcessGroup(coordinator=address, num_processes=n, process_id=i)


def start_processes(group: ProcessGroup) -> None:
    """Join ``group`` (blocks until every process has joined); must run before any JAX
    computation.  Sets gloo for the CPU backend's cross-process collectives (it applies only
    to a CPU client; GPUs use their own).  Every local device is used."""
    import jax  # JAX starts here, after the command line is parsed (``--help`` never loads it)

    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    try:
        jax.distributed.initialize(
            coordinator_address=group.coordinator, num_processes=group.num_processes, process_id=group.process_id
        )
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ProcessStartError(
            f"process {group.process_id} of {group.num_processes} could not join the group at "
            f"{COORDINATOR} = {group.coordinator!r}: {first}"
        ) from None
