"""``hovercraft-mc feasibility``: feasible and D-feasible margins and the mean and peak speed of a
circle, or of a study cell's reference."""

from __future__ import annotations

import argparse
import json
import math

from ..core.feasibility import d_feasibility_margin, feasibility_margin
from ..core.params import VehicleParams
from ..core.reference import Circle, path_speeds
from ..study.build import (
    cell_feasibility_margin,
    cell_margin,
    cell_speeds,
    cell_warning,
    check_references,
    plant_of,
)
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
        ref = Circle(radius=args.radius, speed=args.speed)
        veh = VehicleParams()
        horizon = 2 * math.pi * args.radius / args.speed  # one lap
        dm = float(d_feasibility_margin(ref, veh, horizon=horizon))
        fm = float(feasibility_margin(ref, veh, horizon=horizon))
        speeds = path_speeds(ref, horizon=horizon)
        res = {"radius": args.radius, "speed": args.speed}
        head = f"R = {args.radius:g} m, v = {args.speed:g} m/s"
    else:
        study, i = chosen
        check_references(study)
        warning = cell_warning(study, i)
        if warning:
            eprint(warning)
        cfg = study.cells()[i]
        dm, fm = cell_margin(cfg, study.settings), cell_feasibility_margin(cfg, study.settings)
        speeds = cell_speeds(cfg, study.settings)
        vehicle = "plant" if plant_of(cfg) is not None else "vehicle"
        res = {"study": study.path, "cell": i, "horizon": float(study.settings.duration), "for": vehicle}
        head = f"{study.path}: {study.cell_label(i)}, [0, {study.settings.duration:g}] s, for its nominal {vehicle}"
    res.update(d_feasibility_margin=dm, feasibility_margin=fm, d_feasible=dm > 0, feasible=fm > 0)
    res.update(mean_speed=speeds.mean, peak_speed=speeds.peak, speed_span=speeds.span, periodic=speeds.periodic)
    if args.json:
        print(json.dumps(res))
    else:
        over = f"one period, {speeds.span:.4g} s" if speeds.periodic else f"[0, {speeds.span:g}] s: no period"
        print(head)
        print(f"feasibility margin   {fm:+.4f}  ({'feasible' if fm > 0 else 'NOT feasible'})")
        print(f"D-feasibility margin {dm:+.4f}  ({'D-feasible' if dm > 0 else 'NOT D-feasible'})")
        print(f"path speed           mean {speeds.mean:.4g} m/s, peak {speeds.peak:.4g} m/s  (over {over})")
    return 0
