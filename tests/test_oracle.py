"""The NumPy oracle (hovercraft_jax.oracle) against the JAX closed loop, in float64.

1. one control sample on random states, memories, times, noise and per-vehicle
   parameters agrees to 1e-12;
2. whole runs agree sample by sample (up to the first hysteresis decision that flips
   on a last-bit rounding difference, if any);
3. the closed-form circle / Lissajous derivatives agree with the autodiff ones.
"""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax import (
    Circle,
    Disturbance,
    Gains,
    Lissajous,
    RunSettings,
    Scenario,
    VehicleParams,
    derivatives,
    flat_reference,
    initial_state,
    simulate_batch,
    step,
)
from hovercraft_jax.core.controller import cascade_control, velocity_estimate
from hovercraft_jax.core.disturbances import draw_noise
from hovercraft_jax.core.simulate import scenario_axes
from hovercraft_jax.oracle import (
    GAINS_DEFAULTS,
    RUN_DEFAULTS,
    VEHICLE_DEFAULTS,
    OracleDisturbance,
    OracleState,
    circle_derivatives,
    lissajous_derivatives,
    noise_at,
    noise_sequence,
    np_flat_reference,
    oracle_initial_state,
    oracle_rollout,
    oracle_step,
)

ATOL_STEP = 1e-12
NAMES = ("m", "J", "l", "b_lin", "b_rot", "F_fwd", "F_rev")


def random_vehicle(rng, n):
    """Per-vehicle parameters within +-25 % of the defaults."""
    base = VehicleParams()
    return VehicleParams(**{k: getattr(base, k) * rng.uniform(0.75, 1.25, n) for k in NAMES})


def random_gains(rng, n):
    return Gains(
        lam=rng.uniform(0.3, 3.0, n),
        k=rng.uniform(0.3, 4.0, n),
        lam_theta=rng.uniform(2.0, 10.0, n),
        eps=rng.uniform(0.0, 0.1, n),
        eps_theta=rng.uniform(0.0, 0.1, n),
        theta_max=rng.uniform(0.3, math.pi / 2, n),
    )


def random_reference(rng, kind):
    if kind == "circle":
        return Circle(
            radius=rng.uniform(0.8, 3.0),
            speed=rng.uniform(0.2, 0.8),
            cx=rng.uniform(-1, 1),
            cy=rng.uniform(-1, 1),
            phase=rng.uniform(-3, 3),
        )
    return Lissajous(
        ax=rng.uniform(1.0, 3.0),
        ay=rng.uniform(0.5, 1.5),
        wx=rng.uniform(0.15, 0.3),
        wy=rng.uniform(0.3, 0.6),
        px=rng.uniform(-3, 3),
        py=rng.uniform(-3, 3),
        cx=rng.uniform(-1, 1),
        cy=rng.uniform(-1, 1),
    )


def _tree_np(tree):
    return jax.tree.map(np.asarray, tree)


def random_disturbance(rng, n, level, model, hold=2.0):
    """A batch of ``n`` disturbance realisations drawn with NumPy (no JAX compile): the
    realisation, not the distribution, is what the comparison needs."""
    level = np.broadcast_to(np.asarray(level, float), (n, 3))
    ang = rng.uniform(0, 2 * np.pi, n)
    value = np.column_stack([level[:, 0] * np.cos(ang), level[:, 1] * np.sin(ang), level[:, 2] * rng.uniform(-1, 1, n)])
    return Disturbance(
        level=level,
        value=value,
        freq=rng.uniform(0.05, 0.5, (n, 3)),
        phase=rng.uniform(0, 2 * np.pi, (n, 3)),
        key=rng.integers(0, 2**32, (n, 2), dtype=np.uint64).astype(np.uint32),
        hold=np.full(n, float(hold)),
        model=model,
    )


_AXES = scenario_axes(vehicle=0, model=0, gains=0, noise=0, disturbance=0)


@jax.jit
def _jax_step(keys, state, ks, sc):
    """The vmapped JAX step, and the controller's internal signals (s1, s2, s_theta,
    dtheta_d) from the JAX modules on the same measured state."""

    def control(key, st, k, s):
        Ts = jnp.asarray(s.run.Ts, jnp.float64)
        t = jnp.asarray(k, jnp.float64) * Ts
        meas = st.X + draw_noise(jax.random.fold_in(key, k), s.noise, jnp.float64)
        prev = jnp.where(k == 0, meas[:3], st.prev_pose)
        vel = velocity_estimate(meas, prev, Ts, s.run.velocity)
        ref = flat_reference(s.reference, t, s.model, s.run.family)
        return cascade_control(meas[:3], vel, ref, s.gains, s.model, *st.memory)  # the paper law's (held1, held2)

    new, rec = jax.vmap(step, in_axes=(0, 0, 0, _AXES))(keys, state, ks, sc)
    return new, rec, jax.vmap(control, in_axes=(0, 0, 0, _AXES))(keys, state, ks, sc)


CASES = [  # reference, velocity mode, disturbance model (each with both families)
    ("circle", "state", "sinusoid"),
    ("lissajous", "fd", "piecewise"),
    ("lissajous", "state", "constant"),
]


@pytest.mark.parametrize("kind,velocity,dist_model", CASES)
def test_step_matches_jax(kind, velocity, dist_model):
    """One sample on random X (theta over several turns), held signs in {-1, 0, 1},
    times k Ts (k = 0 included), noise drawn per vehicle key, per-vehicle plant,
    nominal model, gains, noise amplitudes and disturbances: X, memory, previous pose,
    fans, signs, theta_d/theta_err/theta_r and the internal s1, s2, s_theta, dtheta_d
    agree to 1e-12, for the forward and the backward family."""
    rng = np.random.default_rng(CASES.index((kind, velocity, dist_model)))
    n = 200
    for family in (1.0, -1.0):  # new draws, same compiled function (family is a leaf)
        run = RunSettings(Ts=0.04, substeps=4, velocity=velocity, family=family)
        vehicle, model, gains = random_vehicle(rng, n), random_vehicle(rng, n), random_gains(rng, n)
        reference = random_reference(rng, kind)
        amp = rng.uniform(0.0, 0.1, (n, 6))
        level = rng.uniform(0.0, 0.2, (n, 3))
        dist = random_disturbance(rng, n, level, dist_model, hold=1.3)
        keys = jax.random.split(jax.random.key(int(rng.integers(2**31))), n)
        X = np.column_stack(
            [
                rng.uniform(-4, 4, (n, 2)),
                rng.uniform(-3 * np.pi, 3 * np.pi, n),
                rng.uniform(-1, 1, (n, 2)),
                rng.uniform(-3, 3, n),
            ]
        )
        prev = X[:, :3] - run.Ts * X[:, 3:6] + rng.uniform(-0.02, 0.02, (n, 3))
        held1 = rng.integers(-1, 2, n).astype(float)
        held2 = rng.integers(-1, 2, n).astype(float)
        ks = rng.integers(0, 4000, n)
        ks[:10] = 0
        sc = Scenario(
            vehicle=vehicle, model=model, gains=gains, reference=reference, run=run, noise=amp, disturbance=dist
        )
        jstate = dataclasses.replace(
            jax.vmap(initial_state)(jnp.asarray(X)),
            memory=(jnp.asarray(held1), jnp.asarray(held2)),
            prev_pose=jnp.asarray(prev),
        )
        jnew, jrec, jout = _tree_np(_jax_step(keys, jstate, jnp.asarray(ks), sc))

        nu = noise_at(keys, amp, ks)
        onew, orec = oracle_step(
            OracleState(X=X, held1=held1, held2=held2, prev_pose=prev),
            ks,
            reference=reference,
            vehicle=vehicle,
            model=model,
            gains=gains,
            run=run,
            noise=nu,
            disturbance=dist,
        )
        np.testing.assert_allclose(onew.X, jnew.X, rtol=0, atol=ATOL_STEP)
        np.testing.assert_array_equal(onew.held1, jnew.memory[0])
        np.testing.assert_array_equal(onew.held2, jnew.memory[1])
        np.testing.assert_allclose(onew.prev_pose, jnew.prev_pose, rtol=0, atol=ATOL_STEP)
        for name in ("Fs", "Fp", "sign_u1", "sign_u2"):
            np.testing.assert_array_equal(orec[name], getattr(jrec, name), err_msg=name)
        for name in ("t", "p_ref", "theta_r", "theta_d", "theta_err"):
            np.testing.assert_allclose(orec[name], getattr(jrec, name), rtol=0, atol=ATOL_STEP, err_msg=name)
        assert set(np.unique(held1)) == {-1.0, 0.0, 1.0}  # all three memories were exercised
        assert len(np.unique(2 * orec["sign_u1"] + orec["sign_u2"])) == 4  # all four Table 2 rows
        # theta_r' and theta_r'' scale with 1/|f_r|^2: where a random figure-eight passes near
        # |f_r| = 0 (measured: u1r = -0.023, u2r = -128) s_theta ~ 26 differs by 2e-12, so
        # the internal signals get a relative tolerance on top
        for name in ("s1", "s2", "s_theta", "dtheta_d"):
            np.testing.assert_allclose(orec[name], getattr(jout, name), rtol=ATOL_STEP, atol=ATOL_STEP, err_msg=name)


# ------------------------------------------------------------------------ whole runs


def _jax_run(X0, *, reference, run, noise, level, dist_model, vehicle=None, model=None, gains=None, seed=0):
    """A JAX batch run plus the exact inputs (noise sequence, disturbances) the oracle needs."""
    n = X0.shape[0]
    vehicle = vehicle or VehicleParams()
    model = model or vehicle
    gains = gains or Gains()
    bcast = lambda tree: jax.tree.map(lambda a: jnp.broadcast_to(jnp.asarray(a, float), (n,)), tree)  # noqa: E731
    dist = random_disturbance(np.random.default_rng(seed), n, level, dist_model)
    keys = jax.random.split(jax.random.key(seed + 1), n)
    amp = jnp.broadcast_to(jnp.asarray(noise, float), (6,))
    sc = Scenario(
        vehicle=bcast(vehicle),
        model=model,
        gains=bcast(gains),
        reference=reference,
        run=run,
        noise=amp,
        disturbance=dist,
    )
    out = _tree_np(simulate_batch(keys, X0, sc))
    nu = noise_sequence(keys, amp, run.n_samples()) if np.any(np.asarray(noise) != 0) else None
    return out, nu, dist


def _agreement(jout, orac):
    """Per vehicle: the first sample whose fan signs differ (n if none) and the largest
    state / theta_d difference over the samples before it."""
    sj = np.stack([jout.sign_u1, jout.sign_u2], -1)
    so = np.stack([orac["sign_u1"], orac["sign_u2"]], -1)
    diff = np.any(sj != so, axis=-1)
    n = diff.shape[1]
    first = np.where(diff.any(axis=1), diff.argmax(axis=1), n)
    before = np.arange(n)[None, :] < first[:, None]
    dX = np.where(before[..., None], np.abs(jout.X - orac["X"]), 0.0).max()
    dth = np.where(before, np.abs(jout.theta_d - orac["theta_d"]), 0.0).max()
    return first, dX, dth


def _starts(rng, n):
    X0 = np.zeros((n, 6))
    X0[1:, 0:2] = rng.uniform(-3, 3, (n - 1, 2))
    X0[1:, 2] = rng.uniform(-np.pi, np.pi, n - 1)
    X0[1:, 3:5] = rng.uniform(-0.3, 0.3, (n - 1, 2))
    return X0


RUNS = {
    # name: reference, run settings, noise amplitude, disturbance level, model, plant
    # (the noise-free run uses the "constant" model at level 0: exactly zero, and it shares
    # the compiled simulation with the noisy run)
    "noise_free_circle": (Circle(2.0, 0.5), RunSettings(duration=40.0), 0.0, 0.0, "constant", None),
    "noisy_circle_constant": (Circle(2.0, 0.5), RunSettings(duration=40.0), 0.05, 0.05, "constant", None),
    # finite-difference velocities, camera noise, sinusoidal disturbance, plant != model
    "fd_lissajous_sinusoid_mismatch": (
        Lissajous(),
        RunSettings(duration=40.0, velocity="fd"),
        [0.005, 0.005, 0.02, 0.0, 0.0, 0.0],
        0.05,
        "sinusoid",
        VehicleParams(m=0.9, J=0.01, b_lin=0.5, F_fwd=0.38, F_rev=0.35),
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(RUNS))
def test_whole_runs_agree(name):
    """Eight vehicles (one from the origin at rest, seven from random starts) for
    1000 samples (40 s); the noisy runs are fed the JAX noise sequence and disturbance
    draws.  The comparison runs up to the first sample where a fan sign differs, with
    1e-9 on the state and theta_d.

    Measured (jax 0.10.2, x86-64 CPU): no decision ever flipped -- every vehicle
    agreed over the whole run, state within 1e-13 (these cases, and 4 x 512
    vehicles x 80 s including k = 4 far starts, fd on an R = 0.8 m circle and a 0.3 rad/s
    figure-eight: max state difference 4e-13).  A flip needs s1 or s_theta within
    rounding (~1e-15) of +-eps at a sample, so the nominal run must agree over all of
    it and the others over at least the first 30 s (750 samples).
    """
    reference, run, noise, level, dist_model, plant = RUNS[name]
    rng = np.random.default_rng(7)
    X0 = _starts(rng, 8)
    model = VehicleParams()
    vehicle = plant or model
    jout, nu, dist = _jax_run(
        X0, reference=reference, run=run, noise=noise, level=level, dist_model=dist_model, vehicle=vehicle, model=model
    )
    orac = oracle_rollout(X0, nu, reference=reference, run=run, vehicle=vehicle, model=model, disturbance=dist)
    n = run.n_samples()
    assert orac["X"].shape == jout.X.shape == (8, n, 6)
    first, dX, dth = _agreement(jout, orac)
    assert dX < 1e-9 and dth < 1e-9, (dX, dth)
    required = n if name == "noise_free_circle" else 750
    assert first.min() >= required, first
    np.testing.assert_allclose(orac["t"], jout.t[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(orac["p_ref"], jout.p_ref, rtol=0, atol=1e-12)
    if name == "noise_free_circle":  # the nominal run converges (MODEL.md §7), in the oracle too
        e = np.hypot(*(orac["X"][0, :, :2] - orac["p_ref"][0]).T)
        assert e[orac["t"] > 15.0].max() < 0.05


@pytest.mark.parametrize("dist_model", ["sinusoid", "piecewise"])
def test_rollout_is_repeated_step(dist_model):
    """oracle_rollout and repeated oracle_step give the same samples (NumPy noise,
    per-vehicle gains, fd velocities, backward family); for ``piecewise`` the rollout
    precomputes the pieces and the step draws them per sample."""
    rng = np.random.default_rng(3)
    N = 5
    X0 = _starts(rng, N)
    run = RunSettings(duration=1.6, velocity="fd", family=-1.0)
    nu = rng.uniform(-0.01, 0.01, (run.n_samples(), N, 6))
    if dist_model == "sinusoid":
        dist = OracleDisturbance(
            "sinusoid",
            level=rng.uniform(0, 0.1, (N, 3)),
            freq=rng.uniform(0.05, 0.5, (N, 3)),
            phase=rng.uniform(0, 2 * np.pi, (N, 3)),
        )
    else:
        dist = random_disturbance(rng, N, rng.uniform(0, 0.5, (N, 3)), "piecewise", hold=0.52)
    gains = random_gains(rng, N)
    ref = Lissajous()
    roll = oracle_rollout(X0, nu, reference=ref, run=run, gains=gains, disturbance=dist)
    st = oracle_initial_state(X0)
    for k in range(run.n_samples()):
        st, rec = oracle_step(st, k, reference=ref, run=run, gains=gains, noise=nu[k], disturbance=dist)
        for name in ("Fs", "Fp", "sign_u1", "sign_u2"):
            np.testing.assert_array_equal(rec[name], roll[name][:, k], err_msg=name)
        for name in ("X", "theta_d", "theta_r", "s_theta"):  # reference on one t vs on all t at once
            np.testing.assert_allclose(rec[name], roll[name][:, k], rtol=0, atol=1e-13, err_msg=name)
    np.testing.assert_allclose(st.X, roll["X_final"], rtol=0, atol=1e-13)
    np.testing.assert_array_equal(st.held2, roll["held2"])


# ---------------------------------------------------------------- reference derivatives


@jax.jit
def _jax_flat(t, ref, vehicle, family):
    return jax.vmap(lambda tt: flat_reference(ref, tt, vehicle, family))(t)


@jax.jit
def _jax_derivatives(t, ref):
    return jax.vmap(lambda tt: derivatives(ref, tt))(t)


@pytest.mark.parametrize("kind", ["circle", "lissajous"])
def test_closed_form_derivatives_match_autodiff(kind):
    """p .. p'''' in closed form vs nested jax.jvp to 1e-10 on 0..300 s, and the
    flat map (8)-(9) built on them vs reference.flat_reference."""
    rng = np.random.default_rng(11 if kind == "circle" else 12)
    closed = circle_derivatives if kind == "circle" else lissajous_derivatives
    t = np.linspace(0.0, 300.0, 1201)
    vehicle = VehicleParams()
    for _ in range(4):
        ref = random_reference(rng, kind)
        auto = _jax_derivatives(jnp.asarray(t), ref)
        mine = closed(ref, t)
        for order, (a, b) in enumerate(zip(mine, auto, strict=True)):
            assert a.shape == (t.size, 2)
            np.testing.assert_allclose(a, np.asarray(b), rtol=0, atol=1e-10, err_msg=f"order {order}")
        for family in (1.0, -1.0):
            jfr = _jax_flat(jnp.asarray(t), ref, vehicle, family)
            ofr = np_flat_reference(mine, vehicle.beta, vehicle.gamma, family)
            for name in ("u1r", "theta_r", "dtheta_r", "ddtheta_r", "u2r"):
                np.testing.assert_allclose(ofr[name], np.asarray(getattr(jfr, name)), rtol=0, atol=1e-10, err_msg=name)


def test_oracle_defaults_are_the_package_defaults():
    """The oracle reads parameter objects by field name and falls back on its own copy
    of the MODEL.md §7 defaults: they must be the dataclasses' defaults."""
    for obj, defaults in (
        (VehicleParams(), VEHICLE_DEFAULTS),
        (Gains(), GAINS_DEFAULTS),
        (RunSettings(), RUN_DEFAULTS),
    ):
        assert {name: getattr(obj, name) for name in defaults} == dict(defaults), type(obj).__name__


def test_oracle_noise_is_the_draw_of_the_jax_step():
    """noise_at / noise_sequence draw with jax.random directly: bit for bit draw_noise."""
    keys = jax.random.split(jax.random.key(7), 5)
    amp = np.linspace(0.01, 0.06, 6)
    seq = noise_sequence(keys, amp, 4)
    for k in range(4):
        want = np.stack([np.asarray(draw_noise(jax.random.fold_in(key, k), amp, jnp.float64)) for key in keys])
        np.testing.assert_array_equal(seq[k], want)
        np.testing.assert_array_equal(noise_at(keys, amp, k), want)


def test_oracle_takes_none_for_the_defaults():
    X0 = np.array([[2.1, 0.1, 1.4, 0.0, 0.0, 0.0]])
    ref = Circle(2.0, 0.5)
    a = oracle_rollout(X0, reference=ref, n_samples=50)
    b = oracle_rollout(X0, reference=ref, n_samples=50, vehicle=VehicleParams(), gains=Gains(), run=RunSettings())
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
