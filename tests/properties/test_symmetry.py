"""Property 4: the plant (1)-(6) and the cascade law (11)-(30) are equivariant under the
Euclidean group E(2) of the plane.

For ``T = (angle a, mirror m in {+1, -1}, shift d)`` acting as ``p -> Rot(a) diag(1, m) p + d``
(the mirror ``y -> -y`` first), on the state as
``(p, theta, v, omega) -> (T p, m theta + a, Rot(a) diag(1, m) v, m omega)`` and on a
constant disturbance as ``(dx, dy, dth) -> (Rot(a) diag(1, m) (dx, dy), m dth)``, the run
from ``T X0`` on the reference ``T p_r`` with disturbance ``T delta`` is the image of the
original run: ``X_B(t) = T X_A(t)``, the force sign is unchanged, the torque sign is
multiplied by ``m`` (so a mirror swaps starboard and port: ``(Fs, Fp)_B = (Fp, Fs)_A``),
``theta_d`` and ``theta_err`` map like ``theta`` (``theta_d`` modulo 2 pi).  This holds for
either reference family (``family`` is drawn): the backward family adds pi to
``theta_r`` in both runs.  Noise is zero (its realisations are not transformed).

Exactness and the comparison window.  In float64 the two runs differ only by rounding
(~1e-15 relative), which the continuous dynamics carry along without amplification
over a few seconds; what can break the equality is a *discontinuous* decision taken
differently because of that rounding.  The test therefore compares the first
``WINDOW`` = 125 samples (5 s at Ts = 0.04 s, Ts drawn in [0.02, 0.05]) and stops at
the first sample where, in either run, a switching variable is within ``EVENT_TOL`` =
1e-7 of a discontinuity of the law: ``|s1| = eps``, ``|s_theta| = eps_theta``, ``s1 = 0`` or
``s_theta = 0`` at the first sample (memory 0 takes the plain sign, which is not
mirror-symmetric at exactly 0: ``+1``), ``|theta_err| = pi`` (the wrap of (22) maps
both ``+-pi`` to ``+pi``), ``|k s2| = theta_max`` (the saturation indicator of (21)), or
``|u1r| < 1e-4`` (sign of u1r, ill-conditioned theta_r).  Up to that sample states must
agree within ``ATOL`` = 1e-9 and signs exactly.  Measured over these tests' examples:
``|X_B - T X_A| <= 2e-14`` within the window (and no pair drifted past 1e-6 even over
the whole 40 s); 87 % of the pairs reach the full window, the others stop at an event,
mostly at sample 0 of hypothesis's simplest examples (e.g. ``s1 = -eps`` exactly).

Phase shift.  Shifting a circle's phase by ``alpha`` is the same as rotating the whole
scenario by ``alpha`` about the circle's centre (the simulator always starts at t = 0,
so a phase shift cannot be expressed as a start at a later time): tested with
:class:`~hovercraft_jax.Circle` pytrees directly, combined with a translation of the centre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import hypothesis.strategies as st
import numpy as np
import pytest
from hypothesis import given, note, settings

from hovercraft_jax import Circle, Gains, RunSettings, simulate_batch
from hovercraft_jax.core.reference import wrap

from .strategies import lissajous_candidates, unit, vehicles
from .support import BATCH_HEALTH, FULL_AXES, Case, Transformed, build_batch, controller_trace

#: a hypothesis suite: in the whole run (CI), not the edit loop (`-m "not slow"`)
pytestmark = pytest.mark.slow

N_PAIRS = 8
N = 2 * N_PAIRS  # runs A (first half) and their images B
N_SAMPLES = 1000  # the compiled shape shared with the other closed-loop tests; only WINDOW is compared
WINDOW = 125
EVENT_TOL = 1e-7
ATOL = 1e-9


@dataclass(frozen=True)
class Transform:
    """``p -> Rot(angle) diag(1, mirror) p + (dx, dy)``; ``about``: rotate about this point."""

    angle: float = 0.0
    mirror: float = 1.0
    dx: float = 0.0
    dy: float = 0.0
    about: tuple = (0.0, 0.0)

    def matrix(self) -> np.ndarray:
        c, s = math.cos(self.angle), math.sin(self.angle)
        return np.array([[c, -s], [s, c]]) @ np.diag([1.0, self.mirror])

    def point(self, p: np.ndarray) -> np.ndarray:
        """Image of points ``p`` (..., 2)."""
        o = np.asarray(self.about)
        return (np.asarray(p) - o) @ self.matrix().T + o + np.array([self.dx, self.dy])

    def vector(self, v: np.ndarray) -> np.ndarray:
        return np.asarray(v) @ self.matrix().T

    def state(self, X: np.ndarray) -> np.ndarray:
        """Image of states ``X`` (..., 6)."""
        X = np.asarray(X, np.float64)
        out = np.empty_like(X)
        out[..., 0:2] = self.point(X[..., 0:2])
        out[..., 2] = self.mirror * X[..., 2] + self.angle
        out[..., 3:5] = self.vector(X[..., 3:5])
        out[..., 5] = self.mirror * X[..., 5]
        return out

    def disturbance(self, d: tuple) -> tuple:
        dxy = self.vector(np.asarray(d[:2]))
        return (float(dxy[0]), float(dxy[1]), float(self.mirror * d[2]))


def transforms(kind: str) -> st.SearchStrategy[Transform]:
    ang, shift = unit(-math.pi, math.pi), unit(-5.0, 5.0)
    if kind == "rotation":
        return st.builds(Transform, angle=ang)
    if kind == "translation":
        return st.builds(Transform, dx=shift, dy=shift)
    if kind == "mirror":
        return st.just(Transform(mirror=-1.0))
    return st.builds(Transform, angle=ang, mirror=st.sampled_from([1.0, -1.0]), dx=shift, dy=shift)


@st.composite
def original_cases(draw, reference) -> Case:
    """A run A: random plant, gains within ±50 %, start within 2 m of p_r(0) with any
    heading and velocity, constant disturbance up to 0.2, no noise."""
    d = Gains()
    g = Gains(
        lam=d.lam * draw(unit(0.5, 1.5)),
        k=d.k * draw(unit(0.5, 1.5)),
        lam_theta=d.lam_theta * draw(unit(0.5, 1.5)),
        eps=d.eps * draw(unit(0.5, 1.5)),
        eps_theta=d.eps_theta * draw(unit(0.5, 1.5)),
        theta_max=draw(unit(0.3, math.pi / 2)),
    )
    p0 = np.asarray(reference(0.0))
    X0 = (
        float(p0[0]) + draw(unit(-2, 2)),
        float(p0[1]) + draw(unit(-2, 2)),
        draw(unit(-math.pi, math.pi)),
        draw(unit(-0.5, 0.5)),
        draw(unit(-0.5, 0.5)),
        draw(unit(-2, 2)),
    )
    return Case(
        reference=reference,
        X0=X0,
        vehicle=draw(vehicles(spread=0.3, thrust_spread=0.3)),
        gains=g,
        disturbance=draw(st.tuples(*[unit(-0.2, 0.2)] * 3)),
        seed=0,
    )


def image_case(c: Case, T: Transform, reference) -> Case:
    return Case(
        reference=reference,
        X0=tuple(float(v) for v in T.state(np.asarray(c.X0))),
        vehicle=c.vehicle,
        gains=c.gains,
        disturbance=T.disturbance(c.disturbance),
        seed=c.seed,
    )


def _events(co, u1r, gains_list) -> np.ndarray:
    """(N, K) bool: samples at which the law is within EVENT_TOL of a discontinuity."""
    eps = np.asarray([g.eps for g in gains_list])[:, None]
    eps_t = np.asarray([g.eps_theta for g in gains_list])[:, None]
    k = np.asarray([g.k for g in gains_list])[:, None]
    tmax = np.asarray([g.theta_max for g in gains_list])[:, None]
    ev = (np.abs(np.abs(co.s1) - eps) < EVENT_TOL) | (np.abs(np.abs(co.s_theta) - eps_t) < EVENT_TOL)
    ev |= np.abs(np.abs(co.theta_err) - math.pi) < EVENT_TOL
    ev |= np.abs(np.abs(k * co.s2) - tmax) < EVENT_TOL
    ev |= np.abs(u1r) < 1e-4
    ev[:, 0] |= (np.abs(co.s1[:, 0]) < EVENT_TOL) | (np.abs(co.s_theta[:, 0]) < EVENT_TOL)
    return ev


def check_pairs(A: list[Case], B: list[Case], Ts_: list[Transform], run: RunSettings) -> list[int]:
    """Simulate the pairs in one batch and check B = T A over the valid window; returns the
    window length of each pair."""
    cases = A + B
    keys, X0, sc = build_batch(cases, run)
    out = simulate_batch(keys, X0, sc, n_samples=N_SAMPLES, axes=FULL_AXES)
    co, u1r = controller_trace(keys, out, sc)
    ev = _events(co, u1r, [c.gains for c in cases])
    X = np.asarray(out.X)
    su1, su2 = np.asarray(out.sign_u1), np.asarray(out.sign_u2)
    Fs, Fp = np.asarray(out.Fs), np.asarray(out.Fp)
    th_d, th_e = np.asarray(out.theta_d), np.asarray(out.theta_err)
    windows = []
    for i, T in enumerate(Ts_):
        j = N_PAIRS + i
        hit = np.flatnonzero((ev[i] | ev[j])[:WINDOW])
        kv = int(hit[0]) if hit.size else WINDOW  # decisions compared on [0, kv), states on [0, kv]
        windows.append(kv)
        msg = []
        dX = np.abs(X[j, : kv + 1] - T.state(X[i, : kv + 1])).max(axis=0)
        if not np.all(dX <= ATOL):
            msg.append(f"state mismatch |X_B - T X_A| per component over [0, {kv}]: {dX}")
        if not np.array_equal(su1[j, :kv], su1[i, :kv]):
            msg.append(f"force signs differ at samples {np.flatnonzero(su1[j, :kv] != su1[i, :kv])[:5]}")
        if not np.array_equal(su2[j, :kv], T.mirror * su2[i, :kv]):
            msg.append(f"torque signs not m * original at {np.flatnonzero(su2[j, :kv] != T.mirror * su2[i, :kv])[:5]}")
        eFs, eFp = (Fs[i, :kv], Fp[i, :kv]) if T.mirror > 0 else (Fp[i, :kv], Fs[i, :kv])
        if not (np.array_equal(Fs[j, :kv], eFs) and np.array_equal(Fp[j, :kv], eFp)):
            msg.append("fan forces are not the (mirror-swapped) original ones")
        d_thd = np.abs(np.asarray(wrap(th_d[j, :kv] - (T.mirror * th_d[i, :kv] + T.angle)))).max(initial=0.0)
        d_the = np.abs(th_e[j, :kv] - T.mirror * th_e[i, :kv]).max(initial=0.0)
        if not (d_thd <= ATOL and d_the <= ATOL):
            msg.append(f"theta_d / theta_err do not map like theta: {d_thd}, {d_the}")
        if msg:
            note(f"failing pair {i}: run A = {A[i]!r}")
            note(f"transform {T!r}; run B = {B[i]!r}")
            note(
                f"run = {run!r}; rebuild: keys, X0, sc = build_batch([A, B], run); "
                f"out = simulate_batch(keys, X0, sc, n_samples={N_SAMPLES}, axes=FULL_AXES)"
            )
            for m in msg:
                note(m)
        assert not msg, msg
    return windows


def runs() -> st.SearchStrategy[RunSettings]:
    # the duration is only metadata here (the scan length is N_SAMPLES); it must be a multiple of Ts
    return st.builds(
        lambda Ts, family: RunSettings(Ts=Ts, duration=N_SAMPLES * Ts, family=family),
        Ts=unit(0.02, 0.05),
        family=st.sampled_from([1.0, -1.0]),
    )


def _e2_test(data, kind: str) -> None:
    base = data.draw(lissajous_candidates(), label="base")
    run = data.draw(runs(), label="run")
    ref_a = Transformed(base)
    A, B, Ts_ = [], [], []
    for _ in range(N_PAIRS):
        T = data.draw(transforms(kind))
        c = data.draw(original_cases(ref_a))
        ref_b = Transformed(base, angle=T.angle, mirror=T.mirror, dx=T.dx, dy=T.dy)
        A.append(c), B.append(image_case(c, T, ref_b)), Ts_.append(T)
    w = check_pairs(A, B, Ts_, run)
    note(f"compared windows (samples): {w}")


@settings(max_examples=20, suppress_health_check=BATCH_HEALTH)
@given(st.data())
def test_rotation_rotates_the_run(data):
    _e2_test(data, "rotation")


@settings(max_examples=20, suppress_health_check=BATCH_HEALTH)
@given(st.data())
def test_translation_translates_the_run(data):
    _e2_test(data, "translation")


@settings(max_examples=20, suppress_health_check=BATCH_HEALTH)
@given(st.data())
def test_mirror_mirrors_the_run_and_swaps_the_fans(data):
    _e2_test(data, "mirror")


@settings(max_examples=20, suppress_health_check=BATCH_HEALTH)
@given(st.data())
def test_any_euclidean_motion_maps_the_run(data):
    _e2_test(data, "general")


@settings(max_examples=20, suppress_health_check=BATCH_HEALTH)
@given(st.data())
def test_circle_phase_shift_equals_rotation_about_the_centre(data):
    run = data.draw(runs(), label="run")
    A, B, Ts_ = [], [], []
    for _ in range(N_PAIRS):
        ref_a = data.draw(
            st.builds(
                Circle,
                radius=unit(0.5, 4.0),
                speed=unit(0.1, 0.8),
                cx=unit(-3, 3),
                cy=unit(-3, 3),
                phase=unit(-math.pi, math.pi),
            )
        )
        alpha = data.draw(unit(-math.pi, math.pi))
        shift = (data.draw(unit(-3, 3)), data.draw(unit(-3, 3)))
        ref_b = Circle(
            radius=ref_a.radius,
            speed=ref_a.speed,
            cx=ref_a.cx + shift[0],
            cy=ref_a.cy + shift[1],
            phase=ref_a.phase + alpha,
        )
        T = Transform(angle=alpha, dx=shift[0], dy=shift[1], about=(ref_a.cx, ref_a.cy))
        c = data.draw(original_cases(ref_a))
        A.append(c), B.append(image_case(c, T, ref_b)), Ts_.append(T)
    w = check_pairs(A, B, Ts_, run)
    note(f"compared windows (samples): {w}")
