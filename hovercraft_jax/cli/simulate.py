"""``hovercraft-mc simulate``: one vehicle's run, its CSV and the paper's single-run figures."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..analyses.trajectory import CircleRun, VehicleRun, cell_inputs, cell_run, circle_run, save_trajectory
from ..core.params import RunSettings
from ..study.build import check_references
from ..study.run_folder import RunFolder
from .common import (
    add_output_options,
    add_study_options,
    enable_x64,
    eprint,
    figure_module,
    float_triple,
    nonneg_float,
    positive_float,
    study_cell,
)

ORDER = 10
#: the command name and its line in ``hovercraft-mc --help`` (read without importing this module)
COMMAND = "simulate"
HELP = "simulate one vehicle (a circle, or a cell of a study); write trajectory.csv and figures"

#: the circle options, which a study sets instead (refused with --study)
CIRCLE_OPTIONS = ("radius", "speed", "duration", "noise", "disturbance", "velocity")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        COMMAND,
        help=HELP,
        description="Simulate one vehicle tracking a circle under the paper's controller (MODEL.md), or, with "
        "--study, the nominal vehicle of one cell of a study file: its reference, controller model (vehicle.*), "
        "true plant (plant.*), gains, run settings, noise and disturbance levels and fans, without the spreads, "
        "starting at the reference (p_r(0), theta_r(0), p_r'(0)) unless --start. Writes DIR/trajectory.csv "
        "(one row per control sample) and PNG figures like the paper's Figs. 5-8 and 18.",
    )
    add_study_options(p, "simulate the nominal vehicle of")
    p.add_argument(
        "--radius", type=positive_float, default=None, help="circle radius R [m] (default 2; not with --study)"
    )
    p.add_argument(
        "--speed", type=positive_float, default=None, help="reference speed v [m/s] (default 0.5; not with --study)"
    )
    p.add_argument(
        "--duration",
        type=positive_float,
        default=None,
        help=f"simulated time [s], a multiple of the control period Ts = {RunSettings().Ts:g} s (default 60; "
        "not with --study: study.duration)",
    )
    p.add_argument(
        "--noise",
        type=nonneg_float,
        default=None,
        help="measurement-noise amplitude a on every state component (m, rad, m/s, rad/s; default 0; not with --study)",
    )
    p.add_argument(
        "--disturbance",
        type=nonneg_float,
        default=None,
        help="constant input disturbance level (planar norm and yaw bound, m/s^2, rad/s^2; default 0; "
        "not with --study)",
    )
    p.add_argument(
        "--start",
        type=float_triple,
        default=None,
        metavar="X,Y,THETA",
        help="initial position [m] and heading [rad], at rest (default 0,0,0; with --study: the reference's start)",
    )
    p.add_argument(
        "--velocity",
        choices=("state", "fd"),
        default=None,
        help="controller velocity: measured state (default), or finite differences of measured pose (not with --study)",
    )
    p.add_argument("--seed", type=int, default=None, help="random seed (default 0; with --study: study.seed)")
    add_output_options(p)
    p.set_defaults(run=run)


def _figures(r: VehicleRun, folder: Path) -> list[Path]:
    """The paper's single-run figures (Figs. 5-8 and 18) in ``folder``."""
    return figure_module("runs").single_run_figures(r.columns, folder, title=r.title)


def run(args: argparse.Namespace) -> int:
    chosen = study_cell(args, CIRCLE_OPTIONS, overrides={"seed": args.seed})
    circle = None
    if chosen is None:
        circle = CircleRun.given(
            radius=args.radius,
            speed=args.speed,
            duration=args.duration,
            noise=args.noise,
            disturbance=args.disturbance,
            velocity=args.velocity,
            start=args.start,
            seed=args.seed,
        )
    folder = RunFolder(args.out, "simulate")
    folder.check(force=args.force)
    enable_x64(args.x64)
    if chosen is None:
        opened = folder.open(command=args.command_line, circle=circle)
    else:
        study, i = chosen
        check_references(study)  # the first JAX arrays: after the precision is set (as sweep)
        opened = folder.open(command=args.command_line, inputs=cell_inputs(study), cell=i, seed=study.settings.seed)
    with opened as out:
        r = circle_run(circle) if chosen is None else cell_run(*chosen, start=args.start)
        if r.warning:
            eprint(r.warning)
        written = save_trajectory(out, r)
        figures = [] if args.no_figures else _figures(r, out.path)
        out.finish(figures=figures, final_error_m=r.final_error)
    print(f"final error {r.final_error:.4f} m; max error over the second half {r.second_half_max_error:.4f} m")
    for w in [written, *figures]:
        print(f"wrote {w}")
    return 0
