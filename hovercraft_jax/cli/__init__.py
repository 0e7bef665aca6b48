"""The ``hovercraft-mc`` command.

Each subcommand lives in its own module of this package and defines
``add_parser(subparsers)`` (which sets ``run`` as the parser's default) and, as literal
top-level constants, ``COMMAND`` (its name), ``HELP`` (its line in ``--help``) and an
integer ``ORDER`` (its place there).  Modules are discovered by reading those constants
from their source (:func:`command_table`), so adding a command means adding a module, and
``hovercraft-mc --help`` or ``--version`` imports no command (neither JAX nor matplotlib):
only the command being run is imported.

Devices: XLA:CPU runs this elementwise work on one core per device, so on the CPU
backend the command splits every Monte Carlo chunk over ``os.cpu_count()`` forced
host devices (``XLA_FLAGS=--xla_force_host_platform_device_count=N``, set before
JAX starts).  Results are bit-identical whatever the count.  Set
``HOVERCRAFT_CPU_DEVICES=K`` to choose K, or put your own
``--xla_force_host_platform_device_count`` in ``XLA_FLAGS`` (then it is left alone).
On a CPU with AVX-512 it also asks XLA for 512-bit vectors
(``--xla_cpu_prefer_vector_width=512``; XLA's default is 256): the same results bit for bit,
about 1.3-1.6x the rate here (results/bench/NOTES.md); your own value of that flag is left alone.
On a GPU machine the GPUs are the devices and these settings do nothing.

Several processes (hosts): ``HOVERCRAFT_COORDINATOR``, ``HOVERCRAFT_NUM_PROCESSES`` and
``HOVERCRAFT_PROCESS_ID`` make ``sweep`` one process of a group (:mod:`.processes`).
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
import traceback
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..util.provenance import package_version
from ..util.source import literal_constants
from ..util.xla_flags import cpu_has_avx512, cpu_xla_flags
from .common import OneLineParser, UsageError
from .processes import PROCESS_VARS, ProcessStartError, process_group, start_processes

__all__ = [
    "main",
    "UsageError",
    "Command",
    "command_table",
    "build_parser",
    "internal_error_line",
    "one_line_warnings",
    "DEBUG_VAR",
]

#: set (to anything but 0) to see the traceback of an internal error
DEBUG_VAR = "HOVERCRAFT_DEBUG"


@dataclass(frozen=True)
class Command:
    """A subcommand as its module declares it: ``name`` (``COMMAND``), ``help`` (``HELP``),
    ``order`` (``ORDER``, default 100) and ``module`` (the module's name in this package)."""

    name: str
    help: str
    order: int
    module: str


def command_table() -> list[Command]:
    """Every subcommand, in ``--help`` order, read from its module's source: a module of this
    package with a literal ``COMMAND`` is a command."""
    commands = []
    for info in pkgutil.iter_modules(__path__):
        if info.name.startswith("_"):
            continue
        consts = literal_constants(Path(__path__[0]) / f"{info.name}.py")
        if isinstance(consts.get("COMMAND"), str):
            commands.append(
                Command(consts["COMMAND"], str(consts.get("HELP", "")), int(consts.get("ORDER", 100)), info.name)
            )
    return sorted(commands, key=lambda c: (c.order, c.name))


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The ``hovercraft-mc`` parser.  Only the command that ``argv`` names (its first argument that
    is a command's name) is imported and given its full parser; the others are listed with their
    help line (``argv`` None: every command is imported and complete)."""
    parser = OneLineParser(
        prog="hovercraft-mc",
        description="Monte Carlo robustness analyser for the discrete-input RC-hovercraft "
        "tracking law of Chaos et al. (2013).",
    )
    parser.add_argument(
        "--version", action="version", version=f"hovercraft-mc {package_version()}", help="print the version and exit"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True
    commands = command_table()
    names = {c.name for c in commands}
    chosen = None if argv is None else next((a for a in argv if a in names), "")
    for c in commands:
        if chosen is None or c.name == chosen:
            importlib.import_module(f"{__name__}.{c.module}").add_parser(sub)
        else:
            sub.add_parser(c.name, help=c.help)
    return parser


def default_cpu_flags() -> None:
    """Set :func:`cpu_xla_flags` in ``XLA_FLAGS`` for this process and its children (see the
    module docstring), unless JAX is already loaded (then nothing changes: its backends may have
    started, and the flags are read once)."""
    if "jax" in sys.modules:  # JAX may have started its backends (a test process): then nothing changes
        return
    flags = cpu_xla_flags(
        os.environ.get("XLA_FLAGS", ""),
        cpu_devices=os.environ.get("HOVERCRAFT_CPU_DEVICES", ""),
        cpu_count=os.cpu_count() or 1,
        avx512=cpu_has_avx512(),
    )
    if flags:
        os.environ["XLA_FLAGS"] = flags


def one_line_warnings(previous: Any) -> Any:
    """A ``warnings.showwarning`` that prints a warning whose category has ``one_line`` (a study's
    plausibility warning) as ``warning: MESSAGE`` on stderr, and passes any other to ``previous``."""
    if getattr(previous, "one_line", False):
        return previous

    def show(message: Any, category: Any, filename: str, lineno: int, file: Any = None, line: Any = None) -> None:
        if getattr(category, "one_line", False):
            print(f"warning: {message}", file=sys.stderr if file is None else file)
        else:
            previous(message, category, filename, lineno, file, line)

    show.one_line = True  # type: ignore[attr-defined]
    return show


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (2 for bad input)."""
    default_cpu_flags()
    warnings.showwarning = one_line_warnings(warnings.showwarning)
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    args.command_line = ["hovercraft-mc", *argv]  # the run as typed: every run folder's meta.json records it
    try:
        group = process_group(os.environ)
        if group is not None:
            if not getattr(args, "multiprocess", False):
                raise UsageError(
                    f"{PROCESS_VARS[1]} = {group.num_processes}: a multi-process run is made by sweep only; "
                    f"allowed is none of {', '.join(PROCESS_VARS)} for {args.command}"
                )
            start_processes(group)
        return int(args.run(args) or 0)
    except (UsageError, ValueError) as exc:
        print(f"hovercraft-mc {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except ProcessStartError as exc:
        print(f"hovercraft-mc {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"hovercraft-mc {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: one line for the user, the traceback on request
        if os.environ.get(DEBUG_VAR, "") not in ("", "0"):
            traceback.print_exc()
        print(internal_error_line(args, exc), file=sys.stderr)
        return 1


def internal_error_line(args: argparse.Namespace, exc: BaseException) -> str:
    """The one line an unexpected exception of command ``args.command`` becomes: its type and
    message, a request to report it, how to see the traceback, and what to do with the output
    folder it may have left (``--force`` replaces it; a command with ``--resume`` continues it)."""
    cause = f"{type(exc).__name__}: {exc}".strip().splitlines()[0] if str(exc) else type(exc).__name__
    line = (
        f"hovercraft-mc {args.command}: internal error: {cause} -- please report it "
        f"(rerun with {DEBUG_VAR}=1 for the traceback)"
    )
    out = getattr(args, "out", None)
    if out is not None and Path(out).is_dir() and any(Path(out).iterdir()):
        again = (
            "--resume to continue it or --force to replace it" if hasattr(args, "resume") else "--force to replace it"
        )
        line += f"; {str(out)!r} holds an unfinished run: rerun with {again}"
    return line


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
