"""The given-inputs path of :mod:`hovercraft_jax.mc.inputs`: a vehicle's own inputs reproduce
its Monte Carlo run bit for bit; the standard-normal map gives the Monte Carlo's laws."""

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from scipy import stats

from hovercraft_jax.core import vehicle_key
from hovercraft_jax.core.disturbances import noise_sequence
from hovercraft_jax.core.keys import stream
from hovercraft_jax.mc import (
    INPUT_COLUMNS,
    NOISE_COLUMN,
    VehicleInputs,
    input_dim,
    inputs_from_normal,
    key_inputs,
    mixed_inputs,
    run_chunk,
    run_inputs,
    run_mixed,
    uniform_columns,
)
from hovercraft_jax.mc.draws import vehicle_uniforms
from hovercraft_jax.study import parse_study
from hovercraft_jax.study.build import build_cell

# every random group in use: vehicle and gain spreads, fans, sinusoid disturbance, start
DOC = {
    "study": {"name": "inputs", "seed": 11, "vehicles": 8, "chunk": 8, "duration": 3.0, "transient": 1.0},
    "scenario": {
        "reference": {"kind": "circle", "speed": 0.5, "radius": 1.5},
        "noise": {"level": 0.05},
        "disturbance": {"level": 0.05, "model": "sinusoid"},
        "spread": {"gains": 0.2, "vehicle": 0.1, "fan_tau": 0.3, "fan_gain": 0.1},
        "actuator": {"tau": 0.05},
        "run": {"substeps": 1},  # one RK4 step per period: the same paths, a shorter compilation
        "init": {"offset": 0.5, "heading": 0.5},
    },
}


@partial(jax.jit, static_argnames=("n_samples",))
def inputs_from_keys(keys: jax.Array, n_samples: int) -> VehicleInputs:
    """The inputs vehicle keys ``keys`` (n,) draw in the Monte Carlo (batched): their draws'
    uniforms and the unit noise of their ``noise`` stream."""
    dtype = jnp.result_type(float)

    def one(key: jax.Array) -> VehicleInputs:
        return VehicleInputs(
            uniforms=vehicle_uniforms(key, dtype), noise=noise_sequence(stream(key, "noise"), n_samples, dtype)
        )

    return jax.vmap(one)(keys)


def _cell():
    study = parse_study(DOC, "inputs.toml")
    return study, build_cell(study.cells()[0], study.settings)


def test_inputs_of_a_vehicle_key_reproduce_its_monte_carlo_run_bit_for_bit():
    study, cell = _cell()
    n_samples = cell.run.n_samples()
    idx = jnp.arange(8)
    mc = run_chunk(cell, study.settings.seed, 3, idx, n_samples=n_samples)
    keys = jax.vmap(lambda i: vehicle_key(study.settings.seed, 3, i))(idx)
    given = run_inputs(cell, inputs_from_keys(keys, n_samples), n_samples=n_samples)
    for name in ("ult", "sum_e2", "theta_max", "last_exceed", "switches", "diverged", "X0", "fan.tau", "gains.k"):
        np.testing.assert_array_equal(np.asarray(given[name]), np.asarray(mc[name]), err_msg=name)
    assert np.all(np.asarray(mc["ult"]) > 0)


def test_normal_map_gives_uniform_inputs_and_admissible_noise():
    n_samples = 4
    z = jax.random.normal(jax.random.key(0), (4000, input_dim(n_samples)))
    inp = inputs_from_normal(z, n_samples)
    noise = np.asarray(inp.noise)
    assert noise.shape == (4000, n_samples, 6) and np.all(np.abs(noise) <= 1)
    # Phi(z) of a standard normal is uniform: Kolmogorov-Smirnov at the 1e-3 level, per group
    for f in (np.asarray(inp.uniforms.init[:, 0]), (noise[:, 2, 3] + 1) / 2, np.asarray(inp.uniforms.fans[:, 2])):
        assert stats.kstest(f, "uniform").pvalue > 1e-3
    # the noise's first column is z's first column mapped
    np.testing.assert_allclose(noise[:, 0, 0], 2 * stats.norm.cdf(np.asarray(z[:, 0])) - 1, atol=2e-6)


def _mask(rng: np.random.Generator, n: int) -> np.ndarray:
    """Random per-row input-column masks with the noise column set in half the rows."""
    m = rng.random((n, INPUT_COLUMNS)) < 0.5
    m[:, NOISE_COLUMN] = np.arange(n) % 2 == 0
    return m


@partial(jax.jit, static_argnames=("n_samples",))
def mixed_from_indices(seed: int, a: jax.Array, b: jax.Array, from_b: jax.Array, n_samples: int) -> VehicleInputs:
    """:func:`mixed_inputs` of rows ``(seed, 2, a[r])`` / ``(seed, 2, b[r])``, batched."""
    dtype = jnp.result_type(float)
    ka = jax.vmap(lambda i: vehicle_key(seed, 2, i))(a)
    kb = jax.vmap(lambda i: vehicle_key(seed, 2, i))(b)
    return jax.vmap(lambda x, y, m: mixed_inputs(x, y, m, n_samples, dtype))(ka, kb, from_b)


def test_mixed_rows_equal_the_inputs_definition_bit_for_bit():
    # 8 rows: the batch shapes of the test above (one compilation of each in this process)
    study, cell = _cell()
    seed, n_samples = study.settings.seed, cell.run.n_samples()
    a, b = np.arange(8), np.arange(100, 108)
    from_b = _mask(np.random.default_rng(3), 8)
    from_b[0], from_b[1] = False, True  # row 0 is vehicle a[0]'s own run, row 1 vehicle b[1]'s
    defined = mixed_from_indices(seed, jnp.asarray(a), jnp.asarray(b), jnp.asarray(from_b), n_samples)
    # the definition, column by column: row 2's gain uniforms and whole noise sequence
    dtype = jnp.result_type(float)
    own_a, own_b = (key_inputs(vehicle_key(seed, 2, int(v[2])), n_samples, dtype) for v in (a, b))
    cols = uniform_columns()["gains"]
    want = np.where(from_b[2, cols.start : cols.stop], own_b.uniforms.gains, own_a.uniforms.gains)
    np.testing.assert_array_equal(np.asarray(defined.uniforms.gains[2]), want)
    np.testing.assert_array_equal(np.asarray(defined.noise[2]), np.asarray(own_b.noise))  # row 2: noise from b
    np.testing.assert_array_equal(
        np.asarray(defined.noise[3]), np.asarray(key_inputs(vehicle_key(seed, 2, 3), n_samples, dtype).noise)
    )
    batch = run_inputs(cell, defined, n_samples=n_samples)
    mixed = run_mixed(cell, seed=seed, cell_index=2, a=a, b=b, from_b=from_b, chunk=8)
    mc = run_chunk(cell, seed, 2, jnp.asarray(np.r_[a[:1], b[1:2], a[2:]]), n_samples=n_samples)
    assert set(mixed) == set(batch)
    for name in batch:
        np.testing.assert_array_equal(mixed[name], np.asarray(batch[name]), err_msg=name)
        np.testing.assert_array_equal(mixed[name][:2], np.asarray(mc[name])[:2], err_msg=name)
    assert len(np.unique(mixed["ult"])) == 8
