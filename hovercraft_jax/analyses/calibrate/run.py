"""The whole calibration: windows, holds for what the logs do not excite, the fit, the
camera-noise level, the confounding rounds, and the typed :class:`Calibration` result.

Identifiability, in the order applied:

1. *Not excited* (from the commands, before fitting): no forward command (+1) anywhere holds
   ``F_fwd``, no reverse command (-1) holds ``F_rev``, no differential thrust (``cs != cp``)
   holds ``J``, each at its nominal value (MODEL.md's default, or ``--hold``).
2. *Confounded or undetermined* (from the Gauss-Newton covariance of the fitted vehicle and
   disturbance parameters, initial states marginalised out): a pair with
   ``|correlation| >= CORRELATION_LIMIT``, or a parameter whose standard error exceeds
   ``RELATIVE_STDERR_LIMIT |value|``, is flagged; of the flagged the one with the largest
   relative standard error (the weaker determined; a disturbance is held at 0, a vehicle
   parameter at its nominal value) is held and the fit repeated, until nothing is flagged.

The camera-noise level weights the residual channels: given, or estimated from a first
fit's residuals per channel (x and y pooled; theta) and the fit repeated with it.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ...core.params import VehicleParams
from ...study.flightlog import FlightLog
from .fit import FitResult, Layout, covariance, layout, levenberg_marquardt
from .options import CORRELATION_LIMIT, RELATIVE_STDERR_LIMIT, CalibrationOptions
from .problem import DISTURBANCE_KEYS, TAU0, VEHICLE_KEYS, Windows, make_windows

__all__ = ["INITIAL_SIGMA", "Held", "LogFit", "Calibration", "calibrate", "not_excited"]

#: camera-noise level [m, rad] of the first fit when the level is estimated
INITIAL_SIGMA = (0.005, 0.02)


@dataclass(frozen=True)
class Held:
    """A parameter not fitted: its name (``dtheta[stem]`` for a log's disturbance), the value
    it is held at [SI] and why (the user's hold, no excitation, or the confounding or
    standard error that made the rule hold it)."""

    name: str
    value: float
    reason: str


@dataclass(frozen=True)
class LogFit:
    """One log's part of the fit: its constant disturbance (3,) [m/s^2, m/s^2, rad/s^2] and
    standard errors (NaN where held), the simulated pose (n, 3) and residuals simulated minus
    logged (n, 3) [m, m, rad] (NaN on rows no window covers), and the fitted initial state
    (6,) of each segment (NaN for a segment too short to fit)."""

    log: FlightLog
    disturbance: np.ndarray
    disturbance_stderr: np.ndarray
    simulated: np.ndarray
    residual: np.ndarray
    initial_states: np.ndarray


@dataclass(frozen=True)
class Calibration:
    """A calibration's result.

    vehicle: the estimated vehicle (m and l the user's; held parameters at their held value);
    stderr: standard errors [SI] of the fitted vehicle parameters; logs: per-log results;
    names: the fitted vehicle and disturbance parameters, in the order of ``correlation``
    (their correlation matrix); held: every parameter not fitted and why; confounded:
    one line per confounding found (the pair, its correlation, which was held); sigma:
    camera-noise level (sigma_xy [m], sigma_theta [rad]) used as weights, and whether it was
    estimated; residual_rms: RMS of the residuals (xy [m], theta [rad]); variance_factor: the
    weighted residual variance s^2; windows: the shooting windows; iterations: per fit;
    converged: of the last fit; wall_s: wall time [s]; tau: the fitted fan time constant
    [s] (``None``: ideal fans) and tau_stderr; delay: the command delay [samples];
    actuator_fits: with ``--fit-lag``, each candidate actuator model (delay, tau, its
    weighted cost on a common camera-noise level) and which was chosen.
    """

    options: CalibrationOptions
    vehicle: VehicleParams
    stderr: dict[str, float]
    logs: tuple[LogFit, ...]
    names: tuple[str, ...]
    correlation: np.ndarray
    held: tuple[Held, ...]
    confounded: tuple[str, ...]
    sigma: tuple[float, float]
    sigma_estimated: bool
    residual_rms: tuple[float, float]
    variance_factor: float
    windows: Windows
    iterations: tuple[int, ...]
    converged: bool
    wall_s: float
    tau: float | None = None
    tau_stderr: float | None = None
    delay: int = 0
    actuator_fits: tuple[dict, ...] = ()

    def held_names(self) -> tuple[str, ...]:
        """Names of the held parameters."""
        return tuple(h.name for h in self.held)


def _global_names(logs: Sequence[FlightLog]) -> list[str]:
    return [*VEHICLE_KEYS, "tau", *(f"{k}[{lg.stem}]" for lg in logs for k in DISTURBANCE_KEYS)]


class _LagUndetermined(Exception):
    """The fan time constant is flagged by the identifiability rules: fit ideal fans instead."""


def not_excited(commands: np.ndarray) -> list[tuple[str, str]]:
    """(parameter, reason) for each vehicle parameter the fan commands (n, 2) do not excite."""
    out = []
    if not np.any(commands == 1):
        out.append(("F_fwd", "no forward thrust (+1) is ever commanded: F_fwd is not excited"))
    if not np.any(commands == -1):
        out.append(("F_rev", "no reverse thrust (-1) is ever commanded: F_rev is not excited"))
    if not np.any(commands[:, 0] != commands[:, 1]):
        out.append(("J", "no differential thrust (cs != cp) is ever commanded: the yaw inertia J is not excited"))
    return out


def _estimate_sigma(fit: FitResult, win: Windows, sigma: tuple[float, float]) -> tuple[float, float]:
    """Per-channel residual standard deviation [m, rad], corrected for the fitted unknowns."""
    e = fit.residuals.reshape(win.count, win.length, 3) * np.asarray([sigma[0], sigma[0], sigma[1]])
    mask = win.mask.astype(bool)
    dof = 1.0 - int(fit.free.sum()) / fit.n_residuals
    xy = np.sqrt(np.sum(e[mask][:, :2] ** 2) / (2 * mask.sum() * dof))
    th = np.sqrt(np.sum(e[mask][:, 2] ** 2) / (mask.sum() * dof))
    return float(xy), float(th)


def _global_stats(fit: FitResult, lay: Layout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Values [SI], standard errors and relative standard errors of the global unknowns."""
    G = lay.n_global
    cov = covariance(fit, lay)
    nv = lay.n_vehicle
    value = fit.theta[:G].copy()
    value[:nv] = np.exp(value[:nv])
    se_raw = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    se = se_raw.copy()
    se[:nv] = value[:nv] * se_raw[:nv]  # delta method: se(p) = p se(ln p)
    rel = np.full(G, np.inf)
    nz = value != 0
    rel[nz] = se[nz] / np.abs(value[nz])
    rel[:nv] = se_raw[:nv]
    return value, se, rel


def _correlation(fit: FitResult, lay: Layout, idx: np.ndarray) -> np.ndarray:
    cov = covariance(fit, lay)[np.ix_(idx, idx)]
    sd = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
    return cov / np.outer(sd, sd)


def _fit_model(
    logs: tuple[FlightLog, ...], options: CalibrationOptions, say: Callable[[str], None], *, lag: bool, delay: int
) -> Calibration:
    """One actuator model's calibration (ideal fans, or a fitted fan lag; a command delay)."""
    t_start = time.perf_counter()
    win = make_windows(logs, window_s=options.window_s, delay=delay)
    lay = layout(win, len(logs))
    names = _global_names(logs)
    nv, G = lay.n_vehicle, lay.n_global
    nominal = options.nominal
    theta = np.zeros(lay.size)
    theta[: len(VEHICLE_KEYS)] = np.log([float(getattr(nominal, k)) for k in VEHICLE_KEYS])
    theta[len(VEHICLE_KEYS)] = np.log(TAU0)
    free = np.ones(lay.size, bool)
    free[len(VEHICLE_KEYS)] = lag  # ideal fans: tau is inert
    for k in range(win.count):
        theta[lay.initial(k)] = win.x0[k]
    held: list[Held] = []

    def hold(i: int, value: float, reason: str) -> None:
        theta[i] = np.log(value) if i < nv else value
        free[i] = False
        held.append(Held(names[i], float(value), reason))

    for key, value in options.hold.items():
        if key in VEHICLE_KEYS:
            hold(VEHICLE_KEYS.index(key), value, "held by --hold")
        else:
            for j in range(len(logs)):
                hold(lay.disturbance(j).start + DISTURBANCE_KEYS.index(key), value, "held by --hold")
    if not options.disturbance:
        for i in range(nv, G):
            if free[i]:
                hold(i, 0.0, "disturbance not fitted (--no-disturbance)")
    commands = win.commands[win.mask.astype(bool)]
    for key, reason in not_excited(commands):
        i = VEHICLE_KEYS.index(key)
        if free[i]:
            hold(i, float(getattr(nominal, key)), reason + f"; held at its nominal {float(getattr(nominal, key)):g}")

    kw = dict(m=options.m, l=options.l, substeps=options.substeps, lag=lag)
    sigma = options.camera_noise or INITIAL_SIGMA
    iterations: list[int] = []

    def run_fit(label: str) -> FitResult:
        say(f"{label}: {int(free.sum())} unknowns, {win.count} windows of up to {win.length} rows")
        f = levenberg_marquardt(
            theta, free, win, lay, sigma=sigma, progress=lambda i, c: say(f"  iteration {i}: cost {c:.6g}"), **kw
        )
        iterations.append(f.iterations)
        theta[:] = f.theta
        return f

    fit = run_fit("fit")
    if options.camera_noise is None:
        sigma = _estimate_sigma(fit, win, sigma)
        say(f"camera noise estimated: {sigma[0]:.3g} m, {sigma[1]:.3g} rad")
        fit = run_fit("refit with the estimated camera noise")
    confounded: list[str] = []
    while True:
        value, se, rel = _global_stats(fit, lay)
        idx = np.flatnonzero(free[:G])
        C = _correlation(fit, lay, idx)
        flagged: dict[int, str] = {}
        stronger: set[int] = set()
        for a in range(len(idx)):
            for b in range(a + 1, len(idx)):
                c = C[a, b]
                if abs(c) >= CORRELATION_LIMIT:
                    i, j = idx[a], idx[b]
                    weak, strong = (i, j) if rel[i] >= rel[j] else (j, i)
                    msg = (
                        f"{names[i]} and {names[j]} are confounded (correlation {c:+.3f}, limit "
                        f"{CORRELATION_LIMIT}): {names[weak]} is the weaker determined (relative stderr "
                        f"{rel[weak]:.3g} vs {rel[strong]:.3g})"
                    )
                    flagged.setdefault(weak, msg)
                    stronger.add(strong)
        for i in idx:
            if rel[i] > RELATIVE_STDERR_LIMIT and i not in flagged and i not in stronger:
                flagged[i] = f"{names[i]}: standard error {se[i]:.3g} exceeds |value| {abs(value[i]):.3g}"
        for i in list(flagged):
            if i in stronger:  # the weaker of one pair, the stronger of another: hold the other only
                del flagged[i]
        if not flagged:
            break
        if lag and len(VEHICLE_KEYS) in flagged:
            say(f"{flagged[len(VEHICLE_KEYS)]}: the fan lag is not determined; ideal fans instead")
            raise _LagUndetermined(flagged[len(VEHICLE_KEYS)])
        for i, why in flagged.items():
            at = float(getattr(nominal, names[i])) if i < nv else 0.0
            confounded.append(f"{why}; {names[i]} held at {at:g}")
            say(confounded[-1])
            hold(i, at, why)
        which = ", ".join(names[i] for i in flagged)
        fit = run_fit(f"refit with {which} held")

    value, se, _ = _global_stats(fit, lay)
    idx = np.flatnonzero(free[:G])
    vehicle = VehicleParams(m=options.m, l=options.l, **{k: float(value[i]) for i, k in enumerate(VEHICLE_KEYS)})
    tau = float(value[len(VEHICLE_KEYS)]) if lag else None
    tau_se = float(se[len(VEHICLE_KEYS)]) if lag else None
    stderr = {k: float(se[i]) for i, k in enumerate(VEHICLE_KEYS) if free[i]}
    e = fit.residuals.reshape(win.count, win.length, 3) * np.asarray([sigma[0], sigma[0], sigma[1]])
    mask = win.mask.astype(bool)
    rms = (float(np.sqrt(np.mean(e[mask][:, :2] ** 2))), float(np.sqrt(np.mean(e[mask][:, 2] ** 2))))
    log_fits = []
    for j, lg in enumerate(logs):
        res = np.full(lg.pose.shape, np.nan)
        X0 = np.full((len(lg.segments), 6), np.nan)
        for k in np.flatnonzero(win.log == j):
            s, n = int(win.start[k]), int(win.rows[k])
            res[s : s + n] = e[k, :n]
            seg = int(win.segment[k])
            if np.isnan(X0[seg, 0]):
                X0[seg] = theta[lay.initial(k)]
        sl = lay.disturbance(j)
        dse = np.where(free[sl], se[sl], np.nan)
        log_fits.append(LogFit(lg, value[sl].copy(), dse, lg.pose + res, res, X0))
    return Calibration(
        options=options,
        vehicle=vehicle,
        stderr=stderr,
        logs=tuple(log_fits),
        names=tuple(names[i] for i in idx),
        correlation=_correlation(fit, lay, idx),
        held=tuple(held),
        confounded=tuple(confounded),
        sigma=(float(sigma[0]), float(sigma[1])),
        sigma_estimated=options.camera_noise is None,
        residual_rms=rms,
        variance_factor=float(fit.cost / max(fit.n_residuals - int(fit.free.sum()), 1)),
        windows=win,
        iterations=tuple(iterations),
        converged=fit.converged,
        wall_s=time.perf_counter() - t_start,
        tau=tau,
        tau_stderr=tau_se,
        delay=delay,
    )


def _cost(cal: Calibration, sigma: tuple[float, float]) -> float:
    """Sum of squared residuals weighted by the common camera-noise level ``sigma``."""
    e = np.concatenate([lf.residual for lf in cal.logs])
    return float(np.nansum((e[:, :2] / sigma[0]) ** 2) + np.nansum((e[:, 2] / sigma[1]) ** 2))


def calibrate(
    logs: Sequence[FlightLog], options: CalibrationOptions, *, progress: Callable[[str], None] | None = None
) -> Calibration:
    """Fit the vehicle (and a disturbance per log) to the logs (module docstring).

    With ``options.fit_lag`` the fan lag and the command delay are fitted too: for each
    delay (0 and 1 samples) the fan time constant ``tau`` is fitted as one more vehicle
    unknown (``ln tau``, from :data:`~.problem.TAU0`; each window's fans start at the force
    the :data:`~.problem.PRE_ROWS` commands before it leave); where the rules flag ``tau``
    that delay gets ideal fans.  The candidate with the least weighted cost (on the first
    candidate's camera-noise level) is the result."""
    t_start = time.perf_counter()
    logs = tuple(logs)
    stems = [lg.stem for lg in logs]
    dup = next((s for s in stems if stems.count(s) > 1), None)
    if dup is not None:
        raise ValueError(f"two logs are named {dup!r}: allowed is one log per file stem (it names its disturbance)")
    say = progress or (lambda _msg: None)
    if not options.fit_lag:
        return _fit_model(logs, options, say, lag=False, delay=0)
    candidates = []
    for delay in (0, 1):
        say(f"fan-lag fit with a command delay of {delay} sample(s)")
        try:
            candidates.append(_fit_model(logs, options, say, lag=True, delay=delay))
        except _LagUndetermined:
            candidates.append(_fit_model(logs, options, say, lag=False, delay=delay))
    sigma = candidates[0].sigma
    costs = [_cost(c, sigma) for c in candidates]
    best = int(np.argmin(costs))
    fits = tuple(
        {"delay": c.delay, "tau": c.tau, "tau_stderr": c.tau_stderr, "cost": cost, "chosen": i == best}
        for i, (c, cost) in enumerate(zip(candidates, costs, strict=True))
    )
    return dataclasses.replace(candidates[best], actuator_fits=fits, wall_s=time.perf_counter() - t_start)
