"""``hovercraft-mc plot``: figures that are not part of one run: the general trajectory's,
the comparison of several sweeps, and a worst-case folder's redrawn."""

from __future__ import annotations

import argparse
from dataclasses import fields
from pathlib import Path
from typing import Any

from ..analyses.general import compare_series, general_data
from ..analyses.worstcase.figure_data import figure_data
from ..analyses.worstcase.run import worstcase_run
from ..study.build import axis_label
from .common import UsageError, figure_module, positive_float

ORDER = 70
#: the command name and its line in ``hovercraft-mc --help`` (read without importing this module)
COMMAND = "plot"
HELP = "draw the general-trajectory figures, compare sweeps, redraw a worst-case folder"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        COMMAND,
        help=HELP,
        description="Figures outside one run. 'general DIR': Figs. 3/11 and 12 of the figure-eight "
        "(DIR/general_inputs.png, DIR/general_error.png, DIR/tracking/*.png). 'compare OUT.png X DIR=LABEL ...': "
        "the ultimate bound against column X of several sweep folders' summary.csv. 'worstcase DIR': redraw a "
        "worst-case output folder's figures from its files.",
    )
    what = p.add_subparsers(dest="what", metavar="WHAT", parser_class=type(p))
    what.required = True
    g = what.add_parser("general", help="Figs. 3/11 and 12 of the figure-eight into DIR")
    g.add_argument("out", type=Path, metavar="DIR", help="folder for the figures (made if missing; files replaced)")
    g.add_argument("--duration", type=positive_float, default=80.0, help="simulated time of each run [s] (default 80)")
    g.set_defaults(run=run_general)
    c = what.add_parser("compare", help="ultimate bound vs X of several sweep folders")
    c.add_argument("out", type=Path, metavar="OUT.png", help="the figure to write")
    c.add_argument("x", metavar="X", help="the summary.csv column on the horizontal axis")
    c.add_argument("folders", nargs="+", metavar="DIR=LABEL", help="a sweep output folder and its legend label")
    c.add_argument("--where", action="append", default=[], metavar="COL=VAL", help="keep only rows with COL = VAL")
    c.add_argument("--title", default="", help="figure title")
    c.add_argument("--log-y", action="store_true", help="logarithmic bound axis")
    c.set_defaults(run=run_compare)
    w = what.add_parser("worstcase", help="redraw a worst-case output folder's figures")
    w.add_argument("folder", type=Path, metavar="DIR", help="a worst-case output folder")
    w.set_defaults(run=run_worstcase)


def _pair(text: str, what: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise UsageError(f"{text!r}: allowed is {what}")
    return key, value


def _shallow(obj: Any) -> dict[str, Any]:
    """A dataclass's fields as a dict (values not copied)."""
    return {f.name: getattr(obj, f.name) for f in fields(obj)}


def run_general(args: argparse.Namespace) -> int:
    data = general_data(duration=args.duration)
    kwargs = _shallow(data) | {"regions": _shallow(data.regions)}
    for path in figure_module("general").general_figures(args.out, **kwargs):
        print(f"wrote {path}")
    return 0


def run_compare(args: argparse.Namespace) -> int:
    pairs = [_pair(f, "DIR=LABEL") for f in args.folders]
    where = dict(_pair(w, "COL=VAL") for w in args.where)
    series = compare_series([Path(d) for d, _ in pairs], [lab for _, lab in pairs], x=args.x, where=where)
    path = figure_module("compare").compare_figure(
        {label: _shallow(s) for label, s in series.items()},
        args.out,
        xlabel=axis_label(args.x),
        title=args.title,
        log_y=args.log_y,
    )
    print(f"wrote {path}")
    return 0


def run_worstcase(args: argparse.Namespace) -> int:
    data = figure_data(worstcase_run(args.folder))
    for path in figure_module("worstcase").worstcase_figures(data, args.folder):
        print(f"wrote {path}")
    return 0
