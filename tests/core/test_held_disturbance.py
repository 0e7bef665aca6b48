"""The ``held`` disturbance model: per-sample values selected by the sample index k and held over
the control period.  Its expectations come from the other models: a held copy of any model's
per-sample values runs the closed loop as that model does (to rounding), and in float32 it picks row k
where ``t_k / Ts`` rounds to the neighbouring index."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax.core.disturbances import DisturbanceSettings, disturbance_fn, draw_disturbance, held_disturbance
from hovercraft_jax.core.params import Gains, RunSettings, VehicleParams
from hovercraft_jax.core.reference import Circle
from hovercraft_jax.core.simulate import Scenario, broadcast_tree, simulate_batch

LEVEL = np.asarray([0.05, 0.05, 0.1])


def test_row_k_is_the_value_of_period_k_plus_the_offset():
    rows = np.random.default_rng(0).uniform(-1, 1, (7, 3)) * LEVEL
    offset = np.asarray([0.01, -0.02, 0.03])
    d = held_disturbance(LEVEL, rows, offset=offset, dtype=jnp.float64)
    for k in range(7):
        t = 0.04 * k
        for stage in (0.0, 0.02, 0.04):  # held over the whole period
            np.testing.assert_array_equal(np.asarray(disturbance_fn(d, t, k)(t + stage)), rows[k] + offset)
    np.testing.assert_array_equal(np.asarray(disturbance_fn(d, 1.0, 9)(1.0)), rows[-1] + offset)  # clipped
    with pytest.raises(ValueError, match="sample index"):
        disturbance_fn(d, 0.0)
    with pytest.raises(ValueError, match=r"allowed is \(samples, 3\)"):
        held_disturbance(LEVEL, np.zeros((4, 2)))


def test_float32_picks_row_k_where_t_over_Ts_picks_its_neighbour():
    Ts = np.float32(0.04)
    ks = np.arange(2000)
    t = ks.astype(np.float32) * Ts  # t_k as the step computes it
    by_time = np.floor(t / Ts).astype(int)
    assert np.any(by_time != ks)  # the index t/Ts gets wrong in float32 (the reason k is passed)
    rows = np.stack([ks, -ks, 2 * ks], axis=-1).astype(np.float32)
    d = held_disturbance(LEVEL, rows, dtype=jnp.float32)
    got = np.asarray(jax.vmap(lambda tt, kk: disturbance_fn(d, tt, kk)(tt))(jnp.asarray(t), jnp.asarray(ks)))
    np.testing.assert_array_equal(got, rows)


def _scenario(dist, n, run):
    return Scenario(
        vehicle=broadcast_tree(VehicleParams(), n),
        model=VehicleParams(),
        gains=broadcast_tree(Gains(), n),
        reference=Circle(2.0, 0.5),
        run=run,
        noise=jnp.full((6,), 0.02),
        disturbance=dist,
    )


def test_a_held_copy_of_a_models_samples_runs_the_loop_as_the_model_does():
    model = "piecewise"  # a fresh value every second: the rows change along the run
    run = RunSettings(duration=3.0, substeps=1)
    n = run.n_samples()
    keys = jax.random.split(jax.random.key(5), 2)
    settings = DisturbanceSettings(level=LEVEL, model=model, hold=1.0)
    drawn = jax.vmap(lambda kk: draw_disturbance(kk, settings, dtype=jnp.float64))(keys)
    t = jnp.arange(n).astype(jnp.float64) * jnp.asarray(run.Ts, jnp.float64)  # t_k as the step has it
    per_sample = jax.vmap(lambda d: jax.vmap(lambda tt: disturbance_fn(d, tt)(tt))(t))(drawn)  # (2, n, 3)
    held = jax.vmap(lambda s: held_disturbance(LEVEL, s, dtype=jnp.float64))(per_sample)
    X0 = jnp.asarray([[2.3, 0.1, 1.2, 0.0, 0.3, 0.0], [1.6, -0.2, 1.8, 0.1, 0.4, 0.0]])
    nkeys = jax.random.split(jax.random.key(6), 2)
    a = simulate_batch(nkeys, X0, _scenario(drawn, 2, run))
    b = simulate_batch(nkeys, X0, _scenario(held, 2, run))
    # two compiled programs: the same decisions at every sample, the state to the last bits
    # (measured: at most 2.2e-16 apart, from the fusion of the value's addition)
    np.testing.assert_array_equal(np.asarray(a.sign_u1), np.asarray(b.sign_u1))
    np.testing.assert_array_equal(np.asarray(a.sign_u2), np.asarray(b.sign_u2))
    np.testing.assert_allclose(np.asarray(a.X), np.asarray(b.X), rtol=0, atol=1e-13)
