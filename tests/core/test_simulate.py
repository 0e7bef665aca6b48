"""The sanity checks of MODEL.md §7, in float64."""

import numpy as np
import pytest

from hovercraft_jax import Circle, Gains, RunSettings
from hovercraft_jax.core.simulate import single_run

from ..helpers import batch_run, position_error


@pytest.fixture(scope="module")
def nominal():
    return single_run(reference=Circle(2.0, 0.5), X0=[0, 0, 0, 0, 0, 0], run=RunSettings(duration=40.0))


def test_noise_free_convergence_within_15_s(nominal):
    e = np.hypot(nominal["x"] - nominal["x_ref"], nominal["y"] - nominal["y_ref"])
    t = nominal["t"]
    assert e[0] == pytest.approx(2.0)
    above = t[e > 0.05]
    assert above.max() < 15.0  # below 0.05 m within 15 s and stays there


def test_orientation_settles_before_position(nominal):
    t = nominal["t"]
    e = np.hypot(nominal["x"] - nominal["x_ref"], nominal["y"] - nominal["y_ref"])
    th_err = np.abs(np.angle(np.exp(1j * (nominal["theta"] - nominal["theta_d"]))))
    t_theta = t[th_err > 0.05].max()
    t_pos = t[e > 0.05].max()
    assert t_theta < 5.0 < t_pos


def test_output_columns_are_consistent(nominal):
    # fan forces are Table 2 values; x_ref follows the circle
    assert set(np.unique(nominal["Fs"])) <= {0.0, 0.4, -0.4}
    assert np.all((nominal["Fs"] == 0) | (nominal["Fp"] == 0))
    np.testing.assert_allclose(np.hypot(nominal["x_ref"], nominal["y_ref"]), 2.0, atol=1e-12)
    np.testing.assert_allclose(np.diff(nominal["t"]), 0.04, atol=1e-12)


def test_remark7_large_k_loses_far_starts():
    """k = 4 fails from many starts 2 m from the reference that k = 1 handles."""
    n = 32
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    X0 = np.zeros((n, 6))
    X0[:, 0] = 2 + 2.0 * np.cos(ang)
    X0[:, 1] = 2.0 * np.sin(ang)
    X0[:, 2] = np.roll(ang, 7)
    run = RunSettings(duration=50.0)
    ult = {}
    for k in (1.0, 4.0):
        e = position_error(batch_run(X0, reference=Circle(2.0, 0.5), gains=Gains(k=k), run=run))
        ult[k] = e[:, -250:].max(axis=1)  # last 10 s
    assert np.all(ult[1.0] < 0.05)
    assert np.mean(ult[4.0] < 0.05) <= 0.6  # at least 40 % of the starts are lost (measured: 50 %)
    # from near starts k = 4 converges too
    near = np.zeros((4, 6))
    near[:, 0] = [2.1, 1.9, 2.0, 2.0]
    near[:, 1] = [0.0, 0.0, 0.1, -0.1]
    near[:, 2] = np.pi / 2
    e4 = position_error(batch_run(near, reference=Circle(2.0, 0.5), gains=Gains(k=4.0), run=run))
    assert np.all(e4[:, -250:].max(axis=1) < 0.05)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"noise": -1.0}, "noise"),
        ({"disturbance": -0.1}, "disturbance"),
        ({"disturbance": [0.1, -0.1, 0.0]}, "disturbance"),
    ],
)
def test_single_run_rejects_negative_amplitudes_naming_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name} = .*allowed is a finite number >= 0"):
        single_run(reference=Circle(2.0, 0.5), X0=[0, 0, 0, 0, 0, 0], run=RunSettings(duration=0.4), **kwargs)
