import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax import Circle, Lissajous, VehicleParams, derivatives, flat_reference, wrap

VEH = VehicleParams()


@pytest.mark.parametrize("R,v,phase", [(2.0, 0.5, 0.0), (0.8, 0.5, 1.0), (4.0, 1.3, -2.0)])
def test_circle_flat_map_matches_closed_form(R, v, phase):
    ref = Circle(radius=R, speed=v, phase=phase)
    w, beta, gamma = v / R, VEH.beta, VEH.gamma
    for t in np.linspace(0.0, 30.0, 7):
        fr = flat_reference(ref, jnp.asarray(t), VEH)
        a = w * t + phase
        # f_r = p'' + beta p' = v sqrt(w^2 + beta^2) (cos(a + phi), sin(a + phi)), phi = atan2(beta, -w)
        assert float(fr.u1r) == pytest.approx(v * np.hypot(w, beta), abs=1e-9)
        assert float(wrap(fr.theta_r - (a + np.arctan2(beta, -w)))) == pytest.approx(0.0, abs=1e-9)
        assert float(fr.dtheta_r) == pytest.approx(w, abs=1e-9)
        assert float(fr.ddtheta_r) == pytest.approx(0.0, abs=1e-9)
        assert float(fr.u2r) == pytest.approx(gamma * w, abs=1e-9)
        np.testing.assert_allclose(fr.p, [R * np.cos(a), R * np.sin(a)], atol=1e-12)
        np.testing.assert_allclose(fr.dp, [-v * np.sin(a), v * np.cos(a)], atol=1e-12)


def test_backward_family_flips_u1r_and_turns_theta_by_pi():
    ref = Circle(2.0, 0.5)
    fwd = flat_reference(ref, jnp.asarray(3.0), VEH, 1.0)
    bwd = flat_reference(ref, jnp.asarray(3.0), VEH, -1.0)
    assert float(bwd.u1r) == pytest.approx(-float(fwd.u1r), abs=1e-12)
    assert float(wrap(bwd.theta_r - fwd.theta_r - jnp.pi)) == pytest.approx(0.0, abs=1e-12)
    assert float(bwd.dtheta_r) == pytest.approx(float(fwd.dtheta_r), abs=1e-12)
    assert float(bwd.u2r) == pytest.approx(float(fwd.u2r), abs=1e-12)


def test_lissajous_flat_map_against_finite_differences():
    ref = Lissajous(ax=2.0, ay=1.0, wx=0.25, wy=0.5, px=0.3)
    h = 1e-4
    ts = np.linspace(0.5, 20.0, 9)
    fr = jax.vmap(lambda t: flat_reference(ref, t, VEH))
    mid, lo, hi = fr(jnp.asarray(ts)), fr(jnp.asarray(ts - h)), fr(jnp.asarray(ts + h))
    # derivatives of p by central differences of p itself
    d = [np.asarray(x) for x in jax.vmap(lambda t: jnp.stack(derivatives(ref, t, 4)))(jnp.asarray(ts)).swapaxes(0, 1)]

    def p(t):
        return np.asarray(jax.vmap(ref)(jnp.asarray(t)))

    np.testing.assert_allclose(d[1], (p(ts + h) - p(ts - h)) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(d[2], (p(ts + h) - 2 * p(ts) + p(ts - h)) / h**2, atol=1e-5)
    # theta_r, its derivatives and u1r = ||p'' + beta p'||
    dth_fd = np.asarray(wrap(hi.theta_r - lo.theta_r)) / (2 * h)
    np.testing.assert_allclose(np.asarray(mid.dtheta_r), dth_fd, atol=1e-6)
    ddth_fd = (np.asarray(hi.dtheta_r) - np.asarray(lo.dtheta_r)) / (2 * h)
    np.testing.assert_allclose(np.asarray(mid.ddtheta_r), ddth_fd, atol=1e-6)
    np.testing.assert_allclose(np.asarray(mid.u1r), np.linalg.norm(d[2] + VEH.beta * d[1], axis=1), atol=1e-12)
    np.testing.assert_allclose(np.asarray(mid.u2r), ddth_fd + VEH.gamma * dth_fd, atol=1e-6)


def test_fourth_derivative_of_sine_is_sine():
    ref = Lissajous(ax=1.5, ay=0.5, wx=0.7, wy=1.1)
    t = 2.3
    d4 = np.asarray(derivatives(ref, jnp.asarray(t), 4)[4])
    np.testing.assert_allclose(d4, [1.5 * 0.7**4 * np.sin(0.7 * t), 0.5 * 1.1**4 * np.sin(1.1 * t)], rtol=1e-12)


@pytest.mark.parametrize(
    "angle,expected",
    [
        (0.0, 0.0),
        (np.pi, np.pi),
        (-np.pi, np.pi),
        (3 * np.pi, np.pi),
        (2 * np.pi, 0.0),
        (-0.5, -0.5),
        (7.0, 7.0 - 2 * np.pi),
        (-7.0, -7.0 + 2 * np.pi),
    ],
)
def test_wrap_maps_into_half_open_interval(angle, expected):
    w = float(wrap(jnp.asarray(angle)))
    assert -np.pi < w <= np.pi
    assert w == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("field,value", [("radius", -1.0), ("radius", 0.0), ("speed", 0.0), ("radius", float("nan"))])
def test_circle_rejects_bad_values(field, value):
    with pytest.raises(ValueError, match=f"reference.{field}"):
        Circle(**{field: value})
