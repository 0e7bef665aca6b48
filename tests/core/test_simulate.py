"""The sanity checks of MODEL.md §7, in float64; the noise as an input (the key's own sequence
gives the key path bit for bit) and the smoothed surrogate loop's limit."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax import Circle, Gains, RunSettings, Scenario, VehicleParams, draw_disturbance, simulate_batch
from hovercraft_jax.core import broadcast_tree
from hovercraft_jax.core.controller import hysteresis_sign, smooth_hysteresis_sign
from hovercraft_jax.core.disturbances import noise_sequence
from hovercraft_jax.core.plant import fan_commands, smooth_fan_commands
from hovercraft_jax.core.simulate import initial_state, single_run, step

from ..helpers import batch_run, position_error


@pytest.fixture(scope="module")
def nominal():
    return single_run(reference=Circle(2.0, 0.5), X0=[0, 0, 0, 0, 0, 0], run=RunSettings(duration=40.0))


def test_noise_free_convergence_within_15_s(nominal):
    e = np.hypot(nominal["x"] - nominal["x_ref"], nominal["y"] - nominal["y_ref"])
    t = nominal["t"]
    assert e[0] == pytest.approx(2.0)
    above = t[e > 0.05]
    assert above.max() < 15.0  # below 0.05 m within 15 s and stays there


def test_orientation_settles_before_position(nominal):
    t = nominal["t"]
    e = np.hypot(nominal["x"] - nominal["x_ref"], nominal["y"] - nominal["y_ref"])
    th_err = np.abs(np.angle(np.exp(1j * (nominal["theta"] - nominal["theta_d"]))))
    t_theta = t[th_err > 0.05].max()
    t_pos = t[e > 0.05].max()
    assert t_theta < 5.0 < t_pos


def test_output_columns_are_consistent(nominal):
    # fan forces are Table 2 values; x_ref follows the circle
    assert set(np.unique(nominal["Fs"])) <= {0.0, 0.4, -0.4}
    assert np.all((nominal["Fs"] == 0) | (nominal["Fp"] == 0))
    np.testing.assert_allclose(np.hypot(nominal["x_ref"], nominal["y_ref"]), 2.0, atol=1e-12)
    np.testing.assert_allclose(np.diff(nominal["t"]), 0.04, atol=1e-12)


@pytest.mark.slow
def test_remark7_large_k_loses_far_starts():
    """k = 4 fails from many starts 2 m from the reference that k = 1 handles."""
    n = 32
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    X0 = np.zeros((n, 6))
    X0[:, 0] = 2 + 2.0 * np.cos(ang)
    X0[:, 1] = 2.0 * np.sin(ang)
    X0[:, 2] = np.roll(ang, 7)
    # and 4 near starts, run in the same batch (noise- and disturbance-free: each vehicle runs alone;
    # one batch shape, so one compilation serves both gains)
    near = np.zeros((4, 6))
    near[:, 0] = [2.1, 1.9, 2.0, 2.0]
    near[:, 1] = [0.0, 0.0, 0.1, -0.1]
    near[:, 2] = np.pi / 2
    run = RunSettings(duration=50.0)
    ult = {}
    for k in (1.0, 4.0):
        e = position_error(batch_run(np.concatenate([X0, near]), reference=Circle(2.0, 0.5), gains=Gains(k=k), run=run))
        ult[k] = e[:, -250:].max(axis=1)  # last 10 s
    assert np.all(ult[1.0][:n] < 0.05)
    assert np.mean(ult[4.0][:n] < 0.05) <= 0.6  # at least 40 % of the starts are lost (measured: 50 %)
    # from near starts k = 4 converges too
    assert np.all(ult[4.0][n:] < 0.05)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"noise": -1.0}, "noise"),
        ({"disturbance": -0.1}, "disturbance"),
        ({"disturbance": [0.1, -0.1, 0.0]}, "disturbance"),
    ],
)
def test_single_run_rejects_negative_amplitudes_naming_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name} = .*allowed is a finite number >= 0"):
        single_run(reference=Circle(2.0, 0.5), X0=[0, 0, 0, 0, 0, 0], run=RunSettings(duration=0.4), **kwargs)


def _noisy_batch(n, duration=0.4):
    """A batch of ``n`` vehicles with noise and constant disturbances, in the current precision."""
    dtype = jnp.result_type(float)
    run = RunSettings(duration=duration, substeps=1)  # one RK4 step per sample: a small program to compile
    keys = jax.random.split(jax.random.key(3), n)
    dist = jax.vmap(lambda k: draw_disturbance(k, 0.05, dtype=dtype))(keys)
    sc = Scenario(
        vehicle=broadcast_tree(VehicleParams(), n),
        model=VehicleParams(),
        gains=broadcast_tree(Gains(), n),
        reference=Circle(2.0, 0.5),
        run=run,
        noise=jnp.full((6,), 0.05, dtype),
        disturbance=dist,
    )
    X0 = np.zeros((n, 6))
    X0[:, 0] = 2.4 + 0.1 * np.arange(n)
    X0[:, 2] = 1.2
    return sc, X0, jax.random.split(jax.random.key(4), n), run.n_samples()


@pytest.mark.parametrize("x64", [True, False])
def test_given_noise_equals_the_key_path_bit_for_bit(x64):
    with jax.enable_x64(x64):
        dtype = jnp.result_type(float)
        sc, X0, keys, N = _noisy_batch(2)
        seq = jax.vmap(lambda k: noise_sequence(k, N, dtype))(keys)
        assert seq.shape == (2, N, 6) and seq.dtype == dtype
        first = jax.tree.map(lambda a: a[:1], sc.disturbance)
        alone = dataclasses.replace(sc, disturbance=first, vehicle=broadcast_tree(VehicleParams(), 1))
        alone = dataclasses.replace(alone, gains=broadcast_tree(Gains(), 1))
        # a batch of several, and a vehicle alone (run as a batch of two: one compilation serves both)
        for s, k, x, u in ((sc, keys, X0, seq), (alone, keys[:1], X0[:1], seq[:1])):
            drawn = simulate_batch(k, x, s)
            given = simulate_batch(k, x, s, noise=u)
            assert drawn.X.dtype == dtype and drawn.X.shape[0] == len(x)
            for a, b in zip(jax.tree.leaves(drawn), jax.tree.leaves(given), strict=True):
                np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        other = simulate_batch(keys, X0, sc, noise=-seq)  # the input is used: another realisation, another run
        assert np.all(np.asarray(other.theta_err) != np.asarray(simulate_batch(keys, X0, sc).theta_err))


def test_given_noise_of_the_wrong_shape_is_refused():
    sc, X0, keys, N = _noisy_batch(2)
    for shape in ((2, N - 1, 6), (2, N, 5), (N, 6)):
        with pytest.raises(ValueError, match=r"noise has shape .*: allowed is \(vehicles, samples, 6\)"):
            simulate_batch(keys, X0, sc, noise=np.zeros(shape))


def test_smoothed_loop_tends_to_the_true_loop_as_its_width_shrinks():
    # far from the reference both signs keep their value over the horizon (no switching
    # chatter), so tanh(s/width) -> sign(s) and the smoothed loop must converge to the true one
    sc = Scenario(
        vehicle=VehicleParams(),
        model=VehicleParams(),
        gains=Gains(),
        reference=Circle(2.0, 0.5),
        run=RunSettings(duration=0.6, substeps=1),
        noise=jnp.zeros((6,)),
        disturbance=draw_disturbance(jax.random.key(0), 0.05),
    )
    state0 = initial_state(jnp.asarray([3.0, 0.5, 0.3, 0.0, 0.0, 0.0]))
    key = jax.random.key(1)

    @jax.jit
    def run(width):
        def body(state, k):
            if width is None:
                return step(key, state, k, sc)
            return step(key, state, k, sc, width=width)

        return jax.lax.scan(body, state0, jnp.arange(15))[1]

    true = run(None)
    assert len(np.unique(np.asarray(true.sign_u1))) == 1 and len(np.unique(np.asarray(true.sign_u2))) == 1
    dev = []
    for w in (3.0, 1.0, 0.3, 0.1, 1e-2, 1e-3):
        sm = run(jnp.asarray(w))
        dev.append(float(np.max(np.abs(np.asarray(sm.X) - np.asarray(true.X)))))
    assert dev[0] > 1e-3  # the smoothing is real at a wide width
    assert all(a > b or a == b == 0.0 for a, b in zip(dev, dev[1:], strict=False))  # shrinks with the width
    assert dev[-1] < 1e-12
    # Table 2's interpolation is Table 2 on its corners
    a, b = np.meshgrid([-1.0, 1.0], [-1.0, 1.0])
    for got, want in zip(smooth_fan_commands(a, b), fan_commands(a, b), strict=True):
        np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
    s = np.linspace(-0.2, 0.2, 41)
    for held in (-1.0, 0.0, 1.0):
        want = np.asarray(hysteresis_sign(s, 0.05, held))
        got = np.asarray(smooth_hysteresis_sign(s, 0.05, held, 1e-6))
        off = np.abs(s + 0.05 * held) > 1e-4  # away from the switching point
        np.testing.assert_array_equal(np.round(got[off]), want[off])
