"""Replay (issue #13, item 6): a log flown by the study's own model is typical of it, one flown
by a craft of 1.5x the mass is not; the start state, the reference shift and the statistics.

The logs come from the independent NumPy closed loop (:mod:`hovercraft_jax.oracle`), not from
the JAX code replay runs: plant = the study's nominal vehicle (or its mass x 1.5), controller
model = the nominal vehicle, camera noise of the study's amplitudes from an explicit seed (the
pose the controller saw is the logged pose), a constant disturbance of the study's level.
"""

import dataclasses
import functools
import tomllib

import jax
import numpy as np
import pytest

from hovercraft_jax.analyses.replay import (
    MIN_INSIDE,
    START_FIT_ROWS,
    TYPICAL_RANGE,
    ReplayOptions,
    command_changes,
    percentile_of,
    replay,
    replay_cell,
    start_state,
    verdict,
    window_rates,
)
from hovercraft_jax.core.params import Gains, RunSettings
from hovercraft_jax.oracle import oracle_rollout
from hovercraft_jax.study.build import reference_from, vehicle_of
from hovercraft_jax.study.flightlog import commands_of_forces, read_log, write_log
from hovercraft_jax.study.parse import parse_study

# one RK4 step per period keeps the compilation short; 64 vehicles, 20 s logs (500 rows)
STUDY = """
[study]
name = "replay-tiny"
seed = 11
vehicles = 64
chunk = 64
duration = 20.0
transient = 6.0

[scenario]
reference.kind = "circle"
reference.radius = 1.5
reference.speed = 0.5
run.velocity = "fd"
run.substeps = 1
noise.level = 1.0
noise.weights = [0.005, 0.005, 0.02, 0.0, 0.0, 0.0]
disturbance.level = 0.05
spread.vehicle = 0.1
"""

#: rows of every test log (20 s at Ts = 0.04 s): one compiled shape for all replays
ROWS = 500


def study_file(folder):
    """The study written as ``folder/tiny.toml`` (for the command line)."""
    path = folder / "tiny.toml"
    path.write_text(STUDY)
    return path


def on_circle(t):
    """The study's reference circle in closed form: R (cos w t, sin w t), R = 1.5 m, w = 0.5/1.5 rad/s."""
    return 1.5 * np.column_stack([np.cos(0.5 / 1.5 * t), np.sin(0.5 / 1.5 * t)])


@functools.cache
def tiny_study():
    return parse_study(tomllib.loads(STUDY), "tiny.toml")


#: the logs of the acceptance test (flight seeds); each replay's rule rejects a log of the model
#: with a chance of about 10-20 % (two percentiles outside [5, 95], 10 % each), so one miss in
#: four own-model logs is allowed; every log of the heavier craft must be rejected
SEEDS = (0, 1, 2, 3)
#: the crafts flown: the study's own, and one of 1.5x its mass
MASS_FACTORS = (1.0, 1.5)


@functools.cache
def flights():
    """{(mass factor, seed): (t, pose, commands)}: flights of the study's craft with its mass x
    the factor, all in one oracle batch, each from a start 0.1 m off the reference, heading along
    it, with its own camera noise (seed) and constant disturbance direction."""
    cfg = tiny_study().cells()[0]
    nominal = vehicle_of(cfg)
    cases = [(f, s) for f in MASS_FACTORS for s in SEEDS]
    plant = dataclasses.replace(nominal, m=np.asarray([nominal.m * f for f, _ in cases]))
    run = RunSettings(Ts=float(cfg.run.Ts), duration=ROWS * float(cfg.run.Ts), velocity="fd", substeps=1)
    amp = np.asarray(cfg.noise.weights, float) * cfg.noise.level
    nu = np.stack([amp * np.random.default_rng(1000 + s).uniform(-1.0, 1.0, (ROWS, 6)) for _, s in cases], axis=1)
    level = float(cfg.disturbance.level)
    angle = 2 * np.pi * (0.3 + 0.1 * np.asarray([s for _, s in cases]))
    dist = np.column_stack([level * np.cos(angle), level * np.sin(angle), np.full(len(cases), -0.5 * level)])
    ref = reference_from(cfg)
    p0 = np.asarray(ref(0.0))
    X0 = np.tile([p0[0] + 0.1, p0[1], np.pi / 2, 0.0, 0.3, 0.0], (len(cases), 1))
    out = oracle_rollout(X0, nu, reference=ref, vehicle=plant, model=nominal, gains=Gains(), run=run, disturbance=dist)
    pose = out["X"][..., :3] + np.swapaxes(nu, 0, 1)[..., :3]  # the camera's pose, as the controller saw it
    return {c: (out["t"], pose[i], commands_of_forces(out["Fs"][i], out["Fp"][i])) for i, c in enumerate(cases)}


def write_flight(path, mass_factor, seed):
    write_log(path, *flights()[(mass_factor, seed)])
    return path


def test_own_model_logs_lie_in_the_band_and_a_heavier_crafts_outside(tmp_path):
    study = tiny_study()
    lo, hi = TYPICAL_RANGE
    own = [replay(read_log(write_flight(tmp_path / f"own{s}.csv", 1.0, s)), study) for s in SEEDS]
    heavy = [replay(read_log(write_flight(tmp_path / f"heavy{s}.csv", 1.5, s)), study) for s in SEEDS]
    print([r.comparison.verdict for r in own + heavy])  # the numbers of the report (pytest -s)
    typical = [r.comparison.verdict.typical for r in own]
    assert sum(typical) >= len(SEEDS) - 1, [r.comparison.verdict for r in own]
    for r in own:
        v = r.comparison.verdict
        assert v.typical == (lo <= v.error_percentile <= hi and lo <= v.switching_percentile <= hi)
        assert v.inside_fraction >= MIN_INSIDE
    for r in heavy:
        w = r.comparison.verdict
        assert not w.typical, w
        # 1.5x the mass: a third less thrust per kg than any drawn plant (m spread +-10 %), so
        # the heavier craft tracks worse than every simulated run
        assert w.error_percentile > hi
    assert all(r.vehicles == 64 and r.diverged == 0 for r in own + heavy)


def test_start_state_is_the_logged_pose_and_the_fitted_velocity(tmp_path):
    study = tiny_study()
    cell = replay_cell(study, 0, start=0.0)
    t = np.arange(300) * 0.04  # 12 s: a log holds at least 10 s
    v = np.asarray([0.3, -0.2, 0.7])
    pose = np.asarray([1.0, 2.0, 0.5]) + t[:, None] * v + 0.4 * t[:, None] ** 2  # exact quadratic
    # a gap after row 2: segment 0 has 2 rows (no fit), segment 1 the rest
    t2 = np.concatenate([t[:2], t[2:] + 1.0])
    write_log(tmp_path / "q.csv", t2, pose, np.zeros((300, 2)))
    log = read_log(tmp_path / "q.csv")
    X0, how = start_state(log, 1, cell)
    assert how == "fit" and START_FIT_ROWS >= 3
    np.testing.assert_allclose(X0[:3], pose[2])
    np.testing.assert_allclose(X0[3:], v + 2 * 0.4 * t[2], atol=1e-9)  # d/dt of the quadratic at row 2
    # too short to fit: the reference's velocity at its start, v (-sin 0, cos 0) and w = v/R
    X0, how = start_state(log, 0, cell)
    assert how == "reference"
    np.testing.assert_allclose(X0, [1.0, 2.0, 0.5, 0.0, 0.5, 0.5 / 1.5], atol=1e-12)


def test_the_reference_is_read_offset_seconds_later():
    study = tiny_study()
    cell = replay_cell(study, 0, start=2.5)
    t = np.linspace(0.0, 3.0, 7)
    got = np.asarray(jax.vmap(cell.reference)(t))
    want = on_circle(t + 2.5)
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_offset_reference_log_has_zero_error_and_bad_options_name_the_log(tmp_path):
    study = tiny_study()
    t = np.arange(ROWS) * 0.04
    p = on_circle(t + 3.0)
    write_log(tmp_path / "ref.csv", t, np.column_stack([p, np.zeros(ROWS)]), np.zeros((ROWS, 2)))
    log = read_log(tmp_path / "ref.csv")
    r = replay(log, study, ReplayOptions(offset=3.0))
    assert r.start == 3.0
    np.testing.assert_allclose(r.comparison.log_error, 0.0, atol=1e-9)
    assert r.comparison.switching_rate == 0.0  # commands never change
    # segment 1 of a log with a gap: its first row (t = 1 s after the log's first) is the
    # reference's 1 s + offset, and its pose is the start
    tg = np.concatenate([[0.0, 0.04], 1.0 + t])
    pg = on_circle(tg + 0.5)
    write_log(tmp_path / "gap.csv", tg, np.column_stack([pg, np.zeros(ROWS + 2)]), np.zeros((ROWS + 2, 2)))
    g = replay(read_log(tmp_path / "gap.csv"), study, ReplayOptions(segment=1, offset=0.5))
    assert g.start == 1.5 and g.segments == 2
    np.testing.assert_allclose(g.X0[:2], pg[2], atol=1e-12)
    np.testing.assert_allclose(g.comparison.log_error, 0.0, atol=1e-9)
    with pytest.raises(ValueError, match=r"ref\.csv: --segment = 1: allowed is 0 to 0"):
        replay(log, study, ReplayOptions(segment=1))
    with pytest.raises(ValueError, match=r"tiny\.toml: --cell = 3: allowed is 0 to 0"):
        replay(log, study, ReplayOptions(cell=3))
    with pytest.raises(ValueError, match=r"--transient = 20: allowed is 0 <= T < 20"):
        replay(log, study, ReplayOptions(transient=20.0))


def test_percentile_is_the_mid_rank():
    assert percentile_of(2.0, np.asarray([1.0, 2.0, 3.0, 4.0])) == pytest.approx(100 * 1.5 / 4)
    assert percentile_of(0.0, np.arange(1.0, 11.0)) == 0.0
    assert percentile_of(11.0, np.arange(1.0, 11.0)) == 100.0


def test_command_changes_and_window_rates():
    c = np.asarray([[0, 0], [1, 0], [1, -1], [-1, 1], [-1, 1], [0, 1]])
    np.testing.assert_array_equal(command_changes(c), [0, 1, 1, 2, 0, 1])
    starts, rates = window_rates(command_changes(c), 0.5, window=1.0)  # 2 rows per window
    np.testing.assert_allclose(starts, [0.0, 1.0, 2.0])
    np.testing.assert_allclose(rates, [1.0, 3.0, 1.0])  # (0+1), (1+2), (0+1) changes per second


@pytest.mark.parametrize(
    ("err", "sw", "inside", "typical"),
    [
        (50, 50, 1.0, True),
        (5, 95, MIN_INSIDE, True),
        (4.9, 50, 1.0, False),
        (50, 95.1, 1.0, False),
        (50, 50, 0.49, False),
    ],
)
def test_the_verdict_rule_and_its_edges(err, sw, inside, typical):
    assert verdict(err, sw, inside).typical is typical
