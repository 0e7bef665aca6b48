"""The calibration's files: ``vehicle.toml`` (what a study's ``vehicle.file`` reads: the
``[vehicle]`` table and its ``[vehicle.stderr]``, with ``--fit-lag`` the ``[actuator]`` table,
the camera noise in a study's units ``[noise]``, the quality verdict ``[calibration]`` and one
``[disturbance.<log stem>]`` per log) and the JSON record of everything (``calibration.json``),
written into the run folder by :func:`save_calibration` (the run's provenance is its ``meta.json``).

A study's noise is uniform: component i is ``level * weights[i] * u``, ``u`` uniform in
[-1, 1], whose standard deviation is ``level * weights[i] / sqrt(3)``.  So a camera of
standard deviations ``(sigma_xy, sigma_theta)`` is ``level = sqrt(3) sigma_xy`` [m] and
``weights = [1, 1, sigma_theta / sigma_xy, 0, 0, 0]`` (x, y, theta, vx, vy, omega: the camera
measures the pose only; the velocities are the study's ``run.velocity``)."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ...study.flightlog import FlightLog
from ...study.run_folder import RunFolder
from .options import TAU_PROFILE_MAX
from .problem import DISTURBANCE_KEYS
from .quality import QUALITY_RULE
from .run import Calibration

__all__ = [
    "VEHICLE_TOML_KEYS",
    "toml_key",
    "study_noise",
    "lag_sentence",
    "delay_sentence",
    "vehicle_toml",
    "calibration_record",
    "log_files",
    "save_calibration",
]

#: the keys of ``[vehicle]``, in the study file's names and order
VEHICLE_TOML_KEYS = ("m", "J", "l", "b_lin", "b_rot", "F_fwd", "F_rev")

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def toml_key(name: str) -> str:
    """``name`` as a TOML key: bare when it may be, else a quoted basic string."""
    return name if _BARE.match(name) else json.dumps(name)


def _num(v: float) -> str:
    return repr(float(v))


def study_noise(cal: Calibration) -> tuple[float, list[float]]:
    """The camera noise in a study's units (module docstring): ``noise.level`` [m] and
    ``noise.weights`` (x, y, theta, vx, vy, omega)."""
    sxy, sth = cal.sigma
    return math.sqrt(3.0) * sxy, [1.0, 1.0, sth / sxy, 0.0, 0.0, 0.0]


def lag_sentence(cal: Calibration) -> str:
    """The fan-lag result in words (``--fit-lag``), for the console and the file's comment."""
    test = cal.lag_test
    if test is None:
        return "ideal fans (no --fit-lag)"
    if test.note:
        return f"the fan lag could not be fitted ({test.note}); ideal fans"
    lr = f"likelihood ratio {test.statistic:.4g} {'>' if test.detected else '<='} {test.threshold:.3g}"
    if test.detected:
        se = f" +- {cal.tau_stderr:.2g}" if cal.tau_stderr is not None else " (at the fit's lower limit)"
        return f"fan lag tau = {cal.tau:.4g}{se} s ({lr})"
    if test.bound is None:
        return f"no fan lag detectable ({lr}); no tau below {TAU_PROFILE_MAX:g} s is excluded; ideal fans"
    return f"no fan lag detectable ({lr}): tau < {test.bound:.3g} s at 95 % (larger tau excluded); ideal fans"


def delay_sentence(cal: Calibration) -> str:
    """The command delay in words (``--fit-lag``): how well the logs tell the two apart."""
    t = cal.lag_test
    text = f"command delay {cal.delay} sample(s) (the other delay's deviance is {t.delay_margin:.3g} higher"
    if t.delay_determined:
        return text + ")"
    return text + f", below {t.threshold:.3g}: weakly determined, a fan lag and a one-sample delay look alike)"


def _actuator_lines(cal: Calibration) -> list[str]:
    """``[actuator]`` (``--fit-lag`` only): the fan time constant and the command delay."""
    if cal.lag_test is None:
        return []
    tau = cal.tau if cal.lag_test.detected else 0.0
    what = "fitted fan time constant [s]" if cal.lag_test.detected else "fan time constant [s]: 0, ideal fans"
    costs = ", ".join(f"{f['fans']} fans, delay {f['delay']}: {f['deviance']:.2f}" for f in cal.actuator_fits)
    return [
        "",
        "[actuator]",
        f"# {lag_sentence(cal)}",
        f"# deviance (-2 log likelihood + const) of each candidate: {costs}",
        f"tau = {_num(tau)}  # {what}",
        f"# {delay_sentence(cal)}",
        f"delay = {int(cal.delay)}  # command delay [samples] (0 or 1): the delay of the least deviance",
    ]


def _noise_lines(cal: Calibration) -> list[str]:
    """``[noise]``: the camera noise as a study's uniform half-width (module docstring)."""
    level, weights = study_noise(cal)
    source = "estimated from the residuals" if cal.sigma_estimated else "given by --camera-noise"
    return [
        "",
        "[noise]",
        f"# the camera noise ({source}): standard deviations sigma_xy = {cal.sigma[0]:.4g} m, sigma_theta = "
        f"{cal.sigma[1]:.4g} rad;",
        "# a study's noise is uniform in +-level x weight, and a uniform of half-width a has standard deviation",
        "# a / sqrt(3): so level = sqrt(3) sigma_xy, and theta's weight is sigma_theta / sigma_xy; the velocities'",
        '# weights are 0: the camera measures the pose (with run.velocity = "fd" the velocities are its differences)',
        f"level = {_num(level)}  # sqrt(3) * sigma_xy [m]",
        f"weights = [{', '.join(_num(w) for w in weights)}]  # (x, y, theta, vx, vy, omega)",
    ]


def _calibration_lines(cal: Calibration) -> list[str]:
    """``[calibration]``: the fit's quality verdict and its reasons."""
    q = cal.quality
    if q is None:
        return []
    return [
        "",
        "[calibration]",
        f"# {QUALITY_RULE}",
        f"quality = {json.dumps(q.verdict)}",
        "reasons = [" + ", ".join(json.dumps(r) for r in q.reasons) + "]",
    ]


def vehicle_toml(cal: Calibration) -> str:
    """The text of ``vehicle.toml``: ``[vehicle]`` with all 7 parameters [SI] (m and l the
    user's, held ones at their held value), ``[vehicle.stderr]`` with the fitted ones'
    standard errors, with ``--fit-lag`` ``[actuator]`` (``tau`` [s], 0 when no lag is
    detectable, ``delay`` [samples]), ``[noise]`` (``level`` [m], ``weights``: the camera
    noise in a study's units), ``[calibration]`` (``quality``, ``reasons``),
    ``[disturbance.<stem>]`` per log with ``dx, dy, dtheta`` (0 when held or not fitted)."""
    held = ", ".join(h.name for h in cal.held) or "none"
    lines = [
        "# written by hovercraft-mc calibrate from " + ", ".join(lf.log.stem for lf in cal.logs),
        f"# m and l are the user's; held (not fitted): {held}",
        "[vehicle]",
        *(f"{k} = {_num(getattr(cal.vehicle, k))}" for k in VEHICLE_TOML_KEYS),
        "",
        "[vehicle.stderr]",
        *(f"{k} = {_num(cal.stderr[k])}" for k in VEHICLE_TOML_KEYS if k in cal.stderr),
        *_actuator_lines(cal),
        *_noise_lines(cal),
        *_calibration_lines(cal),
    ]
    for lf in cal.logs:
        lines += ["", f"[disturbance.{toml_key(lf.log.stem)}]"]
        lines += [f"{k} = {_num(v)}" for k, v in zip(DISTURBANCE_KEYS, lf.disturbance, strict=True)]
    return "\n".join(lines) + "\n"


def _clean(v: Any) -> Any:
    """JSON-ready: arrays to lists, non-finite floats to None."""
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, np.ndarray):
        return _clean(v.tolist())
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def _lag_record(cal: Calibration) -> dict[str, Any]:
    t = cal.lag_test
    return {
        "statistic": t.statistic,
        "threshold": t.threshold,
        "detected": t.detected,
        "tau_fit_s": t.tau_fit,
        "tau_bound_s": t.bound,
        "bound_threshold": t.bound_threshold,
        "delay_margin": t.delay_margin,
        "delay_determined": t.delay_determined,
        "note": t.note,
        "summary": lag_sentence(cal),
        "delay_summary": delay_sentence(cal),
    }


def _quality_record(cal: Calibration) -> dict[str, Any] | None:
    q = cal.quality
    if q is None:
        return None
    return {
        "verdict": q.verdict,
        "reasons": list(q.reasons),
        "rule": QUALITY_RULE,
        "rms_ratio": None if q.rms_ratio is None else dict(zip(("xy", "theta"), q.rms_ratio, strict=True)),
        "whiteness": [
            {
                "log": t.log,
                "component": t.component,
                "q": t.q,
                "p": t.p,
                "n": t.n,
                "rho": t.rho,
                "rho_white": t.rho0,
                "passed": t.passed,
            }
            for t in q.tests
        ],
    }


def calibration_record(cal: Calibration) -> dict[str, Any]:
    """Every estimate and standard error, the correlation matrix, the held parameters and why,
    the residual RMS against the camera-noise level, windows, segments and wall time [s] (the
    provenance is the run folder's ``meta.json``)."""
    opt = cal.options
    win = cal.windows
    logs = []
    for j, lf in enumerate(cal.logs):
        lg = lf.log
        sel = win.log == j
        logs.append(
            {
                "path": lg.path,
                "stem": lg.stem,
                "rows": int(lg.t.shape[0]),
                "Ts": lg.Ts,
                "duration_s": lg.duration,
                "segments": [
                    {"rows": [a, b], "t": [float(lg.t[a]), float(lg.t[b - 1])], "initial_state": X0}
                    for (a, b), X0 in zip(lg.segments, lf.initial_states, strict=True)
                ],
                "warmup_rows": win.warmup,
                "disturbance": dict(zip(DISTURBANCE_KEYS, lf.disturbance, strict=True)),
                "disturbance_stderr": dict(zip(DISTURBANCE_KEYS, lf.disturbance_stderr, strict=True)),
                "windows": [
                    {"start_row": int(s), "rows": int(n), "segment": int(g)}
                    for s, n, g in zip(win.start[sel], win.rows[sel], win.segment[sel], strict=True)
                ],
                "residual_rms": {
                    "xy_m": float(np.sqrt(np.nanmean(lf.residual[:, :2] ** 2))),
                    "theta_rad": float(np.sqrt(np.nanmean(lf.residual[:, 2] ** 2))),
                },
            }
        )
    return _clean(
        {
            "vehicle": {k: getattr(cal.vehicle, k) for k in VEHICLE_TOML_KEYS},
            "stderr": cal.stderr,
            "relative_stderr": {k: se / getattr(cal.vehicle, k) for k, se in cal.stderr.items()},
            "user": {"m": opt.m, "l": opt.l, "hold": dict(opt.hold)},
            "fitted": list(cal.names),
            "correlation": {"names": list(cal.names), "matrix": cal.correlation},
            "held": [{"name": h.name, "value": h.value, "reason": h.reason} for h in cal.held],
            "confounded": list(cal.confounded),
            "camera_noise": {
                "sigma_xy_m": cal.sigma[0],
                "sigma_theta_rad": cal.sigma[1],
                "estimated": cal.sigma_estimated,
            },
            "residual_rms": {"xy_m": cal.residual_rms[0], "theta_rad": cal.residual_rms[1]},
            "variance_factor": cal.variance_factor,
            "fit": {
                "method": "Levenberg-Marquardt, multiple shooting, Gauss-Newton covariance",
                "window_s": opt.window_s,
                "window_rows": win.length,
                "windows": win.count,
                "substeps": opt.substeps,
                "disturbance": opt.disturbance,
                "fit_lag": opt.fit_lag,
                "iterations": list(cal.iterations),
                "converged": cal.converged,
                "skipped_segments": [list(s) for s in win.skipped],
            },
            "actuator": {
                "tau_s": cal.tau,
                "tau_stderr_s": cal.tau_stderr,
                "lag": bool(cal.lag_test is not None and cal.lag_test.detected),
                "delay_samples": cal.delay,
                "candidates": list(cal.actuator_fits),
                "lag_test": None if cal.lag_test is None else _lag_record(cal),
            },
            "noise_study_units": dict(zip(("level", "weights"), study_noise(cal), strict=True)),
            "quality": _quality_record(cal),
            "logs": logs,
            "wall_s": cal.wall_s,
        }
    )


def log_files(logs: Sequence[FlightLog]) -> dict[str, Path]:
    """The logs a calibration read (label: the path as given -> file), for ``meta.json``'s ``inputs``."""
    return {lg.path: Path(lg.path) for lg in logs}


def save_calibration(run: RunFolder, cal: Calibration) -> list[Path]:
    """Write ``vehicle.toml`` (:func:`vehicle_toml`) and ``calibration.json``
    (:func:`calibration_record`) into the open run folder ``run``; returns their paths."""
    return [
        run.write_text("vehicle.toml", vehicle_toml(cal)),
        run.write_json("calibration.json", calibration_record(cal)),
    ]
