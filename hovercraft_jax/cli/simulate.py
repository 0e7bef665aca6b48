"""``hovercraft-mc simulate``: one vehicle's run, its CSV and the paper's single-run figures."""

from __future__ import annotations

import argparse
import io
from pathlib import Path

import numpy as np

from ..core.params import RunSettings, VehicleParams, is_multiple
from ..core.reference import Circle
from ..core.simulate import single_run
from ..study.build import cell_warning, check_references, d_feasibility_warning, nominal_run, reference_margin
from ..util.io import atomic_write_text
from .common import (
    UsageError,
    add_output_options,
    add_study_options,
    check_output_dir,
    enable_x64,
    eprint,
    float_triple,
    nonneg_float,
    positive_float,
    study_cell,
)

ORDER = 10
#: the command name and its line in ``hovercraft-mc --help`` (read without importing this module)
COMMAND = "simulate"
HELP = "simulate one vehicle (a circle, or a cell of a study); write trajectory.csv and figures"

COLUMNS = ("t", "x", "y", "theta", "vx", "vy", "omega", "x_ref", "y_ref", "theta_d", "Fs", "Fp")
#: the circle options, which a study sets instead (refused with --study)
CIRCLE_OPTIONS = ("radius", "speed", "duration", "noise", "disturbance", "velocity")
_DEFAULTS = {"radius": 2.0, "speed": 0.5, "duration": 60.0, "noise": 0.0, "disturbance": 0.0, "velocity": "state"}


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


def csv_text(cols: dict) -> str:
    """The trajectory CSV (header ``COLUMNS``, one row per control sample): each value as the
    shortest text that reads back to it in its own dtype (``0.04``, not ``0.0399999991``)."""
    columns = [[str(v) for v in np.asarray(cols[c])] for c in COLUMNS]
    buf = io.StringIO()
    buf.write(",".join(COLUMNS) + "\n")
    for row in zip(*columns, strict=True):
        buf.write(",".join(row) + "\n")
    return buf.getvalue()


def _circle_run(args: argparse.Namespace) -> tuple[dict, str]:
    for name, value in _DEFAULTS.items():
        if getattr(args, name) is None:
            setattr(args, name, value)
    Ts = RunSettings().Ts
    if not is_multiple(args.duration, Ts):  # the rule of RunSettings and of the study check
        raise UsageError(f"--duration = {args.duration!r}: allowed is a positive multiple of run.Ts = {Ts!r} s")
    run_settings = RunSettings(duration=args.duration, velocity=args.velocity)
    check_output_dir(args.out, force=args.force)
    enable_x64(args.x64)
    ref = Circle(radius=args.radius, speed=args.speed)
    warning = d_feasibility_warning(
        f"--radius {args.radius:g} --speed {args.speed:g}",
        reference_margin(ref, VehicleParams(), duration=args.duration, family=run_settings.family),
    )
    if warning:
        eprint(warning)
    x, y, th = args.start or (0.0, 0.0, 0.0)
    cols = single_run(
        reference=ref,
        X0=[x, y, th, 0.0, 0.0, 0.0],
        seed=args.seed or 0,
        run=run_settings,
        noise=args.noise,
        disturbance=args.disturbance,
    )
    return cols, f"(R = {args.radius:g} m, v = {args.speed:g} m/s)"


def _study_run(args: argparse.Namespace, study: object, i: int) -> tuple[dict, str]:
    check_output_dir(args.out, force=args.force)
    enable_x64(args.x64)
    check_references(study)  # the first JAX arrays: after the precision is set (as sweep)
    warning = cell_warning(study, i)
    if warning:
        eprint(warning)
    X0 = None if args.start is None else [*args.start, 0.0, 0.0, 0.0]
    cols = nominal_run(study.cells()[i], study.settings, seed=study.settings.seed, X0=X0)
    return cols, f"({Path(study.path).name}, {study.cell_label(i)})"


def run(args: argparse.Namespace) -> int:
    chosen = study_cell(args, CIRCLE_OPTIONS, overrides={"seed": args.seed})
    cols, title = _circle_run(args) if chosen is None else _study_run(args, *chosen)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "trajectory.csv", csv_text(cols))
    written = [out / "trajectory.csv"]
    if not args.no_figures:
        from ..figures import common, runs  # matplotlib: only when drawing

        common.use_agg()
        written += runs.single_run_figures(cols, out, title=title)
    e = np.hypot(cols["x"] - cols["x_ref"], cols["y"] - cols["y_ref"])
    half = cols["t"] >= cols["t"][-1] / 2
    print(f"final error {e[-1]:.4f} m; max error over the second half {e[half].max():.4f} m")
    for w in written:
        print(f"wrote {w}")
    return 0
