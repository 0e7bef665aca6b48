"""The whole calibration: windows, holds for what the logs do not excite, the fit, the
camera-noise level, the confounding rounds, the fan-lag test, the fit's quality and the typed
:class:`Calibration` result.

Identifiability, in the order applied:

1. *Not excited* (from the commands, before fitting): no forward command (+1) anywhere holds
   ``F_fwd``, no reverse command (-1) holds ``F_rev``, no differential thrust (``cs != cp``)
   holds ``J``, each at its nominal value (MODEL.md's default, or ``--hold``).
2. *Confounded or undetermined* (from the Gauss-Newton covariance of the fitted vehicle and
   disturbance parameters, initial states marginalised out): a pair with
   ``|correlation| >= CORRELATION_LIMIT``, or a parameter whose standard error exceeds
   ``RELATIVE_STDERR_LIMIT |value|`` (or cannot be computed), is flagged; of the flagged the
   one with the largest relative standard error (the weaker determined; a disturbance is held
   at 0, a vehicle parameter at its nominal value) is held and the fit repeated, until
   nothing is flagged.  The fan time constant is judged by the lag test instead (its
   curvature says nothing at the boundary tau -> 0).

The camera-noise level weights the residual channels: given, or estimated from a first
fit's residuals per channel (x and y pooled; theta) and the fit repeated with it.

The fan lag (``--fit-lag``), for each command delay (0, 1): ideal fans, then ``ln tau``
fitted (tau kept at least :data:`~.options.TAU_MIN_PERIODS` periods), every candidate on the
same windows, which leave out the first :data:`~.problem.PRE_ROWS` rows of each segment (the
force the fans start a segment with is unknown; those rows' commands are the first window's
fan history, as the rows before any other window are its).  The delay whose
better model has the smaller deviance (-2 log likelihood of Gaussian camera noise, its level
per channel estimated with each model, or the given one) is chosen; there the lag is
*detected* when the likelihood ratio (ideal fans' deviance minus the lag fit's) exceeds
:data:`~.options.LAG_DETECT`.  Otherwise the result has ideal fans
(``tau = 0``) and the bound: the tau above which the profile cost (every other unknown
refitted at each tau) exceeds the lag family's least cost by :data:`~.options.LAG_BOUND`
variance factors (a one-sided 95 % bound; measured from the lag family's own minimum, not
from the ideal fans', whose cost is lower by the RK4 stage that still sees the period's
starting force as tau -> 0+, so the bound is on the safe, larger side).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ...core.params import VehicleParams
from ...study.flightlog import FlightLog
from .fit import FitResult, Layout, covariance, layout, levenberg_marquardt
from .options import (
    CORRELATION_LIMIT,
    LAG_BOUND,
    LAG_DETECT,
    PROFILE_BISECTIONS,
    RELATIVE_STDERR_LIMIT,
    TAU_MIN_PERIODS,
    TAU_PROFILE_MAX,
    CalibrationOptions,
)
from .problem import (
    DISTURBANCE_KEYS,
    PRE_ROWS,
    TAU0,
    VEHICLE_KEYS,
    ResidualSettings,
    Windows,
    check_logs,
    make_windows,
    window_jacobians,
)
from .quality import Quality, judge, whiteness

__all__ = ["INITIAL_SIGMA", "Held", "LogFit", "LagTest", "Calibration", "calibrate", "not_excited"]

#: camera-noise level [m, rad] of the first fit when the level is estimated
INITIAL_SIGMA = (0.005, 0.02)
#: index of ``ln tau`` among the global unknowns (after the 5 vehicle parameters)
TAU = len(VEHICLE_KEYS)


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

    @property
    def logged(self) -> np.ndarray:
        """The logged pose (n, 3) [m, m, rad] on the rows a window covers (NaN on the others, as
        ``simulated``): what the fit was compared with."""
        return np.where(np.isfinite(self.simulated), self.log.pose, np.nan)


@dataclass(frozen=True)
class LagTest:
    """The fan-lag test of ``--fit-lag`` at the chosen command delay.

    statistic: the likelihood ratio, the ideal fans' deviance minus the lag fit's (NaN when
    the lag could not be fitted); threshold: :data:`LAG_DETECT`;
    detected: statistic > threshold; tau_fit [s]: the lag fit's tau (``None``: not fitted);
    bound [s]: without a detected lag, the tau above which the lag is excluded at 95 %
    (``None``: detected, or nothing up to ``TAU_PROFILE_MAX`` excluded); bound_threshold:
    :data:`LAG_BOUND`; delay_margin: how much larger the other delay's least deviance is (below
    ``threshold`` the delay is weakly determined: a lag and a one-sample delay look alike);
    note: why the lag could not be fitted ('' when it was)."""

    statistic: float
    threshold: float
    detected: bool
    tau_fit: float | None
    bound: float | None
    bound_threshold: float
    delay_margin: float = math.inf
    note: str = ""

    @property
    def delay_determined(self) -> bool:
        """The chosen delay's deviance beats the other's by more than ``threshold``."""
        return bool(self.delay_margin > self.threshold)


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
    converged: of the last fit; wall_s: wall time [s]; tau: the fan time constant [s]
    (``None``: ideal fans, no ``--fit-lag``; 0.0: ``--fit-lag`` detected no lag) and
    tau_stderr (``None`` unless fitted); delay: the command delay [samples];
    actuator_fits: with ``--fit-lag``, each candidate actuator model (delay, fans, tau, its
    deviance) and which was chosen; lag_test: the lag
    test at the chosen delay (:class:`LagTest`); quality: the fit's pre-registered verdict.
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
    lag_test: LagTest | None = None
    quality: Quality | None = None

    def held_names(self) -> tuple[str, ...]:
        """Names of the held parameters."""
        return tuple(h.name for h in self.held)


def _global_names(logs: Sequence[FlightLog]) -> list[str]:
    return [*VEHICLE_KEYS, "tau", *(f"{k}[{lg.stem}]" for lg in logs for k in DISTURBANCE_KEYS)]


class _LagUndetermined(Exception):
    """The fan time constant is confounded with another parameter: no lag fit at this delay."""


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
    """Values [SI], standard errors and relative standard errors of the global unknowns
    (NaN or inf where the logs do not determine one: the rules then hold it)."""
    G = lay.n_global
    cov = covariance(fit, lay)
    nv = lay.n_vehicle
    value = fit.theta[:G].copy()
    value[:nv] = np.exp(value[:nv])
    with np.errstate(invalid="ignore"):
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
    with np.errstate(invalid="ignore", divide="ignore"):
        sd = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
        return cov / np.outer(sd, sd)


def _undetermined(name: str, se: float, value: float) -> str:
    """Why the stderr rule flags ``name``, in words (a standard error that cannot be computed too)."""
    if not math.isfinite(se):
        return f"{name}: the logs do not determine it (its standard error cannot be computed)"
    return f"{name}: standard error {se:.3g} exceeds |value| {abs(value):.3g}"


class _Model:
    """One actuator model's calibration in progress (ideal fans or a fan lag; a command delay):
    the windows, the unknowns, what is held and why, the camera-noise level (``sigma``: the
    first fit's, when it is estimated)."""

    def __init__(
        self,
        logs: tuple[FlightLog, ...],
        options: CalibrationOptions,
        say: Callable[[str], None],
        *,
        lag: bool,
        delay: int,
        sigma: tuple[float, float] | None = None,
        warmup: int = 0,
    ) -> None:
        self.logs, self.options, self.say, self.lag, self.delay = logs, options, say, lag, delay
        self.t_start = time.perf_counter()
        self.win = win = make_windows(logs, window_s=options.window_s, delay=delay, warmup=warmup)
        self.lay = lay = layout(win, len(logs))
        self.names = _global_names(logs)
        nominal = options.nominal
        self.theta = np.zeros(lay.size)
        self.theta[:TAU] = np.log([float(getattr(nominal, k)) for k in VEHICLE_KEYS])
        self.theta[TAU] = np.log(TAU0)
        self.free = np.ones(lay.size, bool)
        self.free[TAU] = lag  # ideal fans: tau is inert
        self.lower = np.full(lay.n_global, -np.inf)
        self.lower[TAU] = np.log(TAU_MIN_PERIODS * win.Ts) if lag else -np.inf
        for k in range(win.count):
            self.theta[lay.initial(k)] = win.x0[k]
        self.held: list[Held] = []
        self.confounded: list[str] = []
        self.iterations: list[int] = []
        self.sigma = options.camera_noise or sigma or INITIAL_SIGMA
        self.estimate = options.camera_noise is None
        for key, value in options.hold.items():
            if key in VEHICLE_KEYS:
                self.hold(VEHICLE_KEYS.index(key), value, "held by --hold")
            else:
                for j in range(len(logs)):
                    self.hold(lay.disturbance(j).start + DISTURBANCE_KEYS.index(key), value, "held by --hold")
        if not options.disturbance:
            for i in range(lay.n_vehicle, lay.n_global):
                if self.free[i]:
                    self.hold(i, 0.0, "disturbance not fitted (--no-disturbance)")
        for key, reason in not_excited(win.commands[win.mask.astype(bool)]):
            i, v = VEHICLE_KEYS.index(key), float(getattr(nominal, key))
            if self.free[i]:
                self.hold(i, v, reason + f"; held at its nominal {v:g}")

    @property
    def residual(self) -> ResidualSettings:
        """The residual's settings (for :func:`levenberg_marquardt` and the Jacobians)."""
        o = self.options
        return ResidualSettings(m=o.m, l=o.l, sigma=self.sigma, substeps=o.substeps, lag=self.lag)

    def hold(self, i: int, value: float, reason: str) -> None:
        """Hold global unknown ``i`` at ``value`` [SI] and say why."""
        self.theta[i] = np.log(value) if i < self.lay.n_vehicle else value
        self.free[i] = False
        self.held.append(Held(self.names[i], float(value), reason))

    def run_fit(self, label: str, theta: np.ndarray | None = None, free: np.ndarray | None = None) -> FitResult:
        """One Levenberg-Marquardt fit from ``theta`` (default: the current unknowns, which it
        updates) with ``free`` (default: the current ones)."""
        own = theta is None
        free = self.free if free is None else free
        if own:
            self.say(f"{label}: {int(free.sum())} unknowns, {self.win.count} windows of up to {self.win.length} rows")
        progress = (lambda i, c: self.say(f"  iteration {i}: cost {c:.6g}")) if own else None
        theta0 = self.theta if own else theta
        f = levenberg_marquardt(theta0, free, self.win, self.lay, self.residual, lower=self.lower, progress=progress)
        if own:
            self.iterations.append(f.iterations)
            self.theta[:] = f.theta
        return f

    def stats_fit(self, fit: FitResult) -> FitResult:
        """``fit`` for the statistics: a tau at its lower limit counts as held (no curvature there)."""
        if self.lag and fit.theta[TAU] <= self.lower[TAU]:
            free = fit.free.copy()
            free[TAU] = False
            return dataclasses.replace(fit, free=free)
        return fit

    def fit(self) -> FitResult:
        """The first fit, the camera-noise estimate and refit, then the identifiability rounds."""
        fit = self.run_fit("fit")
        if self.estimate:
            self.sigma = _estimate_sigma(fit, self.win, self.sigma)
            self.say(f"camera noise estimated: {self.sigma[0]:.3g} m, {self.sigma[1]:.3g} rad")
            fit = self.run_fit("refit with the estimated camera noise")
        while True:
            flagged = self._flagged(self.stats_fit(fit))
            if not flagged:
                return fit
            if TAU in flagged:
                self.say(f"{flagged[TAU]}: the fan lag is not determined")
                raise _LagUndetermined(flagged[TAU])
            nominal = self.options.nominal
            for i, why in flagged.items():
                at = float(getattr(nominal, self.names[i])) if i < self.lay.n_vehicle else 0.0
                self.confounded.append(f"{why}; {self.names[i]} held at {at:g}")
                self.say(self.confounded[-1])
                self.hold(i, at, why)
            fit = self.run_fit(f"refit with {', '.join(self.names[i] for i in flagged)} held")

    def _flagged(self, fit: FitResult) -> dict[int, str]:
        """The unknowns the confounding and standard-error rules flag (index -> why)."""
        names, G = self.names, self.lay.n_global
        value, se, rel = _global_stats(fit, self.lay)
        idx = np.flatnonzero(fit.free[:G])
        C = _correlation(fit, self.lay, idx)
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
            bad = not (rel[i] <= RELATIVE_STDERR_LIMIT)  # NaN too: a standard error that cannot be computed
            if bad and i != TAU and i not in flagged and i not in stronger:
                flagged[i] = _undetermined(names[i], se[i], value[i])
        for i in list(flagged):
            if i in stronger:  # the weaker of one pair, the stronger of another: hold the other only
                del flagged[i]
        return flagged

    def result(self, fit: FitResult) -> Calibration:
        """The :class:`Calibration` of the final ``fit`` (``tau``: the fitted one when ``lag``)."""
        win, lay, G = self.win, self.lay, self.lay.n_global
        sfit = self.stats_fit(fit)
        value, se, _ = _global_stats(sfit, lay)
        idx = np.flatnonzero(sfit.free[:G])
        fitted = {k: float(value[i]) for i, k in enumerate(VEHICLE_KEYS)}
        vehicle = VehicleParams(m=self.options.m, l=self.options.l, **fitted)
        tau_se = float(se[TAU]) if self.lag and sfit.free[TAU] and math.isfinite(se[TAU]) else None
        sigma = self.sigma
        e = fit.residuals.reshape(win.count, win.length, 3) * np.asarray([sigma[0], sigma[0], sigma[1]])
        mask = win.mask.astype(bool)
        rms = (float(np.sqrt(np.mean(e[mask][:, :2] ** 2))), float(np.sqrt(np.mean(e[mask][:, 2] ** 2))))
        log_fits = []
        for j, lg in enumerate(self.logs):
            res = np.full(lg.pose.shape, np.nan)
            X0 = np.full((len(lg.segments), 6), np.nan)
            for k in np.flatnonzero(win.log == j):
                s, n = int(win.start[k]), int(win.rows[k])
                res[s : s + n] = e[k, :n]
                seg = int(win.segment[k])
                if np.isnan(X0[seg, 0]):
                    X0[seg] = self.theta[lay.initial(k)]
            sl = lay.disturbance(j)
            dse = np.where(self.free[sl], se[sl], np.nan)
            log_fits.append(LogFit(lg, value[sl].copy(), dse, lg.pose + res, res, X0))
        return Calibration(
            options=self.options,
            vehicle=vehicle,
            stderr={k: float(se[i]) for i, k in enumerate(VEHICLE_KEYS) if self.free[i]},
            logs=tuple(log_fits),
            names=tuple(self.names[i] for i in idx),
            correlation=_correlation(sfit, lay, idx),
            held=tuple(self.held),
            confounded=tuple(self.confounded),
            sigma=(float(sigma[0]), float(sigma[1])),
            sigma_estimated=self.options.camera_noise is None,
            residual_rms=rms,
            variance_factor=_variance_factor(fit),
            windows=win,
            iterations=tuple(self.iterations),
            converged=fit.converged,
            wall_s=time.perf_counter() - self.t_start,
            tau=float(value[TAU]) if self.lag else None,
            tau_stderr=tau_se,
            delay=self.delay,
        )

    def quality(self, fit: FitResult, cal: Calibration) -> Quality:
        """The pre-registered verdict on the final ``fit`` (:mod:`.quality`)."""
        jac = window_jacobians(fit.theta[self.lay.local], self.win, **dataclasses.asdict(self.residual))
        tests = whiteness(self.stats_fit(fit), self.lay, self.win, jac, [lg.stem for lg in self.logs])
        return judge(tests, cal.residual_rms, self.options.camera_noise)

    def profile_cost(self, theta: np.ndarray, tau: float) -> FitResult:
        """The fit with tau held at ``tau`` [s] from ``theta`` (the profile of the cost)."""
        th = theta.copy()
        th[TAU] = np.log(tau)
        free = self.free.copy()
        free[TAU] = False
        return self.run_fit("", th, free)

    def tau_bound(self, fit: FitResult) -> float | None:
        """The tau [s] above which the profile cost exceeds ``fit``'s (the lag family's least)
        by :data:`LAG_BOUND` variance factors; ``None`` when none up to TAU_PROFILE_MAX does."""
        target = fit.cost + LAG_BOUND * _variance_factor(fit)
        lo, theta = float(np.exp(max(fit.theta[TAU], self.lower[TAU]))), fit.theta
        while True:  # bracket: double tau, each fit starting from the last one below the target
            hi = 2.0 * lo
            if hi > TAU_PROFILE_MAX:
                return None
            f = self.profile_cost(theta, hi)
            if f.cost > target:
                break
            lo, theta = hi, f.theta
        for _ in range(PROFILE_BISECTIONS):
            mid = math.sqrt(lo * hi)
            f = self.profile_cost(theta, mid)
            if f.cost > target:
                hi = mid
            else:
                lo, theta = mid, f.theta
        return hi


def _variance_factor(fit: FitResult) -> float:
    """The weighted residual variance ``cost / (N - p)``."""
    return float(fit.cost / max(fit.n_residuals - int(fit.free.sum()), 1))


def _deviance(cal: Calibration) -> float:
    """-2 log likelihood (up to a constant shared by every model on the same rows) of the
    Gaussian camera noise: with the noise given, the weighted cost; estimated, its level per
    channel profiled out, ``n_xy ln(RSS_xy / n_xy) + n_theta ln(RSS_theta / n_theta)``."""
    e = np.concatenate([lf.residual for lf in cal.logs])
    e = e[np.isfinite(e[:, 0])]
    if not cal.sigma_estimated:
        sxy, sth = cal.sigma
        return float(np.sum((e[:, :2] / sxy) ** 2) + np.sum((e[:, 2] / sth) ** 2))
    rss_xy, rss_th = float(np.sum(e[:, :2] ** 2)), float(np.sum(e[:, 2] ** 2))
    n = e.shape[0]
    return 2 * n * math.log(rss_xy / (2 * n)) + n * math.log(rss_th / n)


@dataclass(frozen=True)
class _Candidate:
    """One actuator model's outcome: its model, final fit and calibration (``None``: the fan
    lag could not be fitted, ``note`` says why)."""

    model: _Model
    fit: FitResult | None
    cal: Calibration | None
    note: str = ""


def _candidate(model: _Model) -> _Candidate:
    """Fit ``model``; a lag the logs cannot determine is a candidate without a fit."""
    try:
        fit = model.fit()
    except _LagUndetermined as exc:
        return _Candidate(model, None, None, str(exc))
    return _Candidate(model, fit, model.result(fit))


def _lag_models(
    logs: tuple[FlightLog, ...], options: CalibrationOptions, say: Callable[[str], None]
) -> tuple[_Candidate, tuple[dict, ...], LagTest]:
    """``--fit-lag``: ideal fans and a fitted lag at each delay; the chosen model, every
    candidate's record and the lag test (module docstring)."""
    pairs = []
    for delay in (0, 1):
        say(f"ideal fans with a command delay of {delay} sample(s)")
        ideal = _candidate(_Model(logs, options, say, lag=False, delay=delay, warmup=PRE_ROWS))
        say(f"fan-lag fit with a command delay of {delay} sample(s)")
        lagged = _candidate(_Model(logs, options, say, lag=True, delay=delay, sigma=ideal.cal.sigma, warmup=PRE_ROWS))
        pairs.append((ideal, lagged))
    costs = [[_deviance(c.cal) if c.cal is not None else math.inf for c in pair] for pair in pairs]
    best = [min(c) for c in costs]
    d = int(np.argmin(best))
    margin = best[1 - d] - best[d]
    ideal, lagged = pairs[d]
    if lagged.cal is None:
        test = LagTest(math.nan, LAG_DETECT, False, None, None, LAG_BOUND, margin, lagged.note)
    else:
        stat = costs[d][0] - costs[d][1]
        detected = bool(stat > LAG_DETECT)
        bound = None
        if not detected:
            say("no fan lag detected: the profile of the cost in tau for the bound")
            bound = lagged.model.tau_bound(lagged.fit)
        test = LagTest(float(stat), LAG_DETECT, detected, lagged.cal.tau, bound, LAG_BOUND, margin)
    chosen = lagged if test.detected else ideal
    records = tuple(
        {
            "delay": delay,
            "fans": "lag" if c.model.lag else "ideal",
            "tau": c.cal.tau if c.cal is not None else None,
            "tau_stderr": c.cal.tau_stderr if c.cal is not None else None,
            "deviance": cost,
            "note": c.note,
            "chosen": c is chosen,
        }
        for delay, (pair, cost_pair) in enumerate(zip(pairs, costs, strict=True))
        for c, cost in zip(pair, cost_pair, strict=True)
    )
    return chosen, records, test


def calibrate(
    logs: Sequence[FlightLog], options: CalibrationOptions, *, progress: Callable[[str], None] | None = None
) -> Calibration:
    """Fit the vehicle (and a disturbance per log) to the logs (module docstring).

    With ``options.fit_lag`` the fan lag and the command delay are fitted too: for each
    delay (0 and 1 samples) ideal fans and the fan time constant ``tau`` as one more vehicle
    unknown (``ln tau``, from :data:`~.problem.TAU0`; each window's fans start at the force
    the :data:`~.problem.PRE_ROWS` commands before it leave); the delay with the least deviance,
    and there the lag if the likelihood-ratio test detects it, else ideal fans with
    ``tau = 0`` (refitted on every row: the same fit as without ``--fit-lag`` at that delay)
    and the bound of the tau it excludes (:class:`LagTest`).  Every result
    carries its pre-registered quality verdict (:mod:`.quality`)."""
    t_start = time.perf_counter()
    logs = tuple(logs)
    check_logs(logs)
    say = progress or (lambda _msg: None)
    if not options.fit_lag:
        chosen = _candidate(_Model(logs, options, say, lag=False, delay=0))
        return dataclasses.replace(chosen.cal, quality=chosen.model.quality(chosen.fit, chosen.cal))
    chosen, records, test = _lag_models(logs, options, say)
    extra = {}
    if not test.detected:  # ideal fans: on every row, as without --fit-lag (no fan state to warm up)
        say(f"ideal fans with a command delay of {chosen.model.delay} sample(s), on every row")
        chosen = _candidate(_Model(logs, options, say, lag=False, delay=chosen.model.delay))
        extra = {"tau": 0.0, "tau_stderr": None}
    cal = chosen.cal
    return dataclasses.replace(
        cal,
        actuator_fits=records,
        lag_test=test,
        quality=chosen.model.quality(chosen.fit, cal),
        wall_s=time.perf_counter() - t_start,
        **extra,
    )
