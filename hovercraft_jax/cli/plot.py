"""``hovercraft-mc plot``: figures that are not part of one run: the general trajectory's,
the comparison of several sweeps, and a sweep's or a worst-case folder's redrawn from its files."""

from __future__ import annotations

import argparse
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..analyses.general import compare_series, general_data
from ..analyses.worstcase.run import worstcase_run
from ..analyses.worstcase.run_figure_data import worstcase_figure_data
from ..mc.summary import SUMMARY_COLUMNS, CellSummary
from ..study import store
from ..study import sweep_figures as sweep_data
from ..study.run_folder import RunFolderError, load_run
from ..study.schema import axis_label
from .common import UsageError, enable_x64, figure_module, positive_float

ORDER = 70
#: the command name and its line in ``hovercraft-mc --help`` (read without importing this module)
COMMAND = "plot"
HELP = "draw the general-trajectory figures, compare sweeps, redraw a sweep's or worst-case folder's figures"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        COMMAND,
        help=HELP,
        description="Figures outside one run. 'general DIR': Figs. 3/11 and 12 of the figure-eight "
        "(DIR/general_inputs.png, DIR/general_error.png, DIR/tracking/*.png). 'compare OUT.png X DIR=LABEL ...': "
        "the ultimate bound against column X of several sweep folders' summary.csv. 'worstcase DIR': redraw a "
        "worst-case output folder's figures from its files. 'sweep DIR': redraw a sweep folder's figures from its "
        "summary.csv and samples.npz (the sample paths simulated again from the study's keys, as the sweep drew "
        "them; nothing else is computed and only the PNG files are rewritten).",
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
    s = what.add_parser("sweep", help="redraw a sweep folder's figures from its files")
    s.add_argument("folder", type=Path, metavar="DIR", help="a sweep output folder")
    s.add_argument(
        "--into", type=Path, default=None, metavar="OUT", help="draw into folder OUT instead of DIR (made if missing)"
    )
    s.set_defaults(run=run_sweep)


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
    for path in figure_module("general").general_figures(args.out, data):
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
    data = worstcase_figure_data(worstcase_run(args.folder))
    for path in figure_module("worstcase").worstcase_figures(data, args.folder):
        print(f"wrote {path}")
    return 0


def stored_sweep_figure_data(folder: Path) -> sweep_data.SweepFigureData:
    """A finished sweep folder's figure data from its files: the bound series of ``summary.csv``,
    the error traces of ``samples.npz`` and the sample paths simulated from the study's keys
    (exactly the vehicles the sweep drew); :class:`RunFolderError` in one line for another kind."""
    run = load_run(folder)
    if run.kind != "sweep":
        raise RunFolderError(f"{folder}: a {run.kind} folder; allowed is a sweep's output folder")
    study = run.study()
    enable_x64(bool(run.meta.x64))
    n_axes = len(study.axes)
    rows = {
        i: CellSummary.from_mapping(
            {c: int(v) if c == "vehicles" else float(v) for c, v in zip(SUMMARY_COLUMNS, f[n_axes:], strict=True)}
        )
        for i, f in store.read_summary(folder, study).items()
    }
    no_bands = replace(study, settings=study.settings, figures=replace(study.figures, bands=()))
    data = sweep_data.sweep_figure_data(no_bands, folder, rows)
    samples = run.arrays("samples.npz") if study.figures.bands else {}
    values = study.cell_values()
    traces = {
        sweep_data.values_label(values[int(i)]) or f"cell {int(i)}": samples["trace"][k]
        for k, i in enumerate(samples.get("trace_cells", ()))
    }
    trace_t = np.arange(next(iter(traces.values())).shape[1]) * study.settings.trace_dt if traces else None
    return replace(data, traces=traces, trace_t=trace_t)


def run_sweep(args: argparse.Namespace) -> int:
    data = stored_sweep_figure_data(args.folder)
    for path in figure_module("sweep").study_figures(data, args.into or args.folder):
        print(f"wrote {path}")
    return 0
