"""Parameter pytrees (core.params): validation and no recompilation on a changed value."""

import jax
import pytest

from hovercraft_jax.core import Gains, RunSettings, VehicleParams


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
