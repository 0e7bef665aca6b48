"""The reduced cell's one-period maps and command sets: the RK4 map is the project's ``step`` written
in rotating sliding coordinates (to 1e-12 on random states, phases, noises, memories and
disturbances), both maps' interval enclosures hold every point image on 10^4 random boxes (the
exact flow's against a fine integration under a disturbance that changes within the period), and
the command set holds the law's command for 10^6 sampled noises."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax.analyses.certify.closed_loop import hysteresis
from hovercraft_jax.analyses.certify.commands import command_set, law_signals
from hovercraft_jax.analyses.certify.interval import FloatInterval
from hovercraft_jax.analyses.certify.reduced import COMMANDS, disturbance_box, exact_flow, reduced_cell, rk4_map
from hovercraft_jax.core.controller import hysteresis_sign
from hovercraft_jax.core.disturbances import Disturbance
from hovercraft_jax.core.reference import flat_reference
from hovercraft_jax.core.simulate import Scenario, SimState, step
from hovercraft_jax.study import load_study
from hovercraft_jax.study.build import build_cell


@pytest.fixture(scope="module")
def cell():
    st = load_study("studies/certify.toml")
    return build_cell(st.cells()[0], st.settings)


def _rot(a, x, y):
    """R(-a) (x, y)."""
    c, s = np.cos(a), np.sin(a)
    return c * x + s * y, c * y - s * x


def _to_z(cell, X, t):
    """Reduced coordinates of inertial states X (n, 6) at times t (n,)."""
    ref = jax.vmap(lambda tt: flat_reference(cell.reference, tt, cell.vehicle))(jnp.asarray(t))
    p, dp, th_r = np.asarray(ref.p), np.asarray(ref.dp), np.asarray(ref.theta_r)
    beta = float(cell.vehicle.beta)
    s = X[:, 3:5] - dp + beta * (X[:, 0:2] - p)  # (13)
    sx, sy = _rot(th_r, s[:, 0], s[:, 1])
    psi = np.mod(X[:, 2] - th_r + np.pi, 2 * np.pi) - np.pi
    return np.stack([sx, sy, psi, X[:, 5]], axis=1), th_r


def _random_case(cell, rng, n):
    """n inertial states near the circle, sample indices, unit noises, held signs and disturbances."""
    k = rng.integers(0, 2000, n)
    t = k * float(cell.run.Ts)
    ref = jax.vmap(lambda tt: flat_reference(cell.reference, tt, cell.vehicle))(jnp.asarray(t))
    X = np.concatenate(
        [
            np.asarray(ref.p) + rng.uniform(-0.4, 0.4, (n, 2)),
            (np.asarray(ref.theta_r) + rng.uniform(-0.6, 0.6, n))[:, None],
            np.asarray(ref.dp) + rng.uniform(-0.4, 0.4, (n, 2)),
            rng.uniform(-1.0, 1.5, (n, 1)),
        ],
        axis=1,
    )
    noise = rng.uniform(-1, 1, (n, 6))
    held = rng.choice([-1.0, 1.0], (n, 2))
    delta = rng.uniform(-1, 1, (n, 3)) * np.asarray(cell.draws.dist_level)
    return k, t, X, noise, held, delta


def _project_step(cell, k, X, noise, held, delta):
    n = len(k)
    dist = Disturbance(
        level=jnp.zeros((n, 3)),
        value=jnp.zeros((n, 3)),
        freq=jnp.zeros((n, 3)),
        phase=jnp.zeros((n, 3)),
        key=jnp.zeros((n, 2), jnp.uint32),
        hold=jnp.full(n, 2.0),
        model="held",
        samples=jnp.repeat(jnp.asarray(delta)[:, None, :], 1, 1),
    )

    def one(k_, X_, u_, h_, d_):
        sc = Scenario(
            vehicle=cell.vehicle,
            model=cell.vehicle,
            gains=cell.gains,
            reference=cell.reference,
            run=cell.run,
            noise=jnp.asarray(cell.draws.noise),
            disturbance=d_,
            actuator=None,
        )
        state = SimState(
            X=X_, memory=h_, prev_pose=X_[:3], pending=jnp.zeros(2), force=jnp.zeros(2), signs=jnp.zeros(2)
        )
        # the held model reads row k of its samples: one row, clipped to it
        new, rec = step(jax.random.key(0), state, k_, sc, u_)
        return new.X, jnp.stack([rec.sign_u1, rec.sign_u2]), new.memory

    return jax.jit(jax.vmap(one))(jnp.asarray(k), jnp.asarray(X), jnp.asarray(noise), jnp.asarray(held), dist)


def test_the_rk4_map_is_the_projects_step_in_rotating_sliding_coordinates(cell):
    rc = reduced_cell(cell)
    rng = np.random.default_rng(7)
    k, t, X, noise, held, delta = _random_case(cell, rng, 400)
    X1, signs, memory = (np.asarray(a) for a in _project_step(cell, k, X, noise, held, delta))
    z0, th_r = _to_z(cell, X, t)
    z1, _ = _to_z(cell, X1, t + rc.Ts)
    # the law in reduced coordinates, on the measured state, picks the step's command
    meas, _ = _to_z(cell, X + noise * np.asarray(cell.draws.noise), t)
    s1, st = law_signals(rc, tuple(meas.T))
    sig = np.stack([hysteresis_sign(s1, rc.eps, held[:, 0]), hysteresis_sign(st, rc.eps_theta, held[:, 1])], 1)
    np.testing.assert_array_equal(-sig, signs)
    # the point simulations' NumPy hysteresis is the law's
    ours = np.stack([hysteresis(s1, rc.eps, held[:, 0]), hysteresis(st, rc.eps_theta, held[:, 1])], 1)
    np.testing.assert_array_equal(ours, sig)
    for h in (-1.0, 0.0, 1.0):  # and on the band's edges, whatever is held
        edge = np.array([-0.06, -0.05, -1e-17, 0.0, 0.05, 0.06])
        np.testing.assert_array_equal(hysteresis(edge, 0.05, np.full(6, h)), hysteresis_sign(edge, 0.05, np.full(6, h)))
    np.testing.assert_array_equal(sig, np.reshape(memory, (2, -1)).T)
    cmd = np.array([COMMANDS.index((int(a), int(b))) for a, b in signs])
    dx, dy = _rot(th_r, delta[:, 0], delta[:, 1])
    got = np.empty_like(z1)
    for c in range(4):
        m = cmd == c
        out = rk4_map(rc, tuple(z0[m].T), c, (dx[m], dy[m], delta[m, 2]))
        got[m] = np.stack(out, 1)
    got[:, 2] = np.mod(got[:, 2] + np.pi, 2 * np.pi) - np.pi
    assert np.all(np.bincount(cmd, minlength=4) > 20)  # every command taken
    assert np.max(np.abs(got - z1)) < 1e-12, np.max(np.abs(got - z1), axis=0)


def _boxes(rng, n):
    centre = np.stack(
        [rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-0.6, 0.6, n), rng.uniform(-1, 1.5, n)]
    )
    width = np.exp(rng.uniform(np.log(1e-6), np.log(0.05), (4, n)))
    return tuple(FloatInterval(c - w / 2, c + w / 2) for c, w in zip(centre, width, strict=True))


def _inside(box, pts):
    return np.all([b.contains(p) for b, p in zip(box, pts, strict=True)], axis=0)


def _fine_flow(rc, z, command, d_of_stage, substeps):
    """A fine RK4 integration of the reduced system (the exact flow to ~1e-15 on these scales)."""
    fine = type(rc)(**{**rc.__dict__, "substeps": substeps})
    return rk4_map(fine, z, command, d_of_stage)


def test_both_enclosures_hold_every_point_image_on_ten_thousand_boxes(cell):
    rc = reduced_cell(cell)
    rng = np.random.default_rng(11)
    n = 10_000
    box = _boxes(rng, n)
    pts = tuple(b.lo + rng.random(n) * (b.hi - b.lo) for b in box)
    dbox = disturbance_box(rc)
    r = dbox[0].hi
    misses = {}
    for c in range(4):
        # RK4: an independent disturbance at each of the 16 stages, in the rotated box
        ang = rng.uniform(0, 2 * np.pi, n)
        stages = []
        for _ in range(4 * rc.substeps):
            a, b = rng.uniform(-1, 1, (2, n)) * np.asarray(cell.draws.dist_level)[:2, None]
            stages.append((*_rot(ang, a, b), rng.uniform(-1, 1, n) * dbox[2].hi))
        img = rk4_map(rc, box, c, [(FloatInterval(-r, r), FloatInterval(-r, r), dbox[2])] * (4 * rc.substeps))
        misses["rk4", c] = int(np.sum(~_inside(img, rk4_map(rc, pts, c, stages))))
        # the exact flow: a disturbance changing 32 times within the period, integrated finely
        fine_stages = []
        for _ in range(32):
            a, b = rng.uniform(-1, 1, (2, n)) * np.asarray(cell.draws.dist_level)[:2, None]
            piece = (*_rot(ang, a, b), rng.choice([-1.0, 1.0], n) * dbox[2].hi)
            fine_stages += [piece] * 4
        end = _fine_flow(rc, pts, c, fine_stages, 32)
        img = exact_flow(rc, box, c, FloatInterval(rc.Ts, rc.Ts))
        misses["exact", c] = int(np.sum(~_inside(img, end)))
        half = type(rc)(**{**rc.__dict__, "Ts": rc.Ts / 2, "substeps": 16})  # half the period
        mid = rk4_map(half, pts, c, fine_stages[:64])
        within = exact_flow(rc, box, c, FloatInterval(0.0, rc.Ts))
        misses["within", c] = int(np.sum(~_inside(within, mid)))
    assert all(v == 0 for v in misses.values()), misses
    # tight: from a point, the exact flow's planar width is the disturbance's reach 2 r Ts (the
    # disk's radius over the period) plus a second-order remainder
    point = tuple(FloatInterval.point(p[:100]) for p in pts)
    img = exact_flow(rc, point, 0, FloatInterval(rc.Ts, rc.Ts))
    reach = 2 * r * rc.Ts
    assert np.all(img[0].width >= reach) and np.all(img[0].width < 1.02 * reach)


def test_the_command_set_holds_the_laws_command_for_a_million_noises(cell):
    rc = reduced_cell(cell)
    rng = np.random.default_rng(3)
    n_box, per = 1000, 1000
    box = _boxes(rng, n_box)
    allowed = command_set(rc, box)  # (4, n_box)
    lvl = np.asarray(rc.noise)
    u = rng.uniform(-1, 1, (per, n_box, 6))
    pts = np.stack([b.lo + rng.random((per, n_box)) * (b.hi - b.lo) for b in box], -1)
    ang = rng.uniform(0, 2 * np.pi, (per, n_box))
    # the measurement in rotating coordinates: s-hat - s = nu_v + beta nu_p, rotated by -theta_r
    ex, ey = _rot(
        ang, lvl[3] * u[..., 3] + rc.beta * lvl[0] * u[..., 0], lvl[4] * u[..., 4] + rc.beta * lvl[1] * u[..., 1]
    )
    meas = (pts[..., 0] + ex, pts[..., 1] + ey, pts[..., 2] + lvl[2] * u[..., 2], pts[..., 3] + lvl[5] * u[..., 5])
    s1, st = law_signals(rc, meas)
    held = rng.choice([-1.0, 1.0], (2, per, n_box))
    su1 = -np.asarray(hysteresis_sign(s1, rc.eps, held[0]))
    su2 = -np.asarray(hysteresis_sign(st, rc.eps_theta, held[1]))
    cmd = np.select([(su1 > 0) & (su2 > 0), (su1 > 0) & (su2 < 0), (su1 < 0) & (su2 > 0)], [0, 1, 2], 3)
    covered = np.take_along_axis(allowed.T[None], cmd[..., None], -1)[..., 0]
    assert covered.all(), int((~covered).sum())
    # not vacuous: far from both switching surfaces a box allows one command
    assert 0.1 < np.mean(allowed.sum(0) == 1) < 0.9
