"""The hysteresis sign of the cascade law (core.controller, (19)/(30))."""

import jax.numpy as jnp

from hovercraft_jax.core import hysteresis_sign


def test_hysteresis_holds_inside_band_and_switches_outside():
    eps = 0.05
    for held in (1.0, -1.0):
        for s in (-0.049, 0.0, 0.03, 0.0499):
            assert float(hysteresis_sign(jnp.asarray(s), eps, jnp.asarray(held))) == held
    for held in (1.0, -1.0, 0.0):
        assert float(hysteresis_sign(jnp.asarray(0.0501), eps, jnp.asarray(held))) == 1.0
        assert float(hysteresis_sign(jnp.asarray(-0.0501), eps, jnp.asarray(held))) == -1.0
    # no decision yet: the plain sign
    assert float(hysteresis_sign(jnp.asarray(-0.01), eps, jnp.asarray(0.0))) == -1.0
    assert float(hysteresis_sign(jnp.asarray(0.01), eps, jnp.asarray(0.0))) == 1.0
