import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax import Gains, RunSettings, VehicleParams, dynamics, hysteresis_sign, rk4_step, table2
from hovercraft_jax.core.plant import integrate, normalised_inputs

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


def test_hysteresis_holds_inside_band_and_switches_outside():
    eps = 0.05
    for held in (1.0, -1.0):
        for s in (-0.049, 0.0, 0.03, 0.0499):
            assert float(hysteresis_sign(jnp.asarray(s), eps, jnp.asarray(held))) == held
    for held in (1.0, -1.0, 0.0):
        assert float(hysteresis_sign(jnp.asarray(0.0501), eps, jnp.asarray(held))) == 1.0
        assert float(hysteresis_sign(jnp.asarray(-0.0501), eps, jnp.asarray(held))) == -1.0
    # no decision yet: the plain sign
    assert float(hysteresis_sign(jnp.asarray(-0.01), eps, jnp.asarray(0.0))) == -1.0
    assert float(hysteresis_sign(jnp.asarray(0.01), eps, jnp.asarray(0.0))) == 1.0


def test_dynamics_free_decay_is_exponential():
    # u = 0, delta = 0: v(t) = v0 exp(-beta t), omega(t) = omega0 exp(-gamma t)
    X0 = jnp.asarray([0.0, 0.0, 0.3, 0.4, -0.2, 1.0])
    X = integrate(X0, 0.0, 0.0, lambda t: jnp.zeros(3), VEH, 0.0, 2.0, 200)
    np.testing.assert_allclose(X[3:5], np.asarray(X0[3:5]) * np.exp(-VEH.beta * 2.0), rtol=1e-10)
    assert float(X[5]) == pytest.approx(np.exp(-VEH.gamma * 2.0), rel=1e-10)
    # x(t) = vx0 (1 - exp(-beta t)) / beta
    assert float(X[0]) == pytest.approx(0.4 * (1 - np.exp(-VEH.beta * 2.0)) / VEH.beta, rel=1e-10)
    assert float(X[2]) == pytest.approx(0.3 + (1 - np.exp(-VEH.gamma * 2.0)) / VEH.gamma, rel=1e-10)


def test_rk4_local_error_is_fifth_order():
    X0 = jnp.asarray([0.1, -0.2, 0.5, 0.3, 0.1, 2.0])
    u1, u2 = 0.5, -3.0
    delta = jnp.asarray([0.02, -0.03, 0.1])
    f = lambda t, x: dynamics(x, u1, u2, delta, VEH)
    exact = integrate(X0, u1, u2, lambda t: delta, VEH, 0.0, 0.2, 2000)
    e1 = float(jnp.linalg.norm(rk4_step(f, 0.0, X0, 0.2) - exact))
    exact_half = integrate(X0, u1, u2, lambda t: delta, VEH, 0.0, 0.1, 2000)
    e2 = float(jnp.linalg.norm(rk4_step(f, 0.0, X0, 0.1) - exact_half))
    ratio = e1 / e2
    assert 25.0 < ratio < 40.0, ratio  # 2^5 = 32


def test_rk4_global_error_is_fourth_order():
    X0 = jnp.asarray([0.0, 0.0, 0.0, 0.2, 0.0, 1.5])
    delta = jnp.zeros(3)
    ref = integrate(X0, 0.5, 2.0, lambda t: delta, VEH, 0.0, 4.0, 4000)
    e = [float(jnp.linalg.norm(integrate(X0, 0.5, 2.0, lambda t: delta, VEH, 0.0, 4.0, n) - ref)) for n in (20, 40)]
    assert 13.0 < e[0] / e[1] < 19.0, e  # 2^4 = 16


@pytest.mark.parametrize(
    "cls,field,value",
    [
        (VehicleParams, "m", 0.0),
        (VehicleParams, "J", -1.0),
        (VehicleParams, "m", float("nan")),
        (RunSettings, "Ts", 0.0),
        (Gains, "theta_max", 2.0),
        (Gains, "theta_max", 0.0),
        (Gains, "lam", -1.0),
    ],
)
def test_invalid_parameters_name_the_field(cls, field, value):
    with pytest.raises(ValueError, match=field):
        cls(**{field: value})


def test_substeps_must_be_positive_integer():
    with pytest.raises(ValueError, match="substeps"):
        RunSettings(substeps=0)


def test_changing_a_value_does_not_recompile():
    calls = []

    @jax.jit
    def f(v):
        calls.append(1)
        return v.beta

    f(VehicleParams())
    f(VehicleParams(m=1.2, b_lin=0.3))
    assert len(calls) == 1
