"""The ``hovercraft-mc`` command.  Each subcommand lives in its own module of this
package with ``add_parser(subparsers)`` and ``run(args) -> int``."""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

from .common import UsageError, OneLineParser

__all__ = ["main", "UsageError"]

#: subcommand name -> module (relative to this package), in --help order
COMMANDS = {
    "simulate": ".simulate",
    "feasibility": ".feasibility",
    "sweep": ".sweep",
}


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="hovercraft-mc",
        description="Monte Carlo robustness analyser for the discrete-input RC-hovercraft "
        "tracking law of Chaos et al. (2013).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True
    for name, mod in COMMANDS.items():
        importlib.import_module(mod, __name__).add_parser(sub)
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
