"""Parameter pytrees (core.params): validation and no recompilation on a changed value."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax.core import Gains, RunSettings, VehicleParams
from hovercraft_jax.core.params import is_multiple


@pytest.mark.parametrize(
    "cls,field,value",
    [
        (VehicleParams, "m", 0.0),
        (VehicleParams, "J", -1.0),
        (VehicleParams, "m", float("nan")),
        (RunSettings, "Ts", 0.0),
        (Gains, "theta_max", 2.0),
        (Gains, "theta_max", 0.0),
        (Gains, "lam", -1.0),
    ],
)
def test_invalid_parameters_name_the_field(cls, field, value):
    with pytest.raises(ValueError, match=field):
        cls(**{field: value})


def test_substeps_must_be_positive_integer():
    with pytest.raises(ValueError, match="substeps"):
        RunSettings(substeps=0)


def test_changing_a_value_does_not_recompile():
    calls = []

    @jax.jit
    def f(v):
        calls.append(1)
        return v.beta

    f(VehicleParams())
    f(VehicleParams(m=1.2, b_lin=0.3))
    assert len(calls) == 1


def test_torque_authority_is_the_weaker_fan():
    v = VehicleParams(F_fwd=0.5, F_rev=0.3)
    assert float(v.U2) == pytest.approx(0.3 * v.l / v.J, rel=1e-15)


@pytest.mark.parametrize("duration", [10.01, 0.02, 79.999])
def test_duration_must_be_a_whole_multiple_of_ts(duration):
    with pytest.raises(ValueError, match=r"run\.duration = .*allowed is a positive multiple of run\.Ts"):
        RunSettings(duration=duration)


def test_duration_multiple_uses_the_study_tolerance():
    assert RunSettings(duration=10.0).n_samples() == 250
    RunSettings(duration=np.float32(80.0), Ts=np.float32(0.04))  # float32 rounding is inside the tolerance
    assert is_multiple(80.0, 0.04) and not is_multiple(10.01, 0.04) and not is_multiple(0.02, 0.04)


def test_run_settings_under_jit_and_vmap_pass_tracers_unchecked():
    @jax.jit
    def samples_time(d):
        return RunSettings(duration=d).duration / 2

    assert float(samples_time(10.01)) == pytest.approx(5.005)  # a tracer: not checked
    out = jax.vmap(lambda d: RunSettings(duration=d, Ts=0.04).duration)(jnp.asarray([8.0, 10.01]))
    assert out.shape == (2,)
