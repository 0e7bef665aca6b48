"""The vehicle (core.plant): Table 2, the ODE (1)-(6) and the order of RK4."""

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax.core import VehicleParams, dynamics, integrate, normalised_inputs, rk4_step, table2

VEH = VehicleParams()


@pytest.mark.parametrize(
    "s1,s2,Fs,Fp",
    [(1, 1, "F_fwd", 0), (1, -1, 0, "F_fwd"), (-1, 1, 0, "-F_rev"), (-1, -1, "-F_rev", 0)],
)
def test_table2_each_sign_pair(s1, s2, Fs, Fp):
    veh = VehicleParams(F_fwd=0.5, F_rev=0.3)  # asymmetric thrust
    val = {0: 0.0, "F_fwd": 0.5, "-F_rev": -0.3}
    fs, fp = table2(jnp.asarray(float(s1)), jnp.asarray(float(s2)), veh)
    assert float(fs) == val[Fs] and float(fp) == val[Fp]
    u1, u2 = normalised_inputs(fs, fp, veh)
    F = 0.5 if s1 > 0 else 0.3
    assert float(u1) == pytest.approx(s1 * F / veh.m, rel=1e-12)
    assert float(u2) == pytest.approx(s2 * F * veh.l / veh.J, rel=1e-12)


def test_dynamics_free_decay_is_exponential():
    # u = 0, delta = 0: v(t) = v0 exp(-beta t), omega(t) = omega0 exp(-gamma t)
    X0 = jnp.asarray([0.0, 0.0, 0.3, 0.4, -0.2, 1.0])
    X = integrate(X0, 0.0, 0.0, lambda t: jnp.zeros(3), VEH, 0.0, 2.0, 200)
    np.testing.assert_allclose(X[3:5], np.asarray(X0[3:5]) * np.exp(-VEH.beta * 2.0), rtol=1e-10)
    assert float(X[5]) == pytest.approx(np.exp(-VEH.gamma * 2.0), rel=1e-10)
    # x(t) = vx0 (1 - exp(-beta t)) / beta
    assert float(X[0]) == pytest.approx(0.4 * (1 - np.exp(-VEH.beta * 2.0)) / VEH.beta, rel=1e-10)
    assert float(X[2]) == pytest.approx(0.3 + (1 - np.exp(-VEH.gamma * 2.0)) / VEH.gamma, rel=1e-10)


@partial(jax.jit, static_argnames="n")
def _rk4_steps(X0, u1, u2, delta, T, n):
    """``n`` RK4 steps of ``T/n`` of (1)-(6) with constant inputs (one compiled loop)."""
    f = lambda t, x: dynamics(x, u1, u2, delta, VEH)  # noqa: E731
    h = T / n
    return jax.lax.fori_loop(0, n, lambda i, x: rk4_step(f, i * h, x, h), X0)


def test_integrate_is_substeps_rk4_steps():
    # the production integrator (reorganised for speed) is the plain RK4 of (1)-(6)
    X0 = jnp.asarray([0.1, -0.2, 0.5, 0.3, 0.1, 2.0])
    delta = jnp.asarray([0.02, -0.03, 0.1])
    got = integrate(X0, 0.5, -3.0, lambda t: delta, VEH, 0.0, 0.4, 4)
    np.testing.assert_allclose(got, _rk4_steps(X0, 0.5, -3.0, delta, 0.4, 4), rtol=1e-13, atol=1e-15)


def test_rk4_local_error_is_fifth_order():
    X0 = jnp.asarray([0.1, -0.2, 0.5, 0.3, 0.1, 2.0])
    u1, u2 = 0.5, -3.0
    delta = jnp.asarray([0.02, -0.03, 0.1])
    err = []
    for h in (0.2, 0.1, 0.05):
        exact = _rk4_steps(X0, u1, u2, delta, h, 2000)  # step 1e-4 or less: error ~1e-16 h
        one = integrate(X0, u1, u2, lambda t: delta, VEH, 0.0, h, 1)
        err.append(float(jnp.linalg.norm(one - exact)))
    ratios = [err[0] / err[1], err[1] / err[2]]
    assert all(25.0 < r < 40.0 for r in ratios), ratios  # 2^5 = 32


def test_rk4_global_error_is_fourth_order():
    X0 = jnp.asarray([0.0, 0.0, 0.0, 0.2, 0.0, 1.5])
    delta = jnp.zeros(3)
    ref = _rk4_steps(X0, 0.5, 2.0, delta, 4.0, 4000)
    e = [float(jnp.linalg.norm(_rk4_steps(X0, 0.5, 2.0, delta, 4.0, n) - ref)) for n in (20, 40, 80)]
    ratios = [e[0] / e[1], e[1] / e[2]]
    assert all(13.0 < r < 19.0 for r in ratios), (e, ratios)  # 2^4 = 16
