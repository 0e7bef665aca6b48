"""``hovercraft-mc feasibility``: feasible and D-feasible margins of a circle."""

from __future__ import annotations

import argparse
import json

from ..core.feasibility import d_feasibility_margin, feasibility_margin
from ..core.params import VehicleParams
from ..core.reference import Circle
from .common import positive_float

ORDER = 20


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "feasibility",
        help="print the feasibility and D-feasibility margins of a circle",
        description="Feasibility margins (MODEL.md §2) of a circle of radius R at speed v for the default "
        "vehicle: the smallest relative slack over the horizon (positive = condition holds).",
    )
    p.add_argument("--radius", type=positive_float, required=True, help="circle radius R [m]")
    p.add_argument("--speed", type=positive_float, required=True, help="reference speed v [m/s]")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    ref = Circle(radius=args.radius, speed=args.speed)
    veh = VehicleParams()
    horizon = 2 * 3.141592653589793 * args.radius / args.speed  # one lap
    dm = float(d_feasibility_margin(ref, veh, horizon=horizon))
    fm = float(feasibility_margin(ref, veh, horizon=horizon))
    res = {
        "radius": args.radius,
        "speed": args.speed,
        "d_feasibility_margin": dm,
        "feasibility_margin": fm,
        "d_feasible": dm > 0,
        "feasible": fm > 0,
    }
    if args.json:
        print(json.dumps(res))
    else:
        print(f"R = {args.radius:g} m, v = {args.speed:g} m/s")
        print(f"feasibility margin   {fm:+.4f}  ({'feasible' if fm > 0 else 'NOT feasible'})")
        print(f"D-feasibility margin {dm:+.4f}  ({'D-feasible' if dm > 0 else 'NOT D-feasible'})")
    return 0
