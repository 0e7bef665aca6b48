import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax import Circle, Lissajous, VehicleParams, d_feasibility_margin, feasibility_margin

VEH = VehicleParams()


def circle_d_margin(R, v, veh=VEH):
    """Closed form: u1r = v sqrt(w^2 + beta^2), u2r = gamma w (MODEL.md §2)."""
    w = v / R
    u1r, u2r = v * np.hypot(w, veh.beta), veh.gamma * w
    U1, U2 = veh.F_fwd / veh.m, min(veh.F_fwd, veh.F_rev) * veh.l / veh.J
    return min(1 - u1r / U1, 1 + u1r / (veh.F_rev / veh.m), 1 - u2r / U2)


@pytest.mark.parametrize("R,v", [(0.8, 0.5), (0.5, 0.5), (2.0, 0.5), (1.0, 0.3), (3.0, 0.45)])
def test_circle_d_margin_matches_closed_form(R, v):
    assert float(d_feasibility_margin(Circle(R, v), VEH, horizon=20.0)) == pytest.approx(
        circle_d_margin(R, v), abs=1e-9
    )


def test_d_feasibility_edge_at_default():
    m08 = float(d_feasibility_margin(Circle(0.8, 0.5), VEH))
    assert 0.0 < m08 < 0.05  # "only a few percent"
    assert float(d_feasibility_margin(Circle(0.5, 0.5), VEH)) < 0.0


def test_margins_vectorise_over_radius_and_speed():
    R = jnp.asarray([0.6, 0.8, 1.0, 2.0])
    v = jnp.asarray([0.5, 0.5, 0.4, 0.6])
    dm = jax.vmap(lambda r, s: d_feasibility_margin(Circle(r, s), VEH, horizon=10.0, n_points=11))(R, v)
    np.testing.assert_allclose(dm, [circle_d_margin(float(r), float(s)) for r, s in zip(R, v, strict=True)], atol=1e-9)


def test_circle_feasibility_margin_closed_form():
    R, v = 1.0, 0.5
    w = v / R
    u1r, u2r = v * np.hypot(w, VEH.beta), VEH.gamma * w
    Fs = (VEH.m * u1r + VEH.J * u2r / VEH.l) / 2
    Fp = (VEH.m * u1r - VEH.J * u2r / VEH.l) / 2
    expected = min(1 - Fs / VEH.F_fwd, 1 - Fp / VEH.F_fwd)
    assert float(feasibility_margin(Circle(R, v), VEH)) == pytest.approx(expected, abs=1e-9)


def test_figure_eight_is_feasible_but_not_d_feasible():
    # MODEL.md §2, Sec. 7.1.3: feasible (fan forces within 61 % of F), u1r in [0.52, 1.20] U1
    ref = Lissajous()
    horizon = 8 * np.pi  # one period of the slowest component
    fm = float(feasibility_margin(ref, VEH, horizon=horizon, n_points=2001))
    dm = float(d_feasibility_margin(ref, VEH, horizon=horizon, n_points=2001))
    assert fm == pytest.approx(1 - 0.61, abs=0.01)
    assert dm == pytest.approx(1 - 1.20, abs=0.01)


def test_d_feasible_implies_feasible_on_a_grid():
    for R in np.linspace(0.3, 4.0, 12):
        for v in (0.2, 0.5, 0.8):
            if float(d_feasibility_margin(Circle(R, v), VEH, n_points=5)) > 0:
                assert float(feasibility_margin(Circle(R, v), VEH, n_points=5)) > 0
