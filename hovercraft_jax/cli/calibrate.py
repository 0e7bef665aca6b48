"""``hovercraft-mc calibrate``: fit your own craft's parameters to flight logs."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..analyses.calibrate import (
    CORRELATION_LIMIT,
    HOLDABLE,
    RELATIVE_STDERR_LIMIT,
    RMS_LIMIT,
    SUBSTEPS,
    VEHICLE_KEYS,
    WHITENESS_LAGS,
    WHITENESS_P,
    WINDOW_S,
    Calibration,
    CalibrationOptions,
    calibrate,
    check_logs,
    parse_hold,
)
from ..analyses.calibrate.files import delay_sentence, lag_sentence, log_files, save_calibration, study_noise
from ..study.flightlog import read_log
from ..study.run_folder import RunFolder
from .common import StopOnSignal, add_output_options, enable_x64, eprint, figure_module, positive_float

ORDER = 85
#: the command name and its line in ``hovercraft-mc --help`` (read without importing this module)
COMMAND = "calibrate"
HELP = "fit J, b_lin, b_rot, F_fwd, F_rev (and a disturbance per log) to flight logs; write DIR/vehicle.toml"


def _noise_pair(text: str) -> tuple[float, float]:
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected SIGMA_XY,SIGMA_THETA (two numbers), got {text!r}")
    values = tuple(positive_float(p) for p in parts)
    return values  # type: ignore[return-value]


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text!r}")
    return v


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        COMMAND,
        help=HELP,
        description="Fit your craft's yaw inertia J, drags b_lin and b_rot and forward/reverse thrusts F_fwd, "
        "F_rev (and, by default, a constant disturbance dx, dy, dtheta per log) to flight logs by least squares "
        "of simulated against logged pose through the project's plant (1)-(6), multiple shooting over short "
        "windows (Levenberg-Marquardt, Gauss-Newton standard errors). A log is a CSV with header "
        "t,x,y,theta,cs,cp: time on the control grid [s], camera pose [m, m, rad] and fan commands in {-1,0,1} "
        "held over [t, t+Ts); a dropped-frame gap splits it into segments. Parameters a log does not excite, "
        f"or that are confounded (|correlation| >= {CORRELATION_LIMIT}) or undetermined (stderr > "
        f"{RELATIVE_STDERR_LIMIT:g} x |value|), are named and held (the weaker one of a pair). Writes "
        "DIR/vehicle.toml ([vehicle] for a study's vehicle.file, [vehicle.stderr], with --fit-lag [actuator], "
        "the camera noise in a study's units [noise] (level = sqrt(3) x sigma_xy: a uniform half-width), the "
        "quality verdict [calibration], [disturbance.<log stem>]), DIR/calibration.json and figures per log (pose, "
        "residuals, residual histogram). The fit is flagged poor when its residuals are not white (Ljung-Box over "
        f"lags 1-{WHITENESS_LAGS}, p < {WHITENESS_P:g}, per pose component per log) or exceed {RMS_LIMIT:g} x a "
        "given --camera-noise. A bad log (a heading in degrees too) is one line naming its row, exit status 2.",
    )
    p.add_argument("logs", nargs="+", type=Path, metavar="LOG.csv", help="flight log(s), fitted together")
    p.add_argument("--mass", type=positive_float, required=True, metavar="M", help="the craft's weighed mass m [kg]")
    p.add_argument("--arm", type=positive_float, required=True, metavar="L", help="the measured fan lever arm l [m]")
    p.add_argument(
        "--hold",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help=f"do not fit NAME ({', '.join(HOLDABLE)}; a disturbance component holds it in every log), hold it "
        "at VALUE [SI]; also the value a confounded parameter is held at (repeatable)",
    )
    p.add_argument("--no-disturbance", action="store_true", help="fit no disturbance (all held at 0)")
    p.add_argument(
        "--camera-noise",
        type=_noise_pair,
        default=None,
        metavar="SIGMA_XY,SIGMA_THETA",
        help="standard deviation of the camera's position [m] and heading [rad] noise (default: estimated from "
        f"the residuals); when given, a residual RMS above {RMS_LIMIT:g} x it flags the fit poor",
    )
    p.add_argument(
        "--window",
        type=positive_float,
        default=WINDOW_S,
        metavar="SECONDS",
        help=f"multiple-shooting window length [s] (default {WINDOW_S:g})",
    )
    p.add_argument(
        "--substeps",
        type=_positive_int,
        default=SUBSTEPS,
        metavar="N",
        help=f"RK4 steps per control period in the fit (default {SUBSTEPS})",
    )
    p.add_argument(
        "--fit-lag",
        action="store_true",
        help="also fit the fans' first-order lag tau [s] and choose the command delay (0 or 1 samples) by the "
        "likelihood; the lag is kept when a likelihood-ratio test detects it, else tau = 0 and the tau it "
        "excludes is printed; writes [actuator] to vehicle.toml; default: ideal fans, no delay",
    )
    add_output_options(p)
    p.set_defaults(run=run)


def _summary(cal: Calibration) -> list[str]:
    lines = []
    for k in ("m", "l", *VEHICLE_KEYS):
        v = float(getattr(cal.vehicle, k))
        if k in cal.stderr:
            se = cal.stderr[k]
            lines.append(f"  {k:6s} = {v:.5g} +- {se:.2g} ({100 * se / v:.2f} %)")
        else:
            why = "the user's" if k in ("m", "l") else "held"
            lines.append(f"  {k:6s} = {v:.5g} ({why})")
    for lf in cal.logs:
        parts = [
            f"{k} = {d:+.4g}" + ("" if math.isnan(s) else f" +- {s:.2g}")
            for k, d, s in zip(("dx", "dy", "dtheta"), lf.disturbance, lf.disturbance_stderr, strict=True)
        ]
        lines.append(f"  disturbance {lf.log.stem}: " + ", ".join(parts))
    if cal.lag_test is not None:
        lines.append(f"  actuator: {lag_sentence(cal)}")
        lines.append(f"    {delay_sentence(cal)}")
        costs = ", ".join(f"{f['fans']}/{f['delay']}: {f['deviance']:.2f}" for f in cal.actuator_fits)
        lines.append(f"    deviance (-2 log likelihood + const) of each candidate (fans/delay): {costs}")
    how = "estimated" if cal.sigma_estimated else "given"
    lines.append(
        f"  residual RMS {cal.residual_rms[0]:.3g} m, {cal.residual_rms[1]:.3g} rad; camera noise ({how}) "
        f"{cal.sigma[0]:.3g} m, {cal.sigma[1]:.3g} rad (standard deviations); {cal.windows.count} windows; "
        f"fit {cal.wall_s:.1f} s"
    )
    level, weights = study_noise(cal)
    lines.append(
        f"  camera noise in a study's units: noise.level = {level:.4g} m (sqrt(3) x sigma_xy: a study's noise is "
        f"uniform, level is its half-width), noise.weights = [{', '.join(f'{w:.4g}' for w in weights)}]"
    )
    return lines


def _quality_lines(cal: Calibration) -> list[str]:
    """The quality verdict: ``good`` with the whiteness p-values, or ``POOR`` with its reasons."""
    q = cal.quality
    if q is None:
        return []
    ps = "; ".join(
        f"{stem}: " + ", ".join(f"{t.component} {t.p:.2g}" for t in q.tests if t.log == stem)
        for stem in dict.fromkeys(t.log for t in q.tests)
    )
    ratio = "" if q.rms_ratio is None else f"; residual RMS / given noise {q.rms_ratio[0]:.2f}, {q.rms_ratio[1]:.2f}"
    lines = [f"quality: {q.verdict if q.verdict == 'good' else 'POOR'} (whiteness p-values {ps}{ratio})"]
    lines += [f"  - {r}" for r in q.reasons]
    return lines


def _figures(cal: Calibration, folder: Path) -> list[Path]:
    """The figures of every log (``pose_``, ``residuals_``, ``histogram_<stem>.png``) in ``folder``."""
    figures = figure_module("calibrate")
    data = [
        figures.LogFigureData(
            name=lf.log.stem,
            t=lf.log.t,
            logged=lf.logged,
            simulated=lf.simulated,
            residual=lf.residual,
            sigma=cal.sigma,
            sigma_estimated=cal.sigma_estimated,
        )
        for lf in cal.logs
    ]
    return figures.calibration_figures(data, folder)


def run(args: argparse.Namespace) -> int:
    hold: dict[str, float] = {}
    for text in args.hold:
        name, value = parse_hold(text)
        hold[name] = value
    options = CalibrationOptions(
        m=args.mass,
        l=args.arm,
        hold=hold,
        disturbance=not args.no_disturbance,
        window_s=args.window,
        substeps=args.substeps,
        camera_noise=args.camera_noise,
        fit_lag=args.fit_lag,
    )
    folder = RunFolder(args.out, "calibrate")
    folder.check(force=args.force)
    logs = [read_log(p) for p in args.logs]  # a bad log: LogError (a ValueError), one line, exit 2
    check_logs(logs)
    enable_x64(args.x64)
    with folder.open(command=args.command_line, inputs=log_files(logs), options=options) as out:
        with StopOnSignal("interrupted: no results written (meta.json says complete = false)", interrupt=True):
            cal = calibrate(logs, options, progress=lambda msg: eprint(msg, flush=True))
        written = save_calibration(out, cal)
        figures = [] if args.no_figures else _figures(cal, out.path)
        out.finish(figures=figures, quality=cal.quality.verdict if cal.quality else None, converged=cal.converged)
    print("calibrated vehicle:")
    for line in _summary(cal):
        print(line)
    for h in cal.held:
        print(f"held {h.name} = {h.value:g}: {h.reason}")
    for line in _quality_lines(cal):
        print(line)
    if not cal.converged:
        print("warning: the last fit stopped before its convergence criterion; the estimates may be rough")
    for w in [*written, *figures]:
        print(f"wrote {w}")
    return 0
