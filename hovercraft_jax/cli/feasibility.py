"""``hovercraft-mc feasibility``: feasible and D-feasible margins and the mean and peak speed of a
circle, or of a study cell's reference."""

from __future__ import annotations

import argparse
import json

from ..analyses.feasibility import cell_feasibility, circle_feasibility
from .common import UsageError, add_study_options, eprint, positive_float, study_cell

ORDER = 20
#: the command name and its line in ``hovercraft-mc --help`` (read without importing this module)
COMMAND = "feasibility"
HELP = (
    "print the feasibility and D-feasibility margins and the path's mean and peak speed of a circle or "
    "of a study cell's reference"
)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        COMMAND,
        help=HELP,
        description="Feasibility margins (MODEL.md §2) of a circle of radius R at speed v for the default "
        "vehicle over one lap, or, with --study, of cell I's reference for its nominal true plant (plant.*, "
        "else vehicle.*) over [0, study.duration] (the margins sweep writes): the smallest relative slack "
        "over the horizon (positive = condition holds).  Also the path's mean speed (what reference.speed "
        "sets) and peak speed ||p_r'|| [m/s], over one period of a periodic reference, else over "
        "[0, study.duration].",
    )
    add_study_options(p, "the margins of")
    p.add_argument("--radius", type=positive_float, default=None, help="circle radius R [m] (not with --study)")
    p.add_argument("--speed", type=positive_float, default=None, help="reference speed v [m/s] (not with --study)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    chosen = study_cell(args, ("radius", "speed"))
    if chosen is None:
        if args.radius is None or args.speed is None:
            raise UsageError("--radius and --speed: allowed is both (a circle), or --study STUDY.toml")
        f = circle_feasibility(args.radius, args.speed)
    else:
        f = cell_feasibility(*chosen)
    if f.warning:
        eprint(f.warning)
    if args.json:
        print(json.dumps(f.record()))
    else:
        fm, dm, speeds = f.margin, f.d_margin, f.speeds
        over = f"one period, {speeds.span:.4g} s" if speeds.periodic else f"[0, {speeds.span:g}] s: no period"
        print(f.what)
        print(f"feasibility margin   {fm:+.4f}  ({'feasible' if fm > 0 else 'NOT feasible'})")
        print(f"D-feasibility margin {dm:+.4f}  ({'D-feasible' if dm > 0 else 'NOT D-feasible'})")
        print(f"path speed           mean {speeds.mean:.4g} m/s, peak {speeds.peak:.4g} m/s  (over {over})")
    return 0
