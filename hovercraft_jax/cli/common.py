"""Shared CLI helpers: one-line errors with exit status 2, option parsers, the shared option
groups (``--out/--force/--resume/--quick/--no-figures/--x64``) and the one output-folder check."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Any, NoReturn

__all__ = [
    "UsageError",
    "OneLineParser",
    "positive_float",
    "nonneg_float",
    "float_triple",
    "enable_x64",
    "add_output_options",
    "check_output_dir",
    "positive_count",
    "eprint",
]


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


def enable_x64(on: bool) -> None:
    """Switch JAX to float64 (must run before any array is made)."""
    if on:
        import jax  # lazy: set before any array is made, only when asked

        jax.config.update("jax_enable_x64", True)


def eprint(*args: Any) -> None:
    print(*args, file=sys.stderr)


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


def check_output_dir(
    out: Path, *, force: bool, resume: bool = False, resumable: bool = False, keep: tuple[str, ...] = ()
) -> None:
    """Refuse an unusable output folder before anything is computed (writes nothing).

    ``resumable``: the command has ``--resume`` (the message offers it); ``keep``: names that
    may be in DIR without making it "not empty" (e.g. a ``.gitignore``)."""
    if resume and force:
        raise UsageError("--resume and --force: allowed is one of them (continue the run in DIR, or replace it)")
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out = {str(out)!r}: exists and is not a folder; allowed is a new or empty folder")
    if out.exists() and any(p.name not in keep for p in out.iterdir()) and not (resume or force):
        more = "add --resume to continue the run in it or " if resumable else ""
        raise UsageError(
            f"--out = {str(out)!r}: the folder is not empty; allowed is a new or empty folder, "
            f"or {more}--force to replace its results"
        )
    if resume and not (out / "study.toml").exists():
        raise UsageError(
            f"--out = {str(out)!r}: holds no study.toml, so there is nothing to --resume; allowed "
            "is the folder of an earlier run"
        )
    probe = out if out.exists() else next((p for p in out.absolute().parents if p.exists()), Path("."))
    if not probe.is_dir():
        raise UsageError(
            f"--out = {str(out)!r}: {str(probe)!r} is not a folder; allowed is a path inside a writable folder"
        )
    if not os.access(probe, os.W_OK | os.X_OK):
        raise UsageError(
            f"--out = {str(out)!r}: {str(probe)!r} is not writable; allowed is a path inside a writable folder"
        )


def positive_count(name: str, value: int | None) -> None:
    """Refuse ``--name`` < 1 (None: not given)."""
    if value is not None and value < 1:
        raise UsageError(f"--{name} = {value}: allowed is an integer >= 1")
