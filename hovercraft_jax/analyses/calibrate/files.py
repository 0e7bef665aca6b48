"""The calibration's files: ``vehicle.toml`` (the ``[vehicle]`` table a study's
``vehicle.file`` reads, its ``[vehicle.stderr]`` and one ``[disturbance.<log stem>]`` per
log) and the JSON record of everything (``calibration.json``)."""

from __future__ import annotations

import json
import math
import re
from typing import Any

import numpy as np

from .problem import DISTURBANCE_KEYS
from .run import Calibration

__all__ = ["VEHICLE_TOML_KEYS", "toml_key", "vehicle_toml", "calibration_record"]

#: the keys of ``[vehicle]``, in the study file's names and order
VEHICLE_TOML_KEYS = ("m", "J", "l", "b_lin", "b_rot", "F_fwd", "F_rev")

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def toml_key(name: str) -> str:
    """``name`` as a TOML key: bare when it may be, else a quoted basic string."""
    return name if _BARE.match(name) else json.dumps(name)


def _num(v: float) -> str:
    return repr(float(v))


def vehicle_toml(cal: Calibration) -> str:
    """The text of ``vehicle.toml``: ``[vehicle]`` with all 7 parameters [SI] (m and l the
    user's, held ones at their held value), ``[vehicle.stderr]`` with the fitted ones'
    standard errors, ``[disturbance.<stem>]`` per log with ``dx, dy, dtheta`` (0 when held
    or not fitted)."""
    held = ", ".join(h.name for h in cal.held) or "none"
    lines = [
        "# written by hovercraft-mc calibrate from " + ", ".join(lf.log.stem for lf in cal.logs),
        f"# m and l are the user's; held (not fitted): {held}",
        "[vehicle]",
        *(f"{k} = {_num(getattr(cal.vehicle, k))}" for k in VEHICLE_TOML_KEYS),
        "",
        "[vehicle.stderr]",
        *(f"{k} = {_num(cal.stderr[k])}" for k in VEHICLE_TOML_KEYS if k in cal.stderr),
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


def calibration_record(cal: Calibration, *, environment: dict[str, Any]) -> dict[str, Any]:
    """Every estimate and standard error, the correlation matrix, the held parameters and why,
    the residual RMS against the camera-noise level, windows, segments, wall time and
    provenance (``environment``: :func:`hovercraft_jax.util.provenance.environment`)."""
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
                "lag": cal.tau is not None,
                "delay_samples": cal.delay,
                "candidates": list(cal.actuator_fits),
            },
            "logs": logs,
            "wall_s": cal.wall_s,
            "provenance": environment,
        }
    )
