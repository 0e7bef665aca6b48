"""Replay: a log flown by the study's own model is typical of it, one flown by a craft of 1.5x
the mass is not; a log of a craft with fan lag contradicts ideal fans; the start state, the
reference shift, the statistics, the assumption variants and their Bonferroni correction; the
checks before any vehicle is simulated, and replay.json and replay.csv through the run folder.

The mass logs come from the independent NumPy closed loop (:mod:`hovercraft_jax.oracle`), not
from the JAX code replay runs: plant = the study's nominal vehicle (or its mass x 1.5),
controller model = the nominal vehicle, camera noise of the study's amplitudes from an explicit
seed (the pose the controller saw is the logged pose), a constant disturbance of the study's
level.  The oracle has no fans with lag: the lagged log is one run of the nominal craft with
fan lag through the JAX closed loop, with a seed of its own.
"""

import dataclasses
import functools
import hashlib
import json
import tomllib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax.analyses.replay import (
    CSV_COLUMNS,
    MIN_INSIDE,
    START_FIT_ROWS,
    TYPICAL_RANGE,
    ModelVariant,
    ReplayOptions,
    command_changes,
    corrected_range,
    explain,
    percentile_of,
    plan_replay,
    replay,
    replay_cell,
    replay_inputs,
    replay_json,
    save_replay,
    start_state,
    variant_config,
    variants_of,
    verdict,
    window_rates,
)
from hovercraft_jax.analyses.replay.simulate import replay_draws
from hovercraft_jax.core.params import Gains, RunSettings
from hovercraft_jax.core.simulate import simulate_batch
from hovercraft_jax.oracle import oracle_rollout
from hovercraft_jax.study.build import reference_from, vehicle_of
from hovercraft_jax.study.flightlog import commands_of_forces, read_log, write_log
from hovercraft_jax.study.parse import parse_study
from hovercraft_jax.study.run_folder import RunFolder, load_run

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

[quick]
vehicles = 16
chunk = 16
"""
#: the replays that test one variant: the study's own assumptions alone (one compilation)
OWN = ReplayOptions(vary=())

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


@pytest.mark.slow
def test_own_model_logs_lie_in_the_band_and_a_heavier_crafts_outside(tmp_path):
    study = tiny_study()
    lo, hi = TYPICAL_RANGE
    own = [replay(read_log(write_flight(tmp_path / f"own{s}.csv", 1.0, s)), study, OWN) for s in SEEDS]
    heavy = [replay(read_log(write_flight(tmp_path / f"heavy{s}.csv", 1.5, s)), study, OWN) for s in SEEDS]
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
    acc = np.asarray([0.4, 0.4, 0.05])  # a heading rate of at most 1.9 rad/s: a log in radians
    pose = np.asarray([1.0, 2.0, 0.5]) + t[:, None] * v + acc * t[:, None] ** 2  # exact quadratic
    # a gap after row 2: segment 0 has 2 rows (no fit), segment 1 the rest
    t2 = np.concatenate([t[:2], t[2:] + 1.0])
    write_log(tmp_path / "q.csv", t2, pose, np.zeros((300, 2)))
    log = read_log(tmp_path / "q.csv")
    X0, how = start_state(log, 1, cell)
    assert how == "fit" and START_FIT_ROWS >= 3
    np.testing.assert_allclose(X0[:3], pose[2])
    np.testing.assert_allclose(X0[3:], v + 2 * acc * t[2], atol=1e-9)  # d/dt of the quadratic at row 2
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
    r = replay(log, study, ReplayOptions(offset=3.0, vary=()))
    assert r.start == 3.0
    np.testing.assert_allclose(r.comparison.log_error, 0.0, atol=1e-9)
    assert r.comparison.switching_rate == 0.0  # commands never change
    # segment 1 of a log with a gap: its first row (t = 1 s after the log's first) is the
    # reference's 1 s + offset, and its pose is the start
    tg = np.concatenate([[0.0, 0.04], 1.0 + t])
    pg = on_circle(tg + 0.5)
    write_log(tmp_path / "gap.csv", tg, np.column_stack([pg, np.zeros(ROWS + 2)]), np.zeros((ROWS + 2, 2)))
    g = replay(read_log(tmp_path / "gap.csv"), study, ReplayOptions(segment=1, offset=0.5, vary=()))
    assert g.start == 1.5 and g.segments == 2
    np.testing.assert_allclose(g.X0[:2], pg[2], atol=1e-12)
    np.testing.assert_allclose(g.comparison.log_error, 0.0, atol=1e-9)
    with pytest.raises(ValueError, match=r"ref\.csv: --segment = 1: allowed is 0 to 0"):
        replay(log, study, ReplayOptions(segment=1))
    with pytest.raises(ValueError, match=r"tiny\.toml: --cell = 3: allowed is 0 to 0"):
        replay(log, study, ReplayOptions(cell=3))
    with pytest.raises(ValueError, match=r"--transient = 20: allowed is 0 <= T < 20"):
        replay(log, study, ReplayOptions(transient=20.0))
    # the same checks before any vehicle is simulated (what a command runs before it opens its folder)
    with pytest.raises(ValueError, match=r"ref\.csv: --segment = 1: allowed is 0 to 0"):
        plan_replay(log, study, ReplayOptions(segment=1))
    assert plan_replay(log, study, ReplayOptions(offset=3.0, vary=())).start == 3.0
    # the files, through the run folder: replay.json without provenance, replay.csv at 6 digits
    folder = RunFolder(tmp_path / "out", "replay")
    folder.check()
    with folder.open(command=["hovercraft-mc", "replay"], inputs=replay_inputs(log, study)) as run:
        save_replay(run, r)
        run.finish()
    out = load_run(tmp_path / "out")
    assert out.kind == "replay" and out.meta.complete and out.files == ("replay.csv", "replay.json")
    doc = out.json("replay.json")
    assert "meta" not in doc and doc == json.loads(json.dumps(replay_json(r))) and doc["start_s"] == 3.0
    rows = out.table("replay.csv")
    assert tuple(rows[0]) == CSV_COLUMNS and len(rows) == ROWS
    assert [row["t"] for row in rows[:3]] == ["0", "0.04", "0.08"] and rows[-1]["t"] == "19.96"
    assert all(row["log_changes"] == "0" and float(row["log_error"]) < 1e-8 for row in rows)
    inputs = out.meta.fields["inputs"]
    assert (
        inputs[str(tmp_path / "ref.csv")]["sha256"] == hashlib.sha256((tmp_path / "ref.csv").read_bytes()).hexdigest()
    )
    assert set(inputs) == {str(tmp_path / "ref.csv"), "tiny.toml"}  # the log and the study (parsed from text here)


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


# ----------------------------------------------------------------------------- assumption variants

#: the fan time constant [s] of the lagged craft and of the lagged study: 3.75 control periods,
#: so the fans' forces cannot follow a command that flips every few samples
LAG_TAU = 0.15
#: the flight seed of the lagged log (its noise and disturbance; not a vehicle key of the study's)
LAG_SEED = 1001


def _lagged_text(spread):
    return STUDY.replace("spread.vehicle = 0.1", f"spread.vehicle = {spread}\nactuator.tau = {LAG_TAU}")


@functools.cache
def lagged_study():
    """The tiny study with fan lag ``actuator.tau = LAG_TAU``."""
    return parse_study(tomllib.loads(_lagged_text(0.1)), "lagged.toml")


def write_lagged_flight(path):
    """A log of the study's nominal craft (no spread) with fans of time constant ``LAG_TAU``:
    finite-difference velocities, the study's noise amplitudes and disturbance level drawn from
    the key of vehicle 0 of seed ``LAG_SEED``, started 0.1 m off the reference, heading along it
    (as :func:`flights`); the logged pose is the camera's.  Flown as a batch of the replay's shape
    (64 vehicles, ``ROWS`` samples, the shifted reference), so it shares the replay's compiled loop."""
    truth = parse_study(tomllib.loads(_lagged_text(0.0)), "truth.toml")
    cell = replay_cell(truth, 0, start=0.0)
    p0 = np.asarray(cell.reference(0.0))
    X0 = jnp.tile(jnp.asarray([p0[0] + 0.1, p0[1], np.pi / 2, 0.0, 0.3, 0.0]), (64, 1))
    sc, keys, unit, _ = replay_draws(cell, LAG_SEED, 0, jnp.arange(64, dtype=jnp.int32), n_samples=ROWS)
    out = simulate_batch(keys, X0, sc, n_samples=ROWS, noise=unit)
    amp = np.asarray(sc.noise, float)
    pose = np.asarray(out.X[0, :, :3]) + amp[:3] * np.asarray(unit[0, :, :3])
    write_log(path, np.asarray(out.t[0]), pose, commands_of_forces(out.Fs[0], out.Fp[0]))
    return path


def test_a_log_of_a_lagged_craft_is_typical_with_the_lag_and_contradicts_ideal_fans(tmp_path):
    # lag and disturbance varied (K = 4 variants, the velocity stays the study's fd, as flown)
    r = replay(
        read_log(write_lagged_flight(tmp_path / "lagged.csv")),
        lagged_study(),
        ReplayOptions(vary=("lag", "disturbance")),
    )
    print([(v.variant.label, v.comparison.verdict) for v in r.variants])  # the numbers of the report (pytest -s)
    assert [(v.variant.lag, v.variant.disturbance) for v in r.variants] == [
        ("off", "zero"),
        ("off", "fitted"),
        ("fitted", "zero"),
        ("fitted", "fitted"),
    ]
    assert all(v.corrected.typical_range == (1.25, 98.75) for v in r.variants)  # [5, 95] for 4 variants
    # the log's own assumptions (the study's: lag 0.15 s, its disturbance, fd): typical
    assert r.own.variant == ModelVariant(velocity="fd", lag="fitted", disturbance="fitted", tau=LAG_TAU, own=True)
    assert r.own.corrected.typical, r.own.corrected
    for v in r.variants:
        if v.variant.lag == "off":
            # ideal fans follow each flip of the command, so their sliding mode switches faster than
            # the lagged craft's: the log's rate lies below every ideal-fan run's (percentile 0), outside
            # even the corrected band, by both the corrected and the uncorrected rule
            assert v.comparison.switching_rate < v.comparison.sim_switching_rate.min(), v.variant
            assert v.comparison.verdict.switching_percentile == 0.0
            assert not v.corrected.typical and not v.comparison.verdict.typical
    assert "it contradicts ideal fans" in r.explanation()
    assert "it contradicts ideal fans" in r.explanation(corrected=False)


def test_bonferroni_divides_each_tail_of_the_band_by_the_number_of_variants():
    assert corrected_range(1) == TYPICAL_RANGE == (5.0, 95.0)
    assert corrected_range(4) == (1.25, 98.75)
    assert corrected_range(8) == (0.625, 99.375)
    assert corrected_range(5, (10.0, 80.0)) == (2.0, 96.0)
    with pytest.raises(ValueError, match="comparisons = 0: allowed is an integer >= 1"):
        corrected_range(0)
    # made-up percentiles: 1.0 is outside the band of 4 variants (1.25) and inside that of 8 (0.625);
    # 98.8 outside that of 4 (98.75) and inside that of 5 (99); the inside fraction is not corrected
    assert not verdict(1.0, 50.0, 1.0, comparisons=4).typical
    assert verdict(1.0, 50.0, 1.0, comparisons=8).typical
    assert not verdict(50.0, 98.8, 1.0, comparisons=4).typical
    assert verdict(50.0, 98.8, 1.0, comparisons=5).typical
    assert not verdict(50.0, 50.0, MIN_INSIDE - 0.01, comparisons=8).typical
    # one comparison is the rule as it was, and says nothing of a correction
    assert verdict(5.0, 95.0, MIN_INSIDE).rule == verdict(5.0, 95.0, MIN_INSIDE, comparisons=1).rule
    assert "Bonferroni" not in verdict(5.0, 95.0, MIN_INSIDE).rule
    assert "[0.625, 99.375] ([5, 95] Bonferroni-corrected for 8 variants)" in verdict(50, 50, 1, comparisons=8).rule


def test_variants_are_the_distinct_cross_product_and_change_only_their_settings():
    plain = tiny_study().cells()[0]  # tau = 0: the lag levels coincide
    vs, notes = variants_of(plain)
    assert [(v.velocity, v.lag, v.disturbance) for v in vs] == [
        ("state", "off", "zero"),
        ("state", "off", "fitted"),
        ("fd", "off", "zero"),
        ("fd", "off", "fitted"),
    ]
    assert [v.own for v in vs] == [False, False, False, True]
    assert len(notes) == 1 and notes[0].startswith("fan lag: the cell's actuator.tau is 0")
    lagged = lagged_study().cells()[0]
    vs, notes = variants_of(lagged)
    assert len(vs) == 8 and notes == () and sum(v.own for v in vs) == 1
    assert {v.tau for v in vs if v.lag == "fitted"} == {LAG_TAU} and {v.tau for v in vs if v.lag == "off"} == {0.0}
    assert variants_of(lagged, ())[0] == (vs[-1],)  # fd / fitted / fitted: the study's own alone
    with pytest.raises(ValueError, match="--vary = lag,fans: allowed is a comma-separated subset"):
        variants_of(lagged, ("lag", "fans"))
    off = variant_config(lagged, ModelVariant(velocity="state", lag="off", disturbance="zero", tau=0.0, own=False))
    assert off.run.velocity == "state" and off.actuator.tau == 0.0 and off.disturbance.level == 0.0
    assert off.disturbance.vector is None
    assert off.vehicle == lagged.vehicle and off.noise == lagged.noise and off.spread == lagged.spread
    assert off.disturbance.weights == lagged.disturbance.weights and off.actuator.delay == lagged.actuator.delay
    assert variant_config(lagged, vs[-1]) is lagged
    # a pinned disturbance without a drawn one is the cell's disturbance; zero drops the pin too
    pinned = dataclasses.replace(
        plain, disturbance=dataclasses.replace(plain.disturbance, level=0.0, vector=(0.01, 0.0, 0.0))
    )
    vs, _ = variants_of(pinned, ("disturbance",))
    assert [(v.disturbance, v.own) for v in vs] == [("zero", False), ("fitted", True)]
    zero = variant_config(pinned, vs[0])
    assert zero.disturbance.vector is None and zero.disturbance.level == 0.0


def test_explain_names_the_level_no_typical_variant_has():
    vs = [
        ModelVariant(velocity="fd", lag=lag, disturbance=d, tau=0.12 if lag == "fitted" else 0.0, own=False)
        for lag in ("off", "fitted")
        for d in ("zero", "fitted")
    ]
    text = explain(vs, [False, False, True, True])
    assert text.startswith(
        "the log is typical with fan lag on (tau = 0.12 s) and NOT typical with fan lag off: it contradicts ideal fans."
    )
    assert "Typical under 2 of 4 variants" in text and "disturbance" not in text.split(".")[0]
    assert explain(vs, [True] * 4).startswith("the log is typical under all 4 variants")
    assert explain(vs, [False] * 4).startswith("the log is NOT typical under any of the 4 variants")
    # typical only with lag and without disturbance: both axes named
    both = explain(vs, [False, False, True, False])
    assert "it contradicts ideal fans" in both and "it contradicts the study's disturbance" in both
    # typical at both levels of each axis, but not everywhere: no single assumption
    assert "no single assumption explains it" in explain(vs, [True, False, False, True])
