"""Compiled Numba baseline of the benchmark: the closed loop of :func:`hovercraft_jax.mc.run_cell`
on the bench scenario, written as a strong user would write it by hand.

One scalar loop per vehicle (``numba.prange`` over the vehicles, so over every core Numba's
thread pool has), each vehicle through every control sample: the noise draw, X-hat = X + nu,
the cascade law (11)-(30) with the hysteresis of (19)/(30), Table 2, ``substeps`` RK4 steps
of (1)-(6) over the zero-order-hold period, and the streaming metrics of
:func:`hovercraft_jax.mc.metrics.update_metrics` (window max / sums of ||e||, max orientation
error, the last-exceedance times on both threshold grids, the sign flips, divergence with the
vehicle frozen from then on).  The flat reference (8)-(9) depends on no vehicle, so it is
evaluated once per sample for all vehicles before the loop, by the oracle's closed form
(:func:`hovercraft_jax.oracle.np_flat_reference`), as the JAX step computes it once per sample
for the whole batch.  The equations mirror :mod:`hovercraft_jax.oracle` operation for
operation (the oracle test of ``tests/perf/test_numba_loop.py``).

Noise: a counter-based hash (splitmix64's finaliser ``mix``) of (seed, vehicle, sample, component)
gives a uniform in ``[0, 1)`` (24 bits in float32, 53 in float64), ``nu = amp (2 f - 1)``; it
is not JAX's threefry stream (the numbers differ, the distribution is the same).  In uint64
arithmetic (mod 2^64, ``G = 0x9E3779B97F4A7C15``): vehicle ``i``'s key
``k = mix(mix(seed + G) + G (i + 1))``, counter ``j``'s bits ``b = mix(k + G (j + 1))``,
``f = (b >> 11) 2^-53`` (float64) or ``(b >> 40) 2^-24`` (float32); the noise of sample ``s``,
component ``c`` is counter ``8 (s + 1) + c``.  The start
and the constant disturbance of each vehicle come from the same hash (counters 0-4: start
radius, angle, heading ``theta_r(0) + init_heading (2 f - 1)``; disturbance angle, yaw
``level (2 f - 1)``), as in
:func:`~hovercraft_jax.mc.draws.vehicle_from_uniforms`.  Alternatively the noise nu
(n_samples, n, 6), the starts and the disturbances are inputs (the oracle's convention).

Arithmetic: float32 or float64 throughout (no float64 constant in the float32 loop), Numba
``fastmath`` per :data:`FASTMATH` (``{"contract"}``: fused multiply-adds; ``False`` makes the
float64 loop bit-identical to the oracle's).

Scope: the bench cell's features only -- the paper's law with measured-state velocities,
ideal fans, a constant disturbance, no spreads of the vehicle or gains; anything else raises.

Run as a benchmark child: ``python -m hovercraft_jax.perf.numba_loop CONFIG-JSON`` prints
one JSON line with the keys of :func:`hovercraft_jax.perf.bench.measure`.
"""

from __future__ import annotations

import functools
import json
import math
import sys
import time
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from ..oracle import np_flat_reference, reference_derivatives
from .bench import bench_cell, peak_rss_mb, rate_record, timed_calls

__all__ = [
    "FASTMATH",
    "LoopResult",
    "draw_starts",
    "loop_reference",
    "run_loop",
    "measure",
]

#: the default ``fastmath`` of each implementation (Numba's flag sets; ``False``: strict IEEE,
#: the oracle's arithmetic).  A default must keep NaN/inf semantics (no ``nnan``/``ninf``, so
#: not ``True``): the divergence test ``isfinite`` must not be folded away.
#: ``contract`` (fused multiply-adds, as XLA:CPU forms them in the JAX path): about 10-15 % less CPU
#: time per step than ``False`` in float32 and float64 (results/bench/NOTES.md), and float64 still
#: matches the oracle to 1e-8 m (tests/perf/test_numba_loop.py runs this default).
FASTMATH: dict[str, Any] = {"numba-f32": {"contract"}, "numba-f64": {"contract"}}
#: named flag sets a benchmark configuration may ask for (``"fastmath": NAME``)
FASTMATH_SETS: dict[str, Any] = {
    "off": False,
    "contract": {"contract"},
    "safe": {"contract", "afn", "arcp", "nsz", "reassoc"},
    "on": True,  # = {"fast"}: includes nnan/ninf, so isfinite may be assumed true
}

#: vehicles per block handed to a thread (``numba.parallel_chunksize``; a vehicle's 500 samples
#: take about 0.3 ms, so a block is about 20 ms of work)
CHUNK = 64

_U64 = np.uint64
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31 = np.uint64(30), np.uint64(27), np.uint64(31)
_S11, _S40 = np.uint64(11), np.uint64(40)
#: counters of a vehicle's draws: start radius, angle, heading; disturbance angle, yaw; the
#: noise of sample k, component c is counter 8 (k + 1) + c
_C_RADIUS, _C_ANGLE, _C_HEADING, _C_DIST_ANGLE, _C_DIST_YAW = 0, 1, 2, 3, 4


@numba.njit(cache=False)
def _mix(z: Any) -> Any:
    """splitmix64's finaliser (a bijection of uint64 with full avalanche)."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@numba.njit(cache=False)
def _vehicle_key(seed: Any, i: Any) -> Any:
    """The 64-bit key of vehicle ``i`` of a run with ``seed`` (a splitmix64 stream of the seed)."""
    return _mix(_mix(_U64(seed) + _GOLDEN) + _GOLDEN * _U64(i + 1))


@numba.njit(cache=False)
def _bits(vkey: Any, j: Any) -> Any:
    """Hash of counter ``j`` of a vehicle: position ``j`` of the splitmix64 stream from ``vkey``."""
    return _mix(vkey + _GOLDEN * _U64(j + 1))


@numba.njit(cache=False)
def _u01_f64(h: Any) -> Any:
    return np.float64(np.int64(h >> _S11)) * np.float64(2.0**-53)  # [0, 1), 53 bits


@numba.njit(cache=False)
def _u01_f32(h: Any) -> Any:
    return np.float32(np.int32(h >> _S40)) * np.float32(2.0**-24)  # [0, 1), 24 bits


def _u01(dtype: Any) -> Any:
    return _u01_f32 if np.dtype(dtype) == np.float32 else _u01_f64


def _array(a: Any, dt: np.dtype, shape: tuple[int, ...]) -> np.ndarray:
    """``a`` as a fresh writable C-ordered ``dt`` array of ``shape`` (broadcast or reshaped): one
    array type for Numba, so one compilation (a read-only view would be another type)."""
    a = np.asarray(a, dt)
    a = a.reshape(shape) if -1 in shape or a.size == math.prod(shape) else np.broadcast_to(a, shape)
    return np.array(a, dtype=dt, order="C", copy=True)


@functools.cache
def _draw_kernel(dtype_name: str) -> Any:
    T, u01 = np.dtype(dtype_name).type, _u01(dtype_name)
    one, two, two_pi = T(1.0), T(2.0), T(2.0) * T(math.pi)

    @numba.njit(cache=False)  # serial: O(n) work beside the loop's O(n n_samples), quick to compile
    def draw(seed: Any, n: Any, p0: Any, offset: Any, heading: Any, level: Any, X0: Any, dist: Any) -> None:
        # p0: (x_r, y_r, theta_r, x_r', y_r', theta_r') at t = 0
        for i in range(n):
            vkey = _vehicle_key(seed, i)
            r = offset * math.sqrt(u01(_bits(vkey, _C_RADIUS)))
            a = two_pi * u01(_bits(vkey, _C_ANGLE))
            X0[i, 0] = p0[0] + r * math.cos(a)
            X0[i, 1] = p0[1] + r * math.sin(a)
            X0[i, 2] = p0[2] + heading * (two * u01(_bits(vkey, _C_HEADING)) - one)
            X0[i, 3], X0[i, 4], X0[i, 5] = p0[3], p0[4], p0[5]
            ang = two_pi * u01(_bits(vkey, _C_DIST_ANGLE))  # MODEL.md §7 constant draw
            dist[i, 0] = level[0] * math.cos(ang)
            dist[i, 1] = level[1] * math.sin(ang)
            dist[i, 2] = level[2] * (two * u01(_bits(vkey, _C_DIST_YAW)) - one)

    return draw


@functools.cache
def _loop_kernel(dtype_name: str, fastmath: Any) -> Any:
    """The jitted closed loop for one dtype and ``fastmath`` flag set (a hashable form)."""
    T, u01 = np.dtype(dtype_name).type, _u01(dtype_name)
    fm = set(fastmath) if isinstance(fastmath, frozenset) else fastmath
    zero, one, two, six = T(0.0), T(1.0), T(2.0), T(6.0)
    pi, two_pi = T(math.pi), T(2.0) * T(math.pi)
    jit = numba.njit(fastmath=fm, cache=False)

    @jit
    def wrap(a: Any) -> Any:  # (22): into (-pi, pi]
        w = (a + pi) % two_pi - pi
        return pi if w == -pi else w

    @jit
    def hyst(s: Any, eps: Any, held: Any) -> Any:  # sgn_eps of (19)/(30)
        if s > eps:
            return one
        if s < -eps:
            return -one
        if held == zero:
            return one if s >= zero else -one
        return held

    @jit
    def rhs(th: Any, vx: Any, vy: Any, om: Any, u1: Any, u2: Any, d0: Any, d1: Any, d2: Any, beta: Any, gamma: Any):
        # (1)-(6)
        return (
            vx,
            vy,
            om,
            -beta * vx + u1 * math.cos(th) + d0,
            -beta * vy + u1 * math.sin(th) + d1,
            -gamma * om + u2 + d2,
        )

    @jit
    def vehicle(
        i, seed, X0, dist, nu, amp, ref, plant, gains, Ts, substeps, thr, athr, transient, cap,
        rec, ult, sum_e, sum_e2, theta_max, last, last_th, switches, diverged, t_div, X_final,
    ):  # fmt: skip
        """Vehicle ``i``: its whole run, scalar, into row ``i`` of the outputs."""
        n_samples = ref.shape[0]
        given = nu.shape[0] > 0
        record = rec.shape[0] > 0
        m, l, J, beta, gamma, F_fwd, F_rev = plant[0], plant[1], plant[2], plant[3], plant[4], plant[5], plant[6]
        lam, kk, lam_th, eps, eps_th, th_max, beta_m = (
            gains[0],
            gains[1],
            gains[2],
            gains[3],
            gains[4],
            gains[5],
            gains[6],
        )
        h = Ts / T(substeps)
        h2, h6 = h / two, h / six
        x, y, th, vx, vy, om = X0[i, 0], X0[i, 1], X0[i, 2], X0[i, 3], X0[i, 4], X0[i, 5]
        d0, d1, d2 = dist[i, 0], dist[i, 1], dist[i, 2]
        vkey = _vehicle_key(seed, i)
        held1, held2 = zero, zero
        m_ult, m_se, m_se2, m_th = zero, zero, zero, zero
        sw1, sw2, div, tdiv = 0, 0, False, -one
        for j in range(thr.shape[0]):
            last[i, j] = -one
        for j in range(athr.shape[0]):
            last_th[i, j] = -one
        for k in range(n_samples):
            t = T(k) * Ts
            if record:
                rec[i, k, 0], rec[i, k, 1], rec[i, k, 2] = x, y, th
                rec[i, k, 3], rec[i, k, 4], rec[i, k, 5] = vx, vy, om
            if given:
                n0, n1, n2, n3, n4, n5 = nu[k, i, 0], nu[k, i, 1], nu[k, i, 2], nu[k, i, 3], nu[k, i, 4], nu[k, i, 5]
            else:
                c0 = 8 * (k + 1)
                n0 = amp[0] * (two * u01(_bits(vkey, c0)) - one)
                n1 = amp[1] * (two * u01(_bits(vkey, c0 + 1)) - one)
                n2 = amp[2] * (two * u01(_bits(vkey, c0 + 2)) - one)
                n3 = amp[3] * (two * u01(_bits(vkey, c0 + 3)) - one)
                n4 = amp[4] * (two * u01(_bits(vkey, c0 + 4)) - one)
                n5 = amp[5] * (two * u01(_bits(vkey, c0 + 5)) - one)
            xm, ym, thm, vxm, vym, omm = x + n0, y + n1, th + n2, vx + n3, vy + n4, om + n5  # X-hat = X + nu
            pxr, pyr, dpxr, dpyr = ref[k, 0], ref[k, 1], ref[k, 2], ref[k, 3]
            u1r, theta_r, dtheta_r = ref[k, 4], ref[k, 5], ref[k, 6]
            # cascade law (11)-(30) on the measured state
            c, s = math.cos(thm), math.sin(thm)
            ex, ey = xm - pxr, ym - pyr  # (11)
            dex, dey = vxm - dpxr, vym - dpyr  # (11)
            sx, sy = dex + lam * ex, dey + lam * ey  # (13)
            s1 = c * sx + s * sy  # (15)
            s2 = -s * sx + c * sy  # (15)
            sig1 = hyst(s1, eps, held1)  # (19)
            sgn_u1r = one if u1r >= zero else -one
            ks2 = kk * s2
            theta_d = theta_r - sgn_u1r * min(max(ks2, -th_max), th_max)  # (20)
            ds2 = u1r * math.sin(thm - theta_r) + (lam - beta_m) * (-s * dex + c * dey) - omm * s1  # (17)
            unsat = one if abs(ks2) < th_max else zero
            dtheta_d = dtheta_r - sgn_u1r * kk * ds2 * unsat  # (21)
            theta_err = wrap(thm - theta_d)  # (22)
            s_theta = (omm - dtheta_d) + lam_th * theta_err  # (27)
            sig2 = hyst(s_theta, eps_th, held2)  # (30)
            # Table 2 (sign_u = -sig): one fan at a time
            pos1, pos2 = sig1 < zero, sig2 < zero
            if pos1:
                Fs, Fp = (F_fwd, zero) if pos2 else (zero, F_fwd)
            else:
                Fs, Fp = (zero, -F_rev) if pos2 else (-F_rev, zero)
            u1, u2 = (Fs + Fp) / m, (Fs - Fp) * l / J  # normalised inputs (MODEL.md §1)
            # metrics inputs at t_k, on the true state
            e = math.sqrt((x - pxr) * (x - pxr) + (y - pyr) * (y - pyr))
            the = abs(wrap(th - theta_d))
            # RK4 over the hold period (constant disturbance)
            X1, X2, X3, X4, X5, X6 = x, y, th, vx, vy, om
            for _ in range(substeps):
                a1, a2, a3, a4, a5, a6 = rhs(X3, X4, X5, X6, u1, u2, d0, d1, d2, beta, gamma)
                b1, b2, b3, b4, b5, b6 = rhs(
                    X3 + h2 * a3, X4 + h2 * a4, X5 + h2 * a5, X6 + h2 * a6, u1, u2, d0, d1, d2, beta, gamma
                )
                c1, c2, c3, c4, c5, c6 = rhs(
                    X3 + h2 * b3, X4 + h2 * b4, X5 + h2 * b5, X6 + h2 * b6, u1, u2, d0, d1, d2, beta, gamma
                )
                e1, e2, e3, e4, e5, e6 = rhs(
                    X3 + h * c3, X4 + h * c4, X5 + h * c5, X6 + h * c6, u1, u2, d0, d1, d2, beta, gamma
                )
                X1 = X1 + h6 * (a1 + two * b1 + two * c1 + e1)
                X2 = X2 + h6 * (a2 + two * b2 + two * c2 + e2)
                X3 = X3 + h6 * (a3 + two * b3 + two * c3 + e3)
                X4 = X4 + h6 * (a4 + two * b4 + two * c4 + e4)
                X5 = X5 + h6 * (a5 + two * b5 + two * c5 + e5)
                X6 = X6 + h6 * (a6 + two * b6 + two * c6 + e6)
            ok = (
                math.isfinite(X1) and math.isfinite(X2) and math.isfinite(X3)
                and math.isfinite(X4) and math.isfinite(X5) and math.isfinite(X6)
            )  # fmt: skip
            if not ok or not math.isfinite(e) or e > cap:  # diverged: frozen from t on
                div, tdiv = True, t
                break
            if t >= transient:  # the metric window
                m_ult = max(m_ult, e)
                m_se += e
                m_se2 += e * e
                m_th = max(m_th, the)
                sw1 += 1 if (held1 != zero and sig1 != held1) else 0
                sw2 += 1 if (held2 != zero and sig2 != held2) else 0
            for j in range(thr.shape[0]):
                if e > thr[j]:
                    last[i, j] = t
            for j in range(athr.shape[0]):
                if the > athr[j]:
                    last_th[i, j] = t
            x, y, th, vx, vy, om = X1, X2, X3, X4, X5, X6
            held1, held2 = sig1, sig2
        ult[i], sum_e[i], sum_e2[i], theta_max[i] = m_ult, m_se, m_se2, m_th
        switches[i, 0], switches[i, 1] = sw1, sw2
        diverged[i], t_div[i] = div, tdiv
        X_final[i, 0], X_final[i, 1], X_final[i, 2] = x, y, th
        X_final[i, 3], X_final[i, 4], X_final[i, 5] = vx, vy, om

    @numba.njit(parallel=True, fastmath=fm, cache=False)
    def loop(
        seed, X0, dist, nu, amp, ref, plant, gains, Ts, substeps, thr, athr, transient, cap,
        rec, ult, sum_e, sum_e2, theta_max, last, last_th, switches, diverged, t_div, X_final,
    ):  # fmt: skip
        for i in numba.prange(X0.shape[0]):  # the vehicles over Numba's threads
            vehicle(
                i, seed, X0, dist, nu, amp, ref, plant, gains, Ts, substeps, thr, athr, transient, cap,
                rec, ult, sum_e, sum_e2, theta_max, last, last_th, switches, diverged, t_div, X_final,
            )  # fmt: skip

    return loop


@dataclass(frozen=True)
class LoopResult:
    """Per-vehicle results of :func:`run_loop` (leading axis vehicle), the fields of
    :class:`~hovercraft_jax.mc.metrics.Metrics`: ult, sum_e, sum_e2 [m, m, m^2], theta_max [rad],
    last_exceed (n, T), last_exceed_theta (n, A) [s, -1: never], switches (n, 2), diverged,
    t_diverged [s, -1: never]; X0 (n, 6), disturbance (n, 3); X_final (n, 6): the state after
    the last sample (a diverged vehicle: the last finite one); trajectory (n, n_samples, 6): the
    state at every t_k (``record=True``), else ``None``."""

    ult: np.ndarray
    sum_e: np.ndarray
    sum_e2: np.ndarray
    theta_max: np.ndarray
    last_exceed: np.ndarray
    last_exceed_theta: np.ndarray
    switches: np.ndarray
    diverged: np.ndarray
    t_diverged: np.ndarray
    X0: np.ndarray
    disturbance: np.ndarray
    X_final: np.ndarray
    trajectory: np.ndarray | None


def _check_scope(cell: Any) -> None:
    d = cell.draws
    problems = []
    if cell.run.velocity != "state" or cell.run.controller != "paper":
        problems.append(f"run.velocity/controller = {cell.run.velocity!r}/{cell.run.controller!r}")
    if cell.actuator is not None or cell.plant is not None:
        problems.append("actuator/plant")
    if d.dist_model != "constant":
        problems.append(f"disturbance.model = {d.dist_model!r}")
    if np.any(np.asarray(d.gains) != 0) or np.any(np.asarray(d.vehicle) != 0) or float(d.rev_ratio) != 0:
        problems.append("gain/vehicle spreads")
    if float(d.init_velocity) != 0:
        problems.append("init.velocity")
    if problems:
        raise ValueError(f"numba loop: the bench cell's features only; got {', '.join(problems)}")


def loop_reference(cell: Any, n_samples: int) -> np.ndarray:
    """The flat reference (8)-(9) at t_k = k Ts, k < n_samples, on the controller's model, as
    float64 columns (x_r, y_r, x_r', y_r', u1r, theta_r, theta_r') (n_samples, 7)."""
    v = cell.vehicle
    t = np.arange(int(n_samples)) * float(cell.run.Ts)
    f = np_flat_reference(
        reference_derivatives(cell.reference)(t),
        float(v.b_lin) / float(v.m),
        float(v.b_rot) / float(v.J),
        float(cell.run.family),
    )
    cols = (*f["p"], *f["dp"], f["u1r"], f["theta_r"], f["dtheta_r"])
    return np.stack([np.broadcast_to(np.asarray(c, np.float64), t.shape) for c in cols], axis=-1)


def _fastmath_key(fastmath: Any) -> Any:
    if isinstance(fastmath, str):
        fastmath = FASTMATH_SETS[fastmath]
    return frozenset(fastmath) if isinstance(fastmath, (set, frozenset)) else bool(fastmath)


def draw_starts(cell: Any, *, seed: int, vehicles: int, dtype: Any = np.float64) -> tuple[np.ndarray, np.ndarray]:
    """The starts X0 (n, 6) and constant disturbances (n, 3) :func:`run_loop` draws from the
    hash: start uniform in the disk of radius ``init_offset`` about p_r(0), heading within
    +-``init_heading`` of theta_r(0), velocity p_r'(0), theta_r'(0); MODEL.md §7 constant draw."""
    dt = np.dtype(dtype)
    ref0 = loop_reference(cell, 1)[0]
    p0 = np.asarray([ref0[0], ref0[1], ref0[5], ref0[2], ref0[3], ref0[6]], dt)
    X0, dist = np.empty((int(vehicles), 6), dt), np.empty((int(vehicles), 3), dt)
    d = cell.draws
    level = _array(d.dist_level, dt, (3,))
    off, head = dt.type(d.init_offset), dt.type(d.init_heading)
    _draw_kernel(dt.name)(np.uint64(seed), int(vehicles), p0, off, head, level, X0, dist)
    return X0, dist


def run_loop(
    cell: Any,
    *,
    seed: int = 0,
    vehicles: int | None = None,
    dtype: Any = np.float64,
    fastmath: Any = None,
    X0: Any = None,
    disturbance: Any = None,
    noise: Any = None,
    record: bool = False,
) -> LoopResult:
    """The closed loops of ``vehicles`` vehicles of a bench-like ``cell`` (a
    :class:`~hovercraft_jax.mc.Cell`, see the module docstring for its scope) with the Monte
    Carlo's streaming metrics, in ``dtype`` (float32 or float64) under Numba ``fastmath``
    (``False``, ``True``, a flag set or a name of :data:`FASTMATH_SETS`; ``None``: the
    benchmark's default for the dtype, :data:`FASTMATH`).

    Without inputs the starts, disturbances and noise come from the hash of ``seed``; ``X0``
    (n, 6), ``disturbance`` (n, 3) and ``noise`` nu (n_samples, n, 6), if given, replace them
    (the oracle's convention: nu itself, amplitude applied).  ``record``: keep the state at
    every sample (``trajectory``)."""
    _check_scope(cell)
    dt = np.dtype(dtype)
    if fastmath is None:
        fastmath = FASTMATH["numba-f32" if dt == np.float32 else "numba-f64"]
    n_samples = cell.run.n_samples()
    if X0 is None or disturbance is None:
        if vehicles is None:
            raise ValueError("run_loop: give vehicles, or X0 and disturbance")
        X0d, distd = draw_starts(cell, seed=seed, vehicles=vehicles, dtype=dt)
    X0 = X0d if X0 is None else _array(X0, dt, (-1, 6))
    n = X0.shape[0]
    dist = distd if disturbance is None else _array(disturbance, dt, (n, 3))
    nu = np.empty((0, 0, 6), dt) if noise is None else _array(noise, dt, np.shape(noise))
    if noise is not None and nu.shape != (n_samples, n, 6):
        raise ValueError(f"noise: got shape {nu.shape}; need ({n_samples}, {n}, 6)")
    v, g = cell.vehicle, cell.gains
    plant = np.asarray(
        [v.m, v.l, v.J, float(v.b_lin) / float(v.m), float(v.b_rot) / float(v.J), v.F_fwd, v.F_rev], np.float64
    ).astype(dt)
    gains = np.asarray([g.lam, g.k, g.lam_theta, g.eps, g.eps_theta, g.theta_max, plant[3]], np.float64).astype(dt)
    amp = _array(cell.draws.noise, dt, (6,))
    thr, athr = _array(cell.thresholds, dt, (-1,)), _array(cell.angle_thresholds, dt, (-1,))
    ref = _array(loop_reference(cell, n_samples), dt, (n_samples, 7))
    rec = np.empty((n if record else 0, n_samples, 6), dt)
    out = {name: np.empty(n, dt) for name in ("ult", "sum_e", "sum_e2", "theta_max", "t_diverged")}
    last, last_th = np.empty((n, thr.shape[0]), dt), np.empty((n, athr.shape[0]), dt)
    switches, diverged, X_final = np.empty((n, 2), np.int32), np.empty(n, np.bool_), np.empty((n, 6), dt)
    kernel = _loop_kernel(dt.name, _fastmath_key(fastmath))
    with numba.parallel_chunksize(CHUNK):  # dynamic blocks of vehicles: a busy core takes fewer
        kernel(
            np.uint64(seed), X0, dist, nu, amp, ref, plant, gains, dt.type(cell.run.Ts), int(cell.run.substeps),
            thr, athr, dt.type(cell.transient), dt.type(cell.cap), rec, out["ult"], out["sum_e"], out["sum_e2"],
            out["theta_max"], last, last_th, switches, diverged, out["t_diverged"], X_final,
        )  # fmt: skip
    return LoopResult(
        last_exceed=last,
        last_exceed_theta=last_th,
        switches=switches,
        diverged=diverged,
        X0=X0,
        disturbance=dist,
        X_final=X_final,
        trajectory=rec if record else None,
        **out,
    )


# a shared name by design: every benchmark child module runs as ``python -m MODULE CFG`` and
# prints ``measure(cfg)``, so the benchmark driver treats them alike
def measure(cfg: dict[str, Any]) -> dict[str, Any]:
    """Measure one ``numba-f32`` / ``numba-f64`` benchmark configuration (``vehicles``,
    ``horizon_s``, ``reps``; optional ``fastmath`` (a name of :data:`FASTMATH_SETS`) and
    ``threads``) in this process, with the keys of :func:`hovercraft_jax.perf.bench.measure`.
    ``compile_s``: the first call, on 2 vehicles (Numba compiles the loop and the draws then)."""
    impl = cfg["impl"]
    dt = np.dtype(np.float32 if impl == "numba-f32" else np.float64)
    fastmath = cfg.get("fastmath", FASTMATH[impl])
    if cfg.get("threads"):
        numba.set_num_threads(int(cfg["threads"]))
    cell = bench_cell(float(cfg["horizon_s"]))
    n, n_samples = int(cfg["vehicles"]), cell.run.n_samples()
    c0, t0 = time.process_time(), time.perf_counter()
    run_loop(cell, seed=2013, vehicles=2, dtype=dt, fastmath=fastmath)
    compile_s, compile_cpu = time.perf_counter() - t0, time.process_time() - c0
    timed = timed_calls(lambda: run_loop(cell, seed=2013, vehicles=n, dtype=dt, fastmath=fastmath), int(cfg["reps"]))
    kernel = _loop_kernel(dt.name, _fastmath_key(fastmath))
    return {
        "impl": impl,
        **rate_record(cfg, n_samples, timed, compile_s, compile_cpu),
        "compilations": len(kernel.signatures),
        "dtype": dt.name,
        "threads": numba.get_num_threads(),
        "threading_layer": numba.threading_layer(),
        "fastmath": fastmath if isinstance(fastmath, (bool, str)) else sorted(fastmath),
        "numba": numba.__version__,
        "peak_rss_mb": peak_rss_mb(),
    }


if __name__ == "__main__":  # benchmark child: one configuration, one JSON line on stdout
    print(json.dumps(measure(json.loads(sys.argv[1]))))
