"""Property 2: discrete actuation with hysteresis (MODEL.md §1 Table 2, (19), (30)).

* In closed loop every applied ``(Fs, Fp)`` is one of the four Table 2 pairs of the
  *true* vehicle, the one Table 2 assigns to the recorded signs of u1 and u2.
* The recorded signs obey the hysteresis law, checked against the switching variables
  ``s1`` (force) and ``s_theta`` (torque) re-evaluated from the recorded states
  (:func:`~tests.properties.support.controller_trace`: same noise draws, same memory):
  outside the band the sign is forced (``u = -U sgn(s)``), strictly inside it the sign
  does not change from the previous sample, and at the first sample (memory 0) it is
  the plain sign.  Samples within ``TOL`` of a band edge are not judged (the
  re-evaluation may round differently from the simulator there).
* :func:`~hovercraft_jax.core.controller.cascade_control` on random inputs: the decisions
  follow the held memory exactly as (19)/(30) say, nothing else depends on it, and the
  switching variables are (13)-(17), (20)-(22), (27) of MODEL.md written out here.
"""

from __future__ import annotations

import math

import hypothesis.strategies as st
import jax
import numpy as np
import pytest
from hypothesis import given, note, settings

from hovercraft_jax import Circle, FlatReference, Gains, RunSettings, VehicleParams, simulate_batch
from hovercraft_jax.core.controller import cascade_control, hysteresis_sign

from .strategies import unit, vehicles
from .support import BATCH_HEALTH, FULL_AXES, Case, build_batch, controller_trace

#: a hypothesis suite: in the whole run (CI), not the edit loop (`-m "not slow"`)
pytestmark = pytest.mark.slow

N = 16
RUN = RunSettings(duration=40.0)
RUN_FD = RunSettings(duration=40.0, velocity="fd")  # velocities from finite differences of the measured pose
N_SAMPLES = 1000
TOL = 1e-9
DEFAULT_VEHICLE = VehicleParams()


@st.composite
def actuation_cases(draw, index: int) -> Case:
    """Any circle (feasible or not), any start within 3 m of it, any heading; a random
    plant (thrust asymmetric); the controller's model is the plant itself for even
    ``index`` and the nominal vehicle for odd ``index``; gains within ±50 %; noise
    up to 0.05 on every component and a constant disturbance up to 0.1."""
    veh = draw(vehicles(spread=0.3, thrust_spread=0.4))
    ref = Circle(
        radius=draw(unit(0.3, 4.0)),
        speed=draw(unit(0.05, 1.0)),
        cx=draw(unit(-2, 2)),
        cy=draw(unit(-2, 2)),
        phase=draw(unit(-math.pi, math.pi)),
    )
    d = Gains()
    g = Gains(
        lam=d.lam * draw(unit(0.5, 1.5)),
        k=d.k * draw(unit(0.5, 1.5)),
        lam_theta=d.lam_theta * draw(unit(0.5, 1.5)),
        eps=draw(unit(0.0, 0.2)),
        eps_theta=draw(unit(0.0, 0.5)),
        theta_max=draw(unit(0.2, math.pi / 2)),
    )
    p0 = ref(0.0)
    X0 = (
        float(p0[0]) + draw(unit(-3, 3)),
        float(p0[1]) + draw(unit(-3, 3)),
        draw(unit(-math.pi, math.pi)),
        draw(unit(-1, 1)),
        draw(unit(-1, 1)),
        draw(unit(-3, 3)),
    )
    a = draw(unit(0.0, 0.05))
    return Case(
        reference=ref,
        X0=X0,
        vehicle=veh,
        model=None if index % 2 == 0 else DEFAULT_VEHICLE,
        gains=g,
        noise=(a,) * 6,
        disturbance=draw(st.tuples(*[unit(-0.1, 0.1)] * 3)),
        seed=draw(st.integers(0, 2**31 - 1)),
    )


@st.composite
def actuation_batches(draw):
    return [draw(actuation_cases(i)) for i in range(N)]


def table2_pair(sign_u1: np.ndarray, sign_u2: np.ndarray, veh: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
    """MODEL.md Table 2, written out independently of the package."""
    Ff, Fr = veh.F_fwd, veh.F_rev
    Fs = np.where(sign_u1 > 0, np.where(sign_u2 > 0, Ff, 0.0), np.where(sign_u2 > 0, 0.0, -Fr))
    Fp = np.where(sign_u1 > 0, np.where(sign_u2 > 0, 0.0, Ff), np.where(sign_u2 > 0, -Fr, 0.0))
    return Fs, Fp


def hysteresis_violations(s: np.ndarray, sign_u: np.ndarray, eps: float, tol: float = TOL) -> np.ndarray:
    """Sample indices where the recorded ``sign_u = -sgn_eps(s)`` breaks (19)/(30)."""
    sig = -sign_u
    bad = np.zeros(s.shape, bool)
    bad |= (s > eps + tol) & (sig != 1)
    bad |= (s < -eps - tol) & (sig != -1)
    inside = np.abs(s) < eps - tol
    held = np.concatenate([[0.0], sig[:-1]])
    bad[1:] |= inside[1:] & (sig[1:] != held[1:])
    # first sample, no memory yet: the plain sign (+1 at s = 0)
    bad[0] |= inside[0] & (((s[0] > tol) & (sig[0] != 1)) | ((s[0] < -tol) & (sig[0] != -1)))
    return np.flatnonzero(bad)


@settings(max_examples=25, suppress_health_check=BATCH_HEALTH)
@given(actuation_batches())
def test_closed_loop_uses_table2_pairs_and_holds_signs_inside_the_band(cases):
    _check_actuation(cases, RUN)


@settings(max_examples=10, suppress_health_check=BATCH_HEALTH)
@given(actuation_batches())
def test_closed_loop_with_finite_difference_velocities(cases):
    _check_actuation(cases, RUN_FD)


def _check_actuation(cases, run):
    keys, X0, sc = build_batch(cases, run)
    out = simulate_batch(keys, X0, sc, n_samples=N_SAMPLES, axes=FULL_AXES)
    co, _ = controller_trace(keys, out, sc)
    Fs, Fp = np.asarray(out.Fs), np.asarray(out.Fp)
    su1, su2 = np.asarray(out.sign_u1), np.asarray(out.sign_u2)
    for i, c in enumerate(cases):
        veh = c.vehicle
        msg = []
        if not (np.isin(su1[i], [-1.0, 1.0]).all() and np.isin(su2[i], [-1.0, 1.0]).all()):
            msg.append("signs not in {-1, +1}")
        pairs = {(veh.F_fwd, 0.0), (0.0, veh.F_fwd), (0.0, -veh.F_rev), (-veh.F_rev, 0.0)}
        off = [k for k in range(N_SAMPLES) if (float(Fs[i, k]), float(Fp[i, k])) not in pairs]
        if off:
            msg.append(f"(Fs, Fp) not a Table 2 pair at samples {off[:5]}: {(Fs[i, off[0]], Fp[i, off[0]])}")
        eFs, eFp = table2_pair(su1[i], su2[i], veh)
        wrong = np.flatnonzero((eFs != Fs[i]) | (eFp != Fp[i]))
        if wrong.size:
            k = wrong[0]
            msg.append(
                f"Table 2 gives {(eFs[k], eFp[k])} for signs {(su1[i, k], su2[i, k])}, applied "
                f"{(Fs[i, k], Fp[i, k])} (sample {k})"
            )
        # the re-evaluated law reproduces the recorded decisions (away from band edges)
        for name, s, eps, su, sig in (
            ("s1", co.s1[i], c.gains.eps, su1[i], co.sig1[i]),
            ("s_theta", co.s_theta[i], c.gains.eps_theta, su2[i], co.sig2[i]),
        ):
            edge = np.abs(np.abs(s) - eps) < TOL
            mism = np.flatnonzero((-sig != su) & ~edge)
            if mism.size:
                msg.append(f"re-evaluated {name} decision differs from the recorded one at samples {mism[:5]}")
            v = hysteresis_violations(s, su, eps)
            if v.size:
                k = v[0]
                msg.append(
                    f"hysteresis on {name} (eps {eps}) broken at samples {v[:5]}: {name}[k-1:k+1] = "
                    f"{s[max(k - 1, 0) : k + 1]}, sign_u[k-1:k+1] = {su[max(k - 1, 0) : k + 1]}"
                )
        if msg:
            note(f"failing case (vehicle {i} of {len(cases)}): {c!r}")
            note(
                f"run: {run!r}, n_samples={N_SAMPLES}; rebuild: keys, X0, sc = build_batch([case], run); "
                f"out = simulate_batch(keys, X0, sc, n_samples={N_SAMPLES}, axes=FULL_AXES)"
            )
            for m in msg:
                note(m)
        assert not msg, msg


def test_the_hold_is_exercised_on_the_nominal_circle():
    """Non-vacuity of the property above: on the nominal circle (with noise) the held sign
    differs from the plain sign of s1 / s_theta at many samples inside the band."""
    cases = [
        Case(reference=Circle(2.0, 0.5), X0=(2.0 + 0.1 * i, 0.0, math.pi / 2, 0.0, 0.0, 0.0), noise=(0.01,) * 6, seed=i)
        for i in range(N)
    ]
    keys, X0, sc = build_batch(cases, RUN)
    out = simulate_batch(keys, X0, sc, n_samples=N_SAMPLES, axes=FULL_AXES)
    co, _ = controller_trace(keys, out, sc)
    for s, eps, su in ((co.s1, 0.05, np.asarray(out.sign_u1)), (co.s_theta, 0.05, np.asarray(out.sign_u2))):
        inside = np.abs(s) < eps - TOL
        held_differs = inside & (np.sign(s) == su)  # plain sign would give sign_u = -sign(s)
        assert held_differs[:, 1:].sum() > 100, held_differs.sum()
        assert all(hysteresis_violations(s[i], su[i], eps).size == 0 for i in range(N))


# ----------------------------------------------------------------------------- direct checks

_hysteresis = jax.jit(hysteresis_sign)


@settings(suppress_health_check=BATCH_HEALTH)
@given(
    st.lists(st.tuples(unit(-2.0, 2.0), unit(0.0, 1.0), st.sampled_from([-1.0, 0.0, 1.0])), min_size=40, max_size=40)
)
def test_hysteresis_sign_matches_the_definition(rows):
    s, eps, held = (np.asarray(col, np.float64) for col in zip(*rows, strict=True))
    got = np.asarray(_hysteresis(s, eps, held))
    inside_plain = np.where(s >= 0, 1.0, -1.0)
    want = np.where(s > eps, 1.0, np.where(s < -eps, -1.0, np.where(held == 0, inside_plain, held)))
    note(f"s={s.tolist()!r}, eps={eps.tolist()!r}, held={held.tolist()!r}")
    np.testing.assert_array_equal(got, want)


@st.composite
def controller_inputs(draw):
    f = lambda lo, hi: draw(unit(lo, hi))  # noqa: E731
    pose = (f(-3, 3), f(-3, 3), f(-4, 4))
    vel = (f(-1, 1), f(-1, 1), f(-3, 3))
    ref = dict(
        p=(f(-3, 3), f(-3, 3)),
        dp=(f(-1, 1), f(-1, 1)),
        u1r=f(-0.6, 0.6),
        theta_r=f(-math.pi, math.pi),
        dtheta_r=f(-1, 1),
    )
    held = (draw(st.sampled_from([-1.0, 0.0, 1.0])), draw(st.sampled_from([-1.0, 0.0, 1.0])))
    return pose, vel, ref, held


@jax.jit
def _control(pose, vel, ref, gains, model, h1, h2):
    return jax.vmap(cascade_control, in_axes=(0, 0, 0, None, None, 0, 0))(pose, vel, ref, gains, model, h1, h2)


@settings(suppress_health_check=BATCH_HEALTH)
@given(
    st.lists(controller_inputs(), min_size=24, max_size=24),
    st.builds(
        Gains,
        lam=unit(0.1, 3),
        k=unit(0.1, 4),
        lam_theta=unit(0.5, 10),
        eps=unit(0.0, 1.0),
        eps_theta=unit(0.0, 2.0),
        theta_max=unit(0.1, math.pi / 2),
    ),
    vehicles(spread=0.3),
)
def test_cascade_decisions_follow_the_held_memory(rows, gains, model):
    note(f"gains={gains!r}, model={model!r}, rows={rows!r}")
    pose = np.asarray([r[0] for r in rows], np.float64)
    vel = np.asarray([r[1] for r in rows], np.float64)
    n = len(rows)
    z2, z1 = np.zeros((n, 2)), np.zeros(n)
    col = lambda k: np.asarray([r[2][k] for r in rows], np.float64)  # noqa: E731
    ref = FlatReference(
        p=col("p"),
        dp=col("dp"),
        ddp=z2,
        f=z2,
        u1r=col("u1r"),
        theta_r=col("theta_r"),
        dtheta_r=col("dtheta_r"),
        ddtheta_r=z1,
        u2r=z1,
    )
    h1 = np.asarray([r[3][0] for r in rows], np.float64)
    h2 = np.asarray([r[3][1] for r in rows], np.float64)
    out = jax.tree.map(np.asarray, _control(pose, vel, ref, gains, model, h1, h2))
    free = jax.tree.map(np.asarray, _control(pose, vel, ref, gains, model, z1, z1))
    # nothing but the decisions depends on the memory
    for name in ("s1", "s2", "s_theta", "theta_d", "dtheta_d", "theta_err"):
        np.testing.assert_array_equal(getattr(out, name), getattr(free, name), err_msg=name)
    # (13), (15) written out
    sv = vel[:, :2] - ref.dp + gains.lam * (pose[:, :2] - ref.p)
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    np.testing.assert_allclose(out.s1, c * sv[:, 0] + s * sv[:, 1], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out.s2, -s * sv[:, 0] + c * sv[:, 1], rtol=1e-12, atol=1e-12)
    assert np.all((out.theta_err > -math.pi) & (out.theta_err <= math.pi)), out.theta_err
    # (17), (20), (21), (22), (27) written out from MODEL.md on the same inputs
    de = vel[:, :2] - ref.dp
    sgn = np.where(ref.u1r >= 0, 1.0, -1.0)
    ks2 = gains.k * out.s2
    theta_d = ref.theta_r - sgn * np.clip(ks2, -gains.theta_max, gains.theta_max)
    beta = model.b_lin / model.m
    ds2 = (
        ref.u1r * np.sin(pose[:, 2] - ref.theta_r)
        + (gains.lam - beta) * (-s * de[:, 0] + c * de[:, 1])
        - vel[:, 2] * out.s1
    )
    dtheta_d = ref.dtheta_r - sgn * gains.k * ds2 * (np.abs(ks2) < gains.theta_max)
    raw = pose[:, 2] - theta_d
    theta_err = raw - 2 * np.pi * np.round(raw / (2 * np.pi))
    ok = np.abs(np.abs(theta_err) - np.pi) > 1e-9  # away from the wrap's discontinuity
    ok &= np.abs(np.abs(ks2) - gains.theta_max) > 1e-9  # and from the saturation's
    np.testing.assert_allclose(out.theta_d, theta_d, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out.dtheta_d[ok], dtheta_d[ok], rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(out.theta_err[ok], theta_err[ok], rtol=1e-12, atol=1e-12)
    s_theta = (vel[:, 2] - dtheta_d) + gains.lam_theta * theta_err
    np.testing.assert_allclose(out.s_theta[ok], s_theta[ok], rtol=1e-10, atol=1e-10)
    # (19) and (30): forced outside the band, held inside, plain sign with no memory
    for s_, eps, held, sig, sign_u in (
        (out.s1, gains.eps, h1, out.sig1, out.sign_u1),
        (out.s_theta, gains.eps_theta, h2, out.sig2, out.sign_u2),
    ):
        want = np.where(
            s_ > eps, 1.0, np.where(s_ < -eps, -1.0, np.where(held == 0, np.where(s_ >= 0, 1.0, -1.0), held))
        )
        np.testing.assert_array_equal(sig, want)
        np.testing.assert_array_equal(sign_u, -sig)
