"""``hovercraft-mc simulate``: one vehicle's run, its CSV and the paper's single-run figures."""

from __future__ import annotations

import argparse
import io
from pathlib import Path

import numpy as np

from ..core.params import RunSettings, VehicleParams, is_multiple
from ..core.reference import Circle
from ..core.simulate import single_run
from ..study.build import d_feasibility_warning, reference_margin
from ..util.io import atomic_write_text
from .common import (
    UsageError,
    add_output_options,
    check_output_dir,
    enable_x64,
    eprint,
    float_triple,
    nonneg_float,
    positive_float,
)

ORDER = 10

COLUMNS = ("t", "x", "y", "theta", "vx", "vy", "omega", "x_ref", "y_ref", "theta_d", "Fs", "Fp")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="simulate one vehicle on a circle; write trajectory.csv and figures",
        description="Simulate one vehicle tracking a circle under the paper's controller (MODEL.md). "
        "Writes DIR/trajectory.csv (one row per control sample) and PNG figures like the paper's "
        "Figs. 5-8 and 18.",
    )
    p.add_argument("--radius", type=positive_float, default=2.0, help="circle radius R [m] (default 2)")
    p.add_argument("--speed", type=positive_float, default=0.5, help="reference speed v [m/s] (default 0.5)")
    p.add_argument(
        "--duration",
        type=positive_float,
        default=60.0,
        help=f"simulated time [s], a multiple of the control period Ts = {RunSettings().Ts:g} s (default 60)",
    )
    p.add_argument(
        "--noise",
        type=nonneg_float,
        default=0.0,
        help="measurement-noise amplitude a on every state component (m, rad, m/s, rad/s; default 0)",
    )
    p.add_argument(
        "--disturbance",
        type=nonneg_float,
        default=0.0,
        help="constant input disturbance level (planar norm and yaw bound, m/s^2, rad/s^2; default 0)",
    )
    p.add_argument(
        "--start",
        type=float_triple,
        default=(0.0, 0.0, 0.0),
        metavar="X,Y,THETA",
        help="initial position [m] and heading [rad], at rest (default 0,0,0)",
    )
    p.add_argument(
        "--velocity",
        choices=("state", "fd"),
        default="state",
        help="controller velocity: measured state, or finite differences of measured pose",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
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


def run(args: argparse.Namespace) -> int:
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
    x, y, th = args.start
    cols = single_run(
        reference=ref,
        X0=[x, y, th, 0.0, 0.0, 0.0],
        seed=args.seed,
        run=run_settings,
        noise=args.noise,
        disturbance=args.disturbance,
    )
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "trajectory.csv", csv_text(cols))
    written = [out / "trajectory.csv"]
    if not args.no_figures:
        from ..figures import common, runs  # matplotlib: only when drawing

        common.use_agg()
        written += runs.single_run_figures(cols, out, title=f"(R = {args.radius:g} m, v = {args.speed:g} m/s)")
    e = np.hypot(cols["x"] - cols["x_ref"], cols["y"] - cols["y_ref"])
    half = cols["t"] >= cols["t"][-1] / 2
    print(f"final error {e[-1]:.4f} m; max error over the second half {e[half].max():.4f} m")
    for w in written:
        print(f"wrote {w}")
    return 0
