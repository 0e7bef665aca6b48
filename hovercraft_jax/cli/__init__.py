"""The ``hovercraft-mc`` command.

Each subcommand lives in its own module of this package and defines
``add_parser(subparsers)`` (which sets ``run`` as the parser's default) and an
integer ``ORDER`` for its place in ``--help``.  Modules are discovered, so adding a
command means adding a module.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from typing import Sequence

from .common import OneLineParser, UsageError

__all__ = ["main", "UsageError", "build_parser"]


def _command_modules() -> list[object]:
    mods = []
    for info in pkgutil.iter_modules(__path__):
        if info.name.startswith("_") or info.name == "common":
            continue
        mod = importlib.import_module(f"{__name__}.{info.name}")
        if hasattr(mod, "add_parser"):
            mods.append(mod)
    return sorted(mods, key=lambda m: (getattr(m, "ORDER", 100), m.__name__))


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="hovercraft-mc",
        description="Monte Carlo robustness analyser for the discrete-input RC-hovercraft "
        "tracking law of Chaos et al. (2013).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True
    for mod in _command_modules():
        mod.add_parser(sub)  # type: ignore[attr-defined]
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (2 for bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except (UsageError, ValueError) as exc:
        print(f"hovercraft-mc {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"hovercraft-mc {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
