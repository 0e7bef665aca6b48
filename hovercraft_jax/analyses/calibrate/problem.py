"""The calibration's residual: logged pose against the plant (1)-(6) replayed over short
multiple-shooting windows, each from its own free initial state.

The parameter vector ``theta = (q, d)`` holds the log-parameters ``q = ln(J, b_lin, b_rot,
F_fwd, F_rev)`` (positive parameters in log space for the solver) and one constant
disturbance ``d = (dx, dy, dtheta)`` [m/s^2, m/s^2, rad/s^2] per log; every window adds its
initial state ``X0 = (x, y, theta, vx, vy, omega)``.  A window of ``W`` rows from row ``s``
starts at ``X0`` at ``t_s`` and integrates :func:`hovercraft_jax.core.plant.integrate` (RK4
over each zero-order-hold period ``Ts``, the fans of Table 2 from the logged commands
through :func:`~hovercraft_jax.core.plant.fan_forces`); its residuals are the simulated
minus the logged pose at rows ``s .. s+W-1``, the heading difference wrapped into
(-pi, pi], each divided by the camera-noise level of its channel.

The windows of every log are padded to one length and evaluated in fixed-size chunks,
``vmap``-ed and ``jit``-ed once, with the forward-mode Jacobian (``jax.jacfwd``) of each
window's residuals with respect to its own 15 unknowns (6 initial-state, 5 vehicle, the fan
time constant ``ln tau`` (inert for ideal fans, the default), 3 disturbance): the full
Jacobian is block-arrow, so the normal equations are assembled window by window
(:mod:`.fit`); the same compiled function hands out the windows' Jacobians themselves for
the quality checks' hat matrix (:mod:`.quality`).  With ``--fit-lag`` the fans follow the simulator's first-order lag
(:func:`~hovercraft_jax.core.plant.lagged_force`), each window's fans starting at the force
the :data:`PRE_ROWS` commands before it leave; a command delay shifts the commands
(:func:`applied_commands`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ...core.params import VehicleParams
from ...core.plant import fan_forces, integrate, integrate_inputs, lagged_force, normalised_inputs
from ...core.reference import wrap
from ...study.flightlog import FlightLog

__all__ = [
    "VEHICLE_KEYS",
    "DISTURBANCE_KEYS",
    "CHUNK",
    "MIN_WINDOW_ROWS",
    "TAU0",
    "PRE_ROWS",
    "applied_commands",
    "Windows",
    "ResidualSettings",
    "shared_period",
    "check_logs",
    "make_windows",
    "vehicle_from_fit",
    "open_loop_rollout",
    "settled_force",
    "window_jacobians",
    "window_terms",
]

#: the vehicle parameters the fit may estimate (m and l are the user's)
VEHICLE_KEYS = ("J", "b_lin", "b_rot", "F_fwd", "F_rev")
#: the per-log constant disturbance components [m/s^2, m/s^2, rad/s^2]
DISTURBANCE_KEYS = ("dx", "dy", "dtheta")
#: windows per jitted call (a fixed batch: one compilation for any number of windows)
CHUNK = 16
#: a segment shorter than this many rows is left out (6 unknown initial states need more)
MIN_WINDOW_ROWS = 5
#: the fan time constant [s] the fan-lag fit (``--fit-lag``) starts from
TAU0 = 0.05
#: rows of commands before a window that set its fans' initial force under a fan lag
PRE_ROWS = 25


@dataclass(frozen=True)
class Windows:
    """The multiple-shooting windows of a set of logs (host arrays, ``K`` windows padded to
    ``W`` rows).

    log (K,): index of each window's log; segment (K,): index of its segment within the log;
    start (K,): its first row in the log; rows (K,): its valid rows; pose (K, W, 3) logged
    pose [m, m, rad]; commands (K, W, 2) the fan commands applied (after a command delay);
    pre (K, PRE_ROWS, 2) the commands applied before the window within its segment (padded
    with the earliest, so a fan lag starts settled there); mask (K, W) 1 on valid rows;
    x0 (K, 6): the initial-state guess (logged pose, velocities by a local linear fit of the
    log); Ts [s]; skipped: (log, segment, rows) of segments too short to fit; delay: the
    command delay [samples]; warmup: rows left out at each segment's start.
    """

    log: np.ndarray
    segment: np.ndarray
    start: np.ndarray
    rows: np.ndarray
    pose: np.ndarray
    commands: np.ndarray
    pre: np.ndarray
    mask: np.ndarray
    x0: np.ndarray
    Ts: float
    skipped: tuple[tuple[int, int, int], ...]
    delay: int = 0
    warmup: int = 0

    @property
    def count(self) -> int:
        """Number of windows K."""
        return int(self.log.shape[0])

    @property
    def length(self) -> int:
        """Padded window length W [rows]."""
        return int(self.pose.shape[1])


@dataclass(frozen=True)
class ResidualSettings:
    """What the windows' weighted residuals depend on besides their unknowns (the keywords of
    :func:`window_terms`): the user's mass ``m`` [kg] and lever arm ``l`` [m], the camera-noise
    levels ``sigma = (sigma_xy [m], sigma_theta [rad])`` that weight the channels, ``substeps``
    RK4 steps per period and ``lag`` (fans with the lag ``tau``, else ideal: ``ln tau`` inert)."""

    m: float
    l: float
    sigma: tuple[float, float]
    substeps: int
    lag: bool = False


def _velocity_guess(t: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Slope of a straight-line fit of the pose over the first rows of a window [m/s, rad/s]."""
    n = min(len(t), 8)
    tt = t[:n] - t[0]
    A = np.stack([np.ones(n), tt], axis=1)
    coef, *_ = np.linalg.lstsq(A, pose[:n], rcond=None)
    return coef[1]


def applied_commands(log: FlightLog, delay: int) -> np.ndarray:
    """The fan commands (n, 2) acting over each row's period under a command delay of
    ``delay`` (0 or 1) samples: with 1, row k's command acts over row k+1's period and the
    fans are off over the first period of each segment (the simulator's rule)."""
    cmd = log.commands.astype(float)
    if not delay:
        return cmd
    out = np.zeros_like(cmd)
    for a, b in log.segments:
        out[a + 1 : b] = cmd[a : b - 1]
    return out


def shared_period(logs: Sequence[FlightLog]) -> float:
    """The control period [s] all ``logs`` share (the first's; another log's within 1e-6 relative),
    else ``ValueError`` naming the log that differs."""
    Ts = logs[0].Ts
    for lg in logs[1:]:
        if abs(lg.Ts - Ts) > 1e-6 * Ts:
            raise ValueError(f"{lg.path}: control period {lg.Ts:g} s: allowed is the first log's {Ts:g} s")
    return Ts


def check_logs(logs: Sequence[FlightLog]) -> None:
    """Refuse (``ValueError``, one line) logs that cannot be fitted together: two with one file stem
    (it names the log's disturbance) or of different control periods.  :func:`~.run.calibrate` checks it
    first; a command checks it before it opens its run folder."""
    stems = [lg.stem for lg in logs]
    dup = next((s for s in stems if stems.count(s) > 1), None)
    if dup is not None:
        raise ValueError(f"two logs are named {dup!r}: allowed is one log per file stem (it names its disturbance)")
    shared_period(logs)


def make_windows(logs: tuple[FlightLog, ...], *, window_s: float, delay: int = 0, warmup: int = 0) -> Windows:
    """Split every segment of every log into windows of at most ``window_s`` seconds of
    equal length (a segment of ``n`` rows gets ``ceil(n / W)`` windows).  All logs must share
    one control period (within 1e-6 relative); ``delay``: the command delay [samples];
    ``warmup``: rows at the start of each segment left out of the windows (their commands
    are the first window's fan history: under a fan lag the force a segment starts with is
    unknown, so its first rows cannot be fitted)."""
    Ts = shared_period(logs)
    W = max(MIN_WINDOW_ROWS, int(round(window_s / Ts)))
    spans, skipped = [], []
    for i, lg in enumerate(logs):
        for j, (a0, b) in enumerate(lg.segments):
            a = a0 + warmup
            n = b - a
            if n < MIN_WINDOW_ROWS:
                skipped.append((i, j, b - a0))
                continue
            k = -(-n // W)
            edges = np.linspace(a, b, k + 1).round().astype(int)
            spans += [(i, j, int(s), int(e)) for s, e in zip(edges[:-1], edges[1:], strict=True)]
    K = len(spans)
    pose = np.zeros((K, W, 3))
    cmd = np.zeros((K, W, 2))
    pre = np.zeros((K, PRE_ROWS, 2))
    mask = np.zeros((K, W))
    x0 = np.zeros((K, 6))
    applied = [applied_commands(lg, delay) for lg in logs]
    for k, (i, j, s, e) in enumerate(spans):
        lg = logs[i]
        n = e - s
        pose[k, :n] = lg.pose[s:e]
        pose[k, n:] = lg.pose[e - 1]
        cmd[k, :n] = applied[i][s:e]
        before = applied[i][max(lg.segments[j][0], s - PRE_ROWS) : s]
        first = before[0] if len(before) else applied[i][s]
        pre[k] = first
        if len(before):
            pre[k, PRE_ROWS - len(before) :] = before
        mask[k, :n] = 1.0
        x0[k, :3] = lg.pose[s]
        x0[k, 3:] = _velocity_guess(lg.t[s:e], lg.pose[s:e])
    col = lambda q: np.asarray([sp[q] for sp in spans], int)  # noqa: E731
    return Windows(
        log=col(0),
        segment=col(1),
        start=col(2),
        rows=col(3) - col(2),
        pose=pose,
        commands=cmd,
        pre=pre,
        mask=mask,
        x0=x0,
        Ts=float(Ts),
        skipped=tuple(skipped),
        delay=int(delay),
        warmup=int(warmup),
    )


def vehicle_from_fit(q: Any, m: Any, l: Any) -> VehicleParams:
    """The vehicle of the log-parameters ``q = ln(J, b_lin, b_rot, F_fwd, F_rev)`` with the
    user's mass ``m`` [kg] and lever arm ``l`` [m] (traceable)."""
    p = jnp.exp(q)
    return VehicleParams(m=m, J=p[0], l=l, b_lin=p[1], b_rot=p[2], F_fwd=p[3], F_rev=p[4])


def open_loop_rollout(
    X0: Any,
    commands: Any,
    vehicle: VehicleParams,
    delta: Any,
    Ts: Any,
    substeps: int,
    *,
    lag: tuple[Any, Any] | None = None,
    lag_on: Any = True,
) -> jax.Array:
    """The states (n, 6) at the rows of a log when the plant starts at ``X0`` and the fan
    commands (n, 2) are held over each period ``Ts`` [s] (``substeps`` RK4 steps each) under
    the constant disturbance ``delta`` (3,); row 0 is ``X0``.  ``lag = (tau [s], F0 (2,) [N])``:
    the fans' forces follow :func:`~hovercraft_jax.core.plant.lagged_force` from ``F0``
    (the simulator's fan lag) where ``lag_on`` (traced: one compiled function serves both
    models), else they are the commanded forces; ``None``: ideal fans."""
    delta = jnp.asarray(delta)

    def body(carry: tuple[jax.Array, jax.Array], c: jax.Array) -> tuple[tuple[jax.Array, jax.Array], jax.Array]:
        X, F0 = carry
        F_cmd = jnp.stack(fan_forces(c[0], c[1], vehicle))  # Table 2
        if lag is None:
            u1, u2 = normalised_inputs(F_cmd[0], F_cmd[1], vehicle)
            X_next = integrate(X, u1, u2, lambda t: delta, vehicle, 0.0, Ts, substeps)
            return (X_next, F_cmd), X
        tau = lag[0]

        def u_fn(tt: Any) -> tuple[jax.Array, jax.Array]:
            F = jnp.where(lag_on, lagged_force(F_cmd, F0, tau, tt), F_cmd)
            return normalised_inputs(F[0], F[1], vehicle)

        X_next = integrate_inputs(X, u_fn, lambda t: delta, vehicle, 0.0, Ts, substeps)
        return (X_next, jnp.where(lag_on, lagged_force(F_cmd, F0, tau, Ts), F_cmd)), X

    X0 = jnp.asarray(X0)
    F_start = jnp.zeros((2,), X0.dtype) if lag is None else jnp.asarray(lag[1], X0.dtype)
    return jax.lax.scan(body, (X0, F_start), jnp.asarray(commands))[1]


def settled_force(pre: Any, vehicle: VehicleParams, tau: Any, Ts: Any) -> jax.Array:
    """The fans' force (2,) [N] after the commands ``pre`` (P, 2) under the lag ``tau`` [s],
    starting settled at the first one's force: :func:`~hovercraft_jax.core.plant.lagged_force`
    over each period, summed in closed form, ``F_P = a^P F_0 + sum_i (1 - a) a^(P-1-i) F_i``
    with ``a = exp(-Ts/tau)`` (one array expression instead of a scan)."""
    pre = jnp.asarray(pre)
    Fc = jnp.stack(fan_forces(pre[:, 0], pre[:, 1], vehicle), axis=1)  # (P, 2)
    P = pre.shape[0]
    r = jnp.asarray(Ts, Fc.dtype) / tau  # periods per time constant
    # a^j as exp(-j Ts/tau): a power a**0 has a NaN derivative where a underflows to 0 (tau << Ts)
    powers = jnp.exp(-r * jnp.arange(P, -1, -1, dtype=Fc.dtype))  # a^P, a^(P-1), ..., a^0
    w = -jnp.expm1(-r) * powers[1:]  # (1 - a) a^(P-1-i)
    return powers[0] * Fc[0] + jnp.sum(w[:, None] * Fc, axis=0)


class _ResidualInputs(NamedTuple):
    """The traced inputs of the weighted residuals (a JAX pytree): a window's logged ``pose``
    (W, 3) [m, m, rad], applied commands ``cmd`` (W, 2), the commands ``pre`` (PRE_ROWS, 2)
    before it and its valid rows ``mask`` (W,) (a chunk's: a leading window axis), and the
    shared mass ``m`` [kg], lever arm ``l`` [m], channel weights ``sigma`` (3,) [m, m, rad],
    period ``Ts`` [s] and ``lag`` (1: the fan lag, 0: ideal fans)."""

    pose: jax.Array
    cmd: jax.Array
    pre: jax.Array
    mask: jax.Array
    m: jax.Array
    l: jax.Array
    sigma: jax.Array
    Ts: jax.Array
    lag: jax.Array


#: the vmapped axes of a chunk's :class:`_ResidualInputs`: the windows' arrays, not the shared ones
_PER_WINDOW = _ResidualInputs(0, 0, 0, 0, None, None, None, None, None)


def _residual(z: jax.Array, window: _ResidualInputs, substeps: int) -> jax.Array:
    """Weighted residuals (W*3,) of one window, of inputs ``window``; ``z = (X0, q, ln tau, d)``;
    ``window.lag`` 0 (ideal fans) leaves ``ln tau`` without effect."""
    vehicle = vehicle_from_fit(z[6:11], window.m, window.l)
    tau = jnp.exp(z[11])
    F0 = settled_force(window.pre, vehicle, tau, window.Ts)
    X = open_loop_rollout(
        z[:6], window.cmd, vehicle, z[12:15], window.Ts, substeps, lag=(tau, F0), lag_on=window.lag > 0
    )
    pose = window.pose
    e = jnp.stack([X[:, 0] - pose[:, 0], X[:, 1] - pose[:, 1], wrap(X[:, 2] - pose[:, 2])], axis=1)
    return (e / window.sigma[None, :] * window.mask[:, None]).reshape(-1)


@partial(jax.jit, static_argnames=("substeps",))
def _chunk_terms(z: jax.Array, inputs: _ResidualInputs, substeps: int) -> tuple[jax.Array, ...]:
    """Per window of a chunk (``z`` (C, L), ``inputs`` a chunk's): its residuals, ``J^T J``,
    ``J^T r`` and the Jacobian ``J`` (forward mode) with respect to its unknowns."""

    def one(zk: jax.Array, window: _ResidualInputs) -> tuple[jax.Array, ...]:
        f = lambda zz: _residual(zz, window, substeps)  # noqa: E731
        r = f(zk)
        Jk = jax.jacfwd(f)(zk)
        return r, Jk.T @ Jk, Jk.T @ r, Jk

    return jax.vmap(one, in_axes=(0, _PER_WINDOW))(z, inputs)


def _chunks(
    keep: slice,
    z: np.ndarray,
    win: Windows,
    *,
    m: float,
    l: float,
    sigma: tuple[float, float],
    substeps: int,
    lag: bool,
) -> list[list[np.ndarray]]:
    """The outputs ``keep`` of the compiled chunk function over the windows in chunks of
    :data:`CHUNK` (one compiled function serves the fit and the Jacobians)."""
    dtype = jnp.result_type(float)
    K = win.count
    pad = -K % CHUNK
    idx = np.concatenate([np.arange(K), np.zeros(pad, int)])
    sig = jnp.asarray([sigma[0], sigma[0], sigma[1]], dtype)
    outs: list[list[np.ndarray]] = []
    for c in range(0, K + pad, CHUNK):
        sel = idx[c : c + CHUNK]
        zc = jnp.asarray(z[sel], dtype)
        inputs = _ResidualInputs(
            pose=jnp.asarray(win.pose[sel], dtype),
            cmd=jnp.asarray(win.commands[sel], dtype),
            pre=jnp.asarray(win.pre[sel], dtype),
            mask=jnp.asarray(win.mask[sel], dtype),
            m=jnp.asarray(m, dtype),
            l=jnp.asarray(l, dtype),
            sigma=sig,
            Ts=jnp.asarray(win.Ts, dtype),
            lag=jnp.asarray(1.0 if lag else 0.0, dtype),
        )
        res = _chunk_terms(zc, inputs, substeps)
        outs.append([np.asarray(a, float) for a in res[keep]])
    return outs


def window_jacobians(
    z: np.ndarray,
    win: Windows,
    *,
    m: float,
    l: float,
    sigma: tuple[float, float],
    substeps: int,
    lag: bool = False,
) -> np.ndarray:
    """The Jacobian (K, W*3, L) of every window's weighted residuals with respect to its
    ``L = 15`` unknowns at ``z`` (K, L) (arguments as :func:`window_terms`;
    the same compiled function as the fit's)."""
    outs = _chunks(slice(3, 4), z, win, m=m, l=l, sigma=sigma, substeps=substeps, lag=lag)
    return np.concatenate([o[0] for o in outs])[: win.count]


def window_terms(
    z: np.ndarray,
    win: Windows,
    *,
    m: float,
    l: float,
    sigma: tuple[float, float],
    substeps: int,
    lag: bool = False,
) -> tuple[np.ndarray, ...]:
    """Residuals (K, W*3) of every window at its unknowns ``z`` (K, L) and each window's
    normal-equation blocks ``J_k^T J_k`` (K, L, L) and ``J_k^T r_k`` (K, L) (one compiled
    function serves the cost and the step); ``L = 15`` (initial state, vehicle, ``ln tau``,
    disturbance); ``lag``: fans with the lag ``tau``, else ideal (``ln tau`` inert).  ``sigma = (sigma_xy [m],
    sigma_theta [rad])`` weights the channels."""
    outs = _chunks(slice(0, 3), z, win, m=m, l=l, sigma=sigma, substeps=substeps, lag=lag)
    return tuple(np.concatenate(parts)[: win.count] for parts in zip(*outs, strict=True))
