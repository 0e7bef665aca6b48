"""A pinned disturbance (a study's ``disturbance.vector``) shifts every model's signal by the
same vector, for every vehicle, and changes nothing when absent."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax.core.disturbances import DisturbanceSettings, disturbance_fn, draw_disturbance
from hovercraft_jax.core.keys import vehicle_key
from hovercraft_jax.mc.draws import draw_vehicles
from hovercraft_jax.study import parse_study
from hovercraft_jax.study.build import build_cell

VECTOR = [0.02, -0.01, 0.3]


@pytest.mark.parametrize("model", ["none", "constant", "piecewise", "sinusoid"])
def test_the_offset_adds_to_each_models_signal(model):
    key = jax.random.key(3)
    level = jnp.asarray([0.05, 0.05, 0.1])
    plain = draw_disturbance(key, DisturbanceSettings(level=level, model=model), dtype=jnp.float64)
    pinned = draw_disturbance(key, DisturbanceSettings(level=level, model=model, offset=VECTOR), dtype=jnp.float64)
    for t in (0.0, 0.35, 7.1):
        a = np.asarray(disturbance_fn(plain, t)(t + 0.01))
        b = np.asarray(disturbance_fn(pinned, t)(t + 0.01))
        np.testing.assert_allclose(b - a, VECTOR, rtol=0, atol=1e-15)


@pytest.mark.slow
def test_a_study_pins_every_vehicles_disturbance(tmp_path):
    base = {"study": {"vehicles": 4, "duration": 1.0, "transient": 0.5}, "scenario": {}}
    pinned = {**base, "scenario": {"disturbance.vector": VECTOR}}
    cells = [
        build_cell(parse_study(d, str(tmp_path / "s.toml")).cells()[0], parse_study(d, "s").settings)
        for d in (base, pinned)
    ]
    keys = jax.vmap(lambda i: vehicle_key(1, 0, i))(jnp.arange(4))
    (_, _, d0, x0), (_, _, d1, x1) = (draw_vehicles(keys, c) for c in cells)
    assert d0.offset is None
    np.testing.assert_array_equal(np.asarray(x0), np.asarray(x1))  # the other draws are untouched
    for i in range(4):
        one = jax.tree.map(lambda a, i=i: a[i], d1)
        np.testing.assert_allclose(np.asarray(disturbance_fn(one, 0.0)(0.0)), VECTOR, rtol=0, atol=0)  # level 0
