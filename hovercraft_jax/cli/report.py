"""``hovercraft-mc report``: one self-contained HTML file of one or more run folders."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..report import render_report, write_html_report

ORDER = 80
#: the command name and its line in ``hovercraft-mc --help`` (read without importing this module)
COMMAND = "report"
HELP = "one self-contained HTML report of one or more run folders"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        COMMAND,
        help=HELP,
        description="Write one self-contained, offline HTML file of the run folders DIR ... (the --out folder of "
        "any command: sweep, check-theorem6, worst-case, tail, tune, replay, calibrate, simulate, bench, "
        "sensitivity), with a table of contents: what was run (command, study, versions, commit, date, wall "
        "time, machine), the verdicts with their rules and sensitivity, the tables with their intervals, every "
        "figure embedded, the warnings the run printed and the command that reproduces it. Nothing is computed.",
    )
    p.add_argument("folders", nargs="+", type=Path, metavar="DIR", help="a run folder (several: one report)")
    p.add_argument("--out", type=Path, required=True, metavar="FILE.html", help="the report to write")
    p.add_argument("--force", action="store_true", help="replace FILE.html if it exists")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    html = render_report(args.folders)
    path = write_html_report(args.out, html, force=args.force)
    print(f"wrote {path} ({len(html.encode('utf-8')) / 1e6:.2f} MB, {len(args.folders)} run folder(s))")
    return 0
