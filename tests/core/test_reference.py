import dataclasses
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import quad

from hovercraft_jax import Circle, Lissajous, VehicleParams, derivatives, flat_reference, wrap
from hovercraft_jax.core.reference import (
    lissajous_at_mean_speed,
    lissajous_harmonics,
    lissajous_mean_speed,
    lissajous_period,
    path_speeds,
    period,
)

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


# ----------------------------------------------------------------------------- splines, functions

from scipy.interpolate import PPoly, make_interp_spline  # noqa: E402

from hovercraft_jax import RunSettings, Spline, single_run  # noqa: E402
from hovercraft_jax.core.reference import FunctionReference, StackedReference, as_trajectory  # noqa: E402


def _ring_spline():
    """A periodic quintic through 7 points of a wobbly ring (scipy), as PPoly and as a Spline."""
    u = np.linspace(0.0, 2 * np.pi, 8)
    pts = np.stack([(2 + 0.3 * np.sin(3 * u)) * np.cos(u), (1.5 + 0.2 * np.cos(2 * u)) * np.sin(u)], axis=-1)
    pts[-1] = pts[0]
    bs = make_interp_spline(u, pts, k=5, bc_type="periodic")
    breaks = u
    coefs = np.stack([bs(breaks[:-1], nu=5 - j) / math.factorial(5 - j) for j in range(6)], axis=1)
    return PPoly(np.moveaxis(coefs, 1, 0), breaks), Spline(breaks=breaks, coefs=coefs, closed=True)


def test_spline_evaluates_like_scipy_ppoly_and_wraps_when_closed():
    pp, sp = _ring_spline()
    s = np.linspace(0.0, 2 * np.pi, 301)
    got = np.asarray(jax.jit(jax.vmap(sp))(jnp.asarray(s)))
    np.testing.assert_allclose(got, pp(s), rtol=0, atol=1e-13)
    # derivatives by nested jvp = the PPoly's derivative polynomials
    d = jax.jit(jax.vmap(lambda t: jnp.stack(derivatives(sp, t, 4))))(jnp.asarray(s[:-1]))
    for order in range(1, 5):
        np.testing.assert_allclose(np.asarray(d[:, order]), pp.derivative(order)(s[:-1]), rtol=1e-10, atol=1e-10)
    # closed: one period later is the same point; rate and offset rescale and shift time
    np.testing.assert_allclose(np.asarray(jax.jit(jax.vmap(sp))(jnp.asarray(s + 2 * np.pi))), got, atol=1e-12)
    fast = Spline(breaks=sp.breaks, coefs=sp.coefs, rate=0.5, offset=1.0, closed=True)
    np.testing.assert_allclose(np.asarray(fast(jnp.asarray(3.0))), pp(2.5), atol=1e-13)


def test_a_quintic_spline_is_c4_across_its_breaks_and_the_closed_seam():
    pp, sp = _ring_spline()
    b, c = np.asarray(sp.breaks), np.asarray(sp.coefs)

    d5 = jax.jit(lambda ref, t: jnp.stack(derivatives(ref, t, 5)))

    def piece(i, at):  # piece i alone (extrapolated), its derivatives 0..5 at `at`
        return np.asarray(d5(Spline(breaks=b[i : i + 2], coefs=c[i : i + 1]), jnp.asarray(at)))

    n = len(b) - 1
    for i in range(n):  # the seam is the break between piece n-1 (at b[n]) and piece 0 (at b[0])
        left = piece(i - 1, b[i]) if i else piece(n - 1, b[n])
        right = piece(i, b[i])
        scale = np.abs(right[:5]).max(axis=1, keepdims=True) + 1.0
        np.testing.assert_allclose(left[:5] / scale, right[:5] / scale, atol=1e-9)
        assert np.abs(left[5] - right[5]).max() > 1e-6  # only C4: the 5th derivative jumps
    # the closed pytree's jvp derivatives agree on both sides of the seam (t -> 0- via wrap)
    before = np.asarray(d5(sp, jnp.asarray(2 * np.pi - 1e-7)))[:5]
    after = np.asarray(d5(sp, jnp.asarray(1e-7)))[:5]
    np.testing.assert_allclose(before, after, atol=1e-4)


def _circle_fn(t):
    a = 0.5 / 2.0 * t + 0.0
    return jnp.stack([0.0 + 2.0 * jnp.cos(a), 0.0 + 2.0 * jnp.sin(a)])


def _circle_tuple(t):
    a = 0.5 / 2.0 * t + 0.0
    return 0.0 + 2.0 * jnp.cos(a), 0.0 + 2.0 * jnp.sin(a)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class _TupleCircle:
    """A user's pytree whose call returns a tuple (its radius stays a traced leaf)."""

    radius: Any

    def __call__(self, t):
        a = 0.5 / self.radius * t + 0.0
        return 0.0 + self.radius * jnp.cos(a), 0.0 + self.radius * jnp.sin(a)


def test_plain_functions_and_tuple_returns_are_trajectories():
    ref = Circle(radius=2.0, speed=0.5)
    t = jnp.asarray(3.7)
    want = flat_reference(ref, t, VEH)
    assert isinstance(as_trajectory(_TupleCircle(2.0)), StackedReference)
    assert isinstance(as_trajectory(_circle_tuple), FunctionReference)
    assert as_trajectory(ref) is ref
    for fn in (_circle_fn, _circle_tuple, lambda tt: list(_circle_tuple(tt)), _TupleCircle(2.0)):
        got = flat_reference(fn, t, VEH)
        for name in ("p", "dp", "u1r", "theta_r", "u2r"):
            np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=0, atol=1e-14)
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        as_trajectory(lambda tt: jnp.stack([tt, tt, tt]))
    with pytest.raises(TypeError, match="callable"):
        as_trajectory(3.0)


@pytest.mark.slow
def test_single_run_of_a_plain_function_circle_is_bit_identical_to_circle():
    run = RunSettings(duration=1.0)
    X0 = [2.1, 0.0, 1.6, 0.0, 0.5, 0.0]
    want = single_run(reference=Circle(radius=2.0, speed=0.5), X0=X0, run=run, noise=0.01, seed=3)
    got = single_run(reference=_circle_tuple, X0=X0, run=run, noise=0.01, seed=3)
    assert set(got) == set(want)
    for k in want:
        assert np.array_equal(got[k], want[k]), k


# ----------------------------------------------------------------------------- mean speed


def _lissajous_mean_by_quad(ref: Lissajous, period: float) -> float:
    """(1/T) int_0^T ||p'(t)|| dt of the closed-form derivative, by adaptive quadrature (SciPy):
    a computation independent of the one under test."""

    def speed(t: float) -> float:
        return math.hypot(
            ref.ax * ref.wx * math.cos(ref.wx * t + ref.px), ref.ay * ref.wy * math.cos(ref.wy * t + ref.py)
        )

    return quad(speed, 0.0, period, limit=500, epsabs=1e-13, epsrel=1e-13)[0] / period


def test_a_lissajous_circle_has_mean_speed_a_w():
    # ax = ay = a, wx = wy = w, a quarter period apart: the circle of radius a at angular rate w
    for a, w in [(2.0, 0.25), (0.7, 1.3)]:
        ref = Lissajous(ax=a, ay=a, wx=w, wy=w, px=math.pi / 2, py=0.0)
        assert lissajous_harmonics(ref) == (1, 1)
        assert lissajous_period(ref) == pytest.approx(2 * math.pi / w, rel=1e-15)
        assert lissajous_mean_speed(ref) == pytest.approx(a * w, rel=1e-13)


@pytest.mark.parametrize(
    ("ref", "pq"),
    [
        (Lissajous(), (1, 2)),  # the figure-eight of MODEL.md
        (Lissajous(ax=1.5, ay=0.8, wx=0.3, wy=0.7, px=0.4, py=-1.1), (3, 7)),
        (Lissajous(ax=1.0, ay=2.0, wx=0.6, wy=0.4, px=0.0, py=0.5), (3, 2)),
    ],
)
def test_a_rescaled_lissajous_runs_at_the_asked_mean_speed_on_the_same_curve(ref, pq):
    assert lissajous_harmonics(ref) == pq
    T = 2 * math.pi * pq[0] / ref.wx  # p x-oscillations per period
    assert lissajous_mean_speed(ref) == pytest.approx(_lissajous_mean_by_quad(ref, T), rel=1e-10)
    for speed in (0.2, 0.55):
        fast = lissajous_at_mean_speed(ref, speed)
        assert fast.wx / fast.wy == pytest.approx(ref.wx / ref.wy, rel=1e-15)  # the shape
        c = fast.wx / ref.wx
        assert _lissajous_mean_by_quad(fast, T / c) == pytest.approx(speed, rel=1e-9)
        t = jnp.linspace(0.0, T / c, 7)
        np.testing.assert_allclose(jax.vmap(fast)(t), jax.vmap(ref)(c * t), rtol=0, atol=1e-12)  # p(c t)
        assert (fast.ax, fast.ay, fast.px, fast.py, fast.cx, fast.cy) == (
            ref.ax,
            ref.ay,
            ref.px,
            ref.py,
            ref.cx,
            ref.cy,
        )


def test_a_lissajous_whose_rates_are_no_small_ratio_has_no_period_and_no_mean_speed():
    ref = Lissajous(wx=0.25, wy=0.25 * math.sqrt(2))
    assert lissajous_harmonics(ref) is None and lissajous_period(ref) is None and period(ref) is None
    with pytest.raises(ValueError, match="ratio p : q of integers"):
        lissajous_mean_speed(ref)


def test_path_speeds_of_a_circle_and_of_an_open_function():
    got = path_speeds(Circle(radius=2.0, speed=0.5), horizon=1.0)
    assert got.periodic and got.span == pytest.approx(2 * math.pi * 2.0 / 0.5, rel=1e-15)  # one lap, not 1 s
    assert got.mean == pytest.approx(0.5, rel=1e-12) and got.peak == pytest.approx(0.5, rel=1e-12)
    # x = 0.3 t + sin(t), y = 0: speed |0.3 + cos t|, over [0, 2 pi] mean (1/2pi) int |0.3 + cos t| dt
    line = path_speeds(lambda t: jnp.stack([0.3 * t + jnp.sin(t), 0.0 * t]), horizon=2 * math.pi)
    t0 = math.acos(-0.3)  # where 0.3 + cos t changes sign
    want = (0.3 * (2 * t0 - 2 * math.pi + 2 * t0) + 4 * math.sin(t0)) / (2 * math.pi)
    assert not line.periodic and line.span == 2 * math.pi
    assert line.mean == pytest.approx(want, rel=1e-5) and line.peak == pytest.approx(1.3, rel=1e-12)
