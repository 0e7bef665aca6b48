"""A vehicle's uniforms, derived as one key tree, are the bits of the jax.random calls they stand for."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax.core.disturbances import disturbance_uniforms, draw_constant, uniform_from_unit
from hovercraft_jax.core.keys import STREAMS, vehicle_key
from hovercraft_jax.mc.draws import vehicle_uniforms


def _jax_random_uniforms(key: jax.Array, dtype: object) -> dict[str, np.ndarray]:
    """The draws written with jax.random, as the first release made them (the definition)."""

    def stream(name: str) -> jax.Array:
        return jax.random.fold_in(key, STREAMS[name])

    k_const, k_freq, k_phase, k_piece = jax.random.split(stream("disturbance"), 4)
    ka, kb = jax.random.split(k_const)
    dist = jnp.concatenate(
        [
            jnp.stack([jax.random.uniform(ka, (), dtype), jax.random.uniform(kb, (), dtype)]),
            jax.random.uniform(k_freq, (3,), dtype),
            jax.random.uniform(k_phase, (3,), dtype),
        ]
    )
    return {
        "vehicle": jax.random.uniform(stream("vehicle"), (8,), dtype),
        "gains": jax.random.uniform(stream("gains"), (5,), dtype),
        "init": jax.random.uniform(stream("init"), (6,), dtype),
        "fans": jax.random.uniform(stream("fans"), (3,), dtype),
        "disturbance": dist,
        "piece_key": jax.random.key_data(k_piece),
    }


@pytest.mark.parametrize(
    ("dtype", "x64"), [(jnp.float32, False), (jnp.float32, True), (jnp.float64, True)], ids=["f32", "f32-x64", "f64"]
)
def test_vehicle_uniforms_are_the_jax_random_draws(dtype, x64):
    with jax.enable_x64(x64):
        _check_vehicle_uniforms(dtype)


def _check_vehicle_uniforms(dtype: object) -> None:
    keys = jax.vmap(lambda i: vehicle_key(2013, 5, i))(jnp.arange(64))
    want = jax.jit(jax.vmap(lambda k: _jax_random_uniforms(k, dtype)))(keys)
    got = jax.jit(jax.vmap(lambda k: vehicle_uniforms(k, dtype)))(keys)
    for name, w in want.items():
        g = np.asarray(getattr(got, name))
        assert g.dtype == np.asarray(w).dtype, name
        np.testing.assert_array_equal(g.view(np.uint8), np.asarray(w).view(np.uint8), err_msg=name)
    # the stand-alone disturbance draw is the same sub-tree
    f, piece = jax.vmap(lambda k: disturbance_uniforms(jax.random.fold_in(k, STREAMS["disturbance"]), dtype))(keys)
    np.testing.assert_array_equal(np.asarray(f), np.asarray(want["disturbance"]))
    np.testing.assert_array_equal(np.asarray(piece), np.asarray(want["piece_key"]))


def test_vehicle_key_is_two_jax_random_fold_ins():
    want = jax.random.key_data(jax.random.fold_in(jax.random.fold_in(jax.random.key(77), 3), 1234))
    np.testing.assert_array_equal(np.asarray(jax.random.key_data(vehicle_key(77, 3, 1234))), np.asarray(want))


def test_draw_constant_is_its_jax_random_definition():
    key = jax.random.fold_in(jax.random.key(9), 4)
    ka, kb = jax.random.split(key)
    level = jnp.asarray([0.05, 0.04, 0.1], jnp.float64)
    fa, fb = jax.random.uniform(ka, (), jnp.float64), jax.random.uniform(kb, (), jnp.float64)
    ang, yaw = 2 * jnp.pi * fa, 2 * fb - 1
    want = np.asarray([0.05 * jnp.cos(ang), 0.04 * jnp.sin(ang), 0.1 * yaw])
    np.testing.assert_allclose(np.asarray(draw_constant(key, level, jnp.float64)), want, rtol=0, atol=1e-15)


@pytest.mark.parametrize(("dtype", "x64"), [(jnp.float32, False), (jnp.float64, True)], ids=["f32", "f64"])
def test_a_spread_draw_from_its_uniform_is_the_jax_random_draw(dtype, x64):
    """The vehicle, gain and fan spreads are made from their uniforms in [0, 1) (the draws of
    :func:`vehicle_uniforms`): bit for bit ``jax.random.uniform(key, shape, dtype, -1, 1)``."""
    with jax.enable_x64(x64):
        keys = jax.random.split(jax.random.key(41), 16)
        for lo, hi in ((-1.0, 1.0), (0.05, 0.5)):
            want = jax.jit(jax.vmap(lambda k, lo=lo, hi=hi: jax.random.uniform(k, (64,), dtype, lo, hi)))(keys)
            got = jax.jit(
                jax.vmap(lambda k, lo=lo, hi=hi: uniform_from_unit(jax.random.uniform(k, (64,), dtype), lo, hi, dtype))
            )(keys)
            assert got.dtype == want.dtype == dtype
            np.testing.assert_array_equal(np.asarray(got).view(np.uint8), np.asarray(want).view(np.uint8))


def test_draw_vehicles_gives_the_monte_carlo_chunk_s_draws_bit_for_bit():
    """The radius study's R = 0.8 m cell, whose start evaluated op by op differs from the chunk's in
    the last bit (as the worst-case search once drew its vehicle): one compiled draw equals the
    chunk's, leaf by leaf, for the start, plant, gains and disturbance the chunk reports."""
    import dataclasses
    from pathlib import Path

    from hovercraft_jax.analyses.study_file import load_study_file
    from hovercraft_jax.analyses.worstcase import make_worstcase_problem
    from hovercraft_jax.mc import draw_vehicles, run_cell
    from hovercraft_jax.study.build import build_cell

    study = load_study_file(Path(__file__).resolve().parents[2] / "studies" / "radius.toml")
    s = study.settings
    cell = build_cell(study.cells()[0], s)
    cell = dataclasses.replace(cell, run=dataclasses.replace(cell.run, duration=4 * cell.run.Ts))
    res = run_cell(cell, seed=s.seed, cell_index=0, vehicles=4, chunk=4)
    keys = jax.vmap(lambda i: vehicle_key(s.seed, 0, i))(jnp.arange(4))
    veh, gains, dist, X0 = draw_vehicles(keys, cell)
    np.testing.assert_array_equal(np.asarray(X0), res["X0"])
    np.testing.assert_array_equal(np.asarray(dist.value), res["disturbance"])
    np.testing.assert_array_equal(np.asarray(dist.freq), res["dist_freq"])
    np.testing.assert_array_equal(np.asarray(veh.m), res["vehicle.m"])
    np.testing.assert_array_equal(np.asarray(gains.lam), res["gains.lam"])
    np.testing.assert_array_equal(np.asarray(make_worstcase_problem(cell, seed=s.seed, cell_index=0).X0), res["X0"][0])
