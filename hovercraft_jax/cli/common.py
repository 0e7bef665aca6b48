"""Shared CLI helpers: one-line errors with exit status 2, option parsers, x64 switch."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any, NoReturn

__all__ = ["UsageError", "OneLineParser", "positive_float", "nonneg_float", "float_triple", "enable_x64"]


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
        import jax

        jax.config.update("jax_enable_x64", True)


def eprint(*args: Any) -> None:
    print(*args, file=sys.stderr)
