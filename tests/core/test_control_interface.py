"""The controller interface: the declared command sets, the switch signals, the sigma-delta
quantiser's average, the validation run's findings, and a law without a smoothed variant."""

import importlib.util
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax.core import Circle, Gains, RunSettings, VehicleParams
from hovercraft_jax.core.control_law import (
    BUILT_IN,
    commands_allowed,
    has_smoothed,
    law_of,
    own_gains,
    register_law,
    switch_signals,
)
from hovercraft_jax.core.law_check import interface_problem, validation_problem
from hovercraft_jax.core.simulate import Scenario, initial_state, step

SIGMA_DELTA = Path(__file__).resolve().parents[2] / "studies" / "controllers" / "sigma_delta.py"


def _sigma_delta():
    """The example plugin, imported from its file once."""
    if "sigma_delta_under_test" not in sys.modules:
        spec = importlib.util.spec_from_file_location("sigma_delta_under_test", SIGMA_DELTA)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = mod  # its dataclasses look their module up while it runs
        spec.loader.exec_module(mod)
    return sys.modules["sigma_delta_under_test"]


def test_the_declared_command_sets():
    cmd = jnp.asarray([-1.0, 0.0, 1.0, 0.5, 2.0, -1.5, jnp.nan])
    assert commands_allowed(BUILT_IN["paper"], cmd).tolist() == [True, True, True, False, False, False, False]
    assert commands_allowed(BUILT_IN["continuous"], cmd).tolist() == [True, True, True, True, False, False, False]
    assert BUILT_IN["nearest"].discrete and not BUILT_IN["continuous"].discrete


def test_switch_signals_are_the_sign_signals_when_given_else_the_commands():
    cmd = jnp.asarray([0.0, 1.0])
    signs = {"sign_u1": jnp.asarray(-1.0), "sign_u2": jnp.asarray(1.0)}
    assert switch_signals(signs, cmd).tolist() == [-1.0, 1.0]
    assert switch_signals({"theta_d": jnp.asarray(0.3)}, cmd).tolist() == [0.0, 1.0]


def test_built_in_laws_use_the_papers_gains_and_only_the_paper_has_a_smoothed_variant():
    assert [law_of(n).gains_type for n in ("paper", "nearest", "continuous")] == [Gains] * 3
    assert not any(own_gains(n) for n in BUILT_IN)
    assert has_smoothed(law_of("paper")) and not has_smoothed(law_of("nearest"))
    with pytest.raises(ValueError, match="no such law"):
        law_of("nowhere:law@/x.toml")


def test_the_sigma_delta_quantiser_applies_the_demand_on_average():
    """First-order error feedback: ``sum q = sum d + a_0 - a_N`` with the accumulator in [-1, 1], so
    the running means of commands and demand differ by at most 2/N (while |d| <= 1 no clipping)."""
    sd = _sigma_delta()
    rng = np.random.default_rng(3)
    d = jnp.asarray(np.clip(np.cumsum(rng.normal(0, 0.05, (400, 2)), axis=0), -1, 1))
    _, q = jax.lax.scan(lambda a, dk: sd.sigma_delta(dk, a)[::-1], jnp.zeros(2), d)
    q = np.asarray(q)
    assert set(np.unique(q)) <= {-1.0, 0.0, 1.0}
    for n in (50, 100, 400):
        assert np.all(np.abs(q[:n].mean(axis=0) - np.asarray(d[:n]).mean(axis=0)) <= 2.0 / n + 1e-12)


def test_a_plugins_own_gains_have_defaults_and_validators():
    sd = _sigma_delta()
    g = sd.SigmaDeltaGains()
    assert (g.lam, g.width1, g.width2) == (1.0, 0.05, 0.133)
    with pytest.raises(ValueError, match=r"controller_gains.width1 = -0.1: allowed is"):
        sd.SigmaDeltaGains(width1=-0.1)


@dataclass(frozen=True)
class _Halves:
    """A discrete law that commands 0.5: outside {-1, 0, +1}."""

    discrete: ClassVar[bool] = True
    gains_type: ClassVar[type] = Gains

    def init_memory(self, dtype):
        return ()

    def control(self, measurement, reference, gains, model, memory):
        return jnp.full((2,), 0.5), memory, {}


def test_the_validation_run_finds_each_kind_of_problem():
    run = RunSettings(duration=1.0)
    X0 = jnp.asarray([1.0, 0.0, np.pi / 2, 0.0, 0.5, 0.5])
    args = (Gains(), VehicleParams(), Circle(radius=1.0), run, X0, 4)  # 4 samples: enough to see
    assert "gives command cs = 0.5 at sample 0; allowed is {-1, 0, +1}" in validation_problem(_Halves(), *args)
    assert interface_problem(object()).startswith("is not a control law")
    # (a law that passes: every plugin study's check_references, tests/study/test_controller_plugin.py)


def test_a_law_without_a_smoothed_variant_refuses_the_surrogate_loop():
    sd = _sigma_delta()
    register_law("sigma_delta_under_test:law@/t.toml", sd.law)
    run = RunSettings(duration=1.0, controller="sigma_delta_under_test:law@/t.toml")
    sc = Scenario(
        vehicle=VehicleParams(),
        model=VehicleParams(),
        gains=sd.SigmaDeltaGains(),
        reference=Circle(radius=1.0),
        run=run,
        noise=jnp.zeros(6),
        disturbance=None,  # the refusal comes before the plant is integrated
    )
    state = initial_state(jnp.asarray([1.0, 0.0, np.pi / 2, 0.0, 0.5, 0.5]), controller=run.controller)
    assert state.memory.shape == (2,)
    with pytest.raises(ValueError, match="gives no smoothed variant"):
        step(None, state, 0, sc, jnp.zeros(6), width=0.1)
