"""Baseline controllers (core.baselines): nearest-action rounding and ideal thrust."""

import itertools

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hovercraft_jax.core import (
    BASELINE_MODES,
    CONTROLLERS,
    Circle,
    Gains,
    RunSettings,
    VehicleParams,
    baseline_widths,
    ideal_commands,
    nearest_action,
    single_run,
)

pos = st.floats(0.05, 5.0)


@given(
    u1=st.floats(-5, 5),
    u2=st.floats(-50, 50),
    m=pos,
    J=st.floats(0.001, 0.1),
    l=st.floats(0.01, 0.3),
    F_fwd=st.floats(0.05, 2.0),
    F_rev=st.floats(0.05, 2.0),
)
def test_nearest_is_an_admissible_action_and_the_nearest_of_the_nine(u1, u2, m, J, l, F_fwd, F_rev):
    veh = VehicleParams(m=m, J=J, l=l, F_fwd=F_fwd, F_rev=F_rev)
    cs, cp = (float(v) for v in nearest_action(jnp.float64(u1), jnp.float64(u2), veh))
    assert cs in (-1.0, 0.0, 1.0) and cp in (-1.0, 0.0, 1.0)
    U1, U2 = F_fwd / m, F_fwd * l / J  # the normalisation of the metric

    def dist(a, b):
        Fs = a * (F_fwd if a > 0 else F_rev)
        Fp = b * (F_fwd if b > 0 else F_rev)
        return ((Fs + Fp) / m / U1 - u1 / U1) ** 2 + ((Fs - Fp) * l / J / U2 - u2 / U2) ** 2

    best = min(dist(a, b) for a, b in itertools.product((-1, 0, 1), repeat=2))
    assert dist(cs, cp) <= best * (1 + 1e-9) + 1e-12


@given(u1=st.floats(-3, 3), u2=st.floats(-30, 30), F_fwd=st.floats(0.1, 1.0), F_rev=st.floats(0.1, 1.0))
def test_ideal_thrust_is_exact_inside_and_clipped_outside(u1, u2, F_fwd, F_rev):
    veh = VehicleParams(F_fwd=F_fwd, F_rev=F_rev)
    cs, cp = (float(v) for v in ideal_commands(jnp.float64(u1), jnp.float64(u2), veh))
    assert -1.0 <= cs <= 1.0 and -1.0 <= cp <= 1.0
    Fs = cs * (F_fwd if cs > 0 else F_rev)
    Fp = cp * (F_fwd if cp > 0 else F_rev)
    a, b = veh.m * u1, veh.J * u2 / veh.l
    want_s, want_p = (a + b) / 2, (a - b) / 2
    assert Fs == pytest.approx(np.clip(want_s, -F_rev, F_fwd), abs=1e-12)
    assert Fp == pytest.approx(np.clip(want_p, -F_rev, F_fwd), abs=1e-12)


def test_widths_keep_the_sampled_layer_stable():
    e1, e2 = baseline_widths(Gains(), VehicleParams(), 0.04)
    assert float(e1) == pytest.approx(0.05)
    assert float(e2) == pytest.approx(0.40 * 0.075 / 0.009 * 0.04)  # U2 Ts: loop pole 0 (deadbeat)


def test_controllers_are_selectable_and_track():
    assert set(CONTROLLERS) == {"paper", "nearest", "continuous"}
    assert set(BASELINE_MODES) == set(CONTROLLERS) - {"paper"}
    assert RunSettings(controller="nearest").controller == "nearest"
    with pytest.raises(ValueError, match="controller"):
        RunSettings(controller="bang")
    ref = Circle(radius=2.0, speed=0.5)
    out = {}
    for c in ("nearest", "continuous"):
        cols = single_run(
            reference=ref, X0=[2.2, 0.1, 1.5, 0.0, 0.0, 0.0], run=RunSettings(controller=c, duration=30.0)
        )
        out[c] = cols
        e = np.hypot(cols["x"] - cols["x_ref"], cols["y"] - cols["y_ref"])
        assert np.all(np.isfinite(e)) and e[-100:].max() < 0.05, c  # noise-free: converges
    F = 0.40
    for name in ("Fs", "Fp"):  # nearest: fans all-nothing-reverse; continuous: intermediate values
        assert set(np.round(np.unique(out["nearest"][name]), 9)) <= {-F, 0.0, F}
        assert np.all(np.abs(out["continuous"][name]) <= F + 1e-12)
        assert np.any((np.abs(out["continuous"][name]) > 1e-3) & (np.abs(out["continuous"][name]) < F - 1e-3))
