"""One :class:`~hovercraft_jax.DisturbanceSettings` says how a disturbance is drawn: the older
keyword forms give the same bits (``draw_disturbance``, ``disturbance_from_uniforms``) or refuse
in one line that gives the new form (``single_run``)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax import Circle, DisturbanceSettings, RunSettings, single_run
from hovercraft_jax.core.disturbances import (
    disturbance_from_uniforms,
    disturbance_settings,
    disturbance_uniforms,
    draw_disturbance,
)

OPTIONS = {"model": "sinusoid", "hold": 0.8, "f_min": 0.2, "f_max": 0.9, "offset": [0.01, -0.02, 0.005]}
LEVEL = [0.1, 0.05, 0.02]


def _leaves_equal(a, b):
    return jax.tree.structure(a) == jax.tree.structure(b) and all(
        np.array_equal(np.asarray(x), np.asarray(y))
        for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True)
    )


@pytest.mark.parametrize("model", ["none", "constant", "piecewise", "sinusoid"])
def test_the_older_keyword_form_draws_the_same_bits(model):
    key = jax.random.key(4)
    options = {**OPTIONS, "model": model}
    settings = DisturbanceSettings(level=LEVEL, **options)
    assert _leaves_equal(draw_disturbance(key, LEVEL, **options), draw_disturbance(key, settings))
    f, piece_key = disturbance_uniforms(key, jnp.result_type(float))
    assert _leaves_equal(
        disturbance_from_uniforms(f, piece_key, LEVEL, **options), disturbance_from_uniforms(f, piece_key, settings)
    )
    # a plain level is the constant model with the default options
    assert _leaves_equal(draw_disturbance(key, 0.1), draw_disturbance(key, DisturbanceSettings(level=0.1)))


def test_settings_are_checked_where_they_are_made():
    with pytest.raises(
        ValueError, match=r"^disturbance.model: got 'sine'; allowed: none, constant, piecewise, sinusoid$"
    ):
        DisturbanceSettings(level=0.1, model="sine")
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'holds': allowed are model, hold, f_min"):
        disturbance_settings(0.1, holds=1.0)
    with pytest.raises(TypeError, match=r"allowed is DisturbanceSettings\(\.\.\., hold=\.\.\.\)"):
        disturbance_settings(DisturbanceSettings(level=0.1), hold=1.0)
    settings = DisturbanceSettings(level=0.1, model="piecewise")
    assert disturbance_settings(settings) is settings


def test_settings_are_a_pytree_with_a_static_model():
    settings = DisturbanceSettings(level=jnp.asarray([0.1, 0.2]), model="sinusoid", f_max=0.7)
    leaves = jax.tree.leaves(settings)
    assert leaves[0] is settings.level and leaves[1:] == [2.0, 0.05, 0.7]  # offset None: no leaf
    scaled = jax.jit(lambda s: s.level * s.f_max if s.model == "sinusoid" else s.level)(settings)
    np.testing.assert_allclose(scaled, [0.07, 0.14])


def test_single_run_takes_settings_or_a_plain_level_and_refuses_the_older_keywords():
    kw = dict(reference=Circle(1.5, 0.5), X0=[1.5, 0.0, 1.6, 0.0, 0.5, 0.0], run=RunSettings(duration=0.4), seed=2)
    plain = single_run(**kw, disturbance=0.05)
    settings = single_run(**kw, disturbance=DisturbanceSettings(level=0.05))
    assert all(np.array_equal(plain[c], settings[c]) for c in plain)
    with pytest.raises(TypeError) as exc:
        single_run(**kw, disturbance=0.05, disturbance_model="sinusoid", disturbance_f_max=0.3)
    assert str(exc.value) == (
        "single_run(disturbance_model=..., disturbance_f_max=...) is now "
        "single_run(disturbance=DisturbanceSettings(level=..., model=..., f_max=...))"
    )
    with pytest.raises(ValueError, match=r"^disturbance = -0.1: allowed is a finite number >= 0"):
        single_run(**kw, disturbance=DisturbanceSettings(level=-0.1))
