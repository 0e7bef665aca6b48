"""Calibration: from logs simulated with a known vehicle (every fitted parameter >= 15 % off
MODEL.md's defaults; closed loop under the paper's law, camera noise 0.005 m / 0.02 rad,
60 s) the fit recovers the vehicle within 3 % and the disturbance within 0.005 m/s^2, from
a figure-eight alone and together with a circle; a circle alone determines J only to a
few per cent and says so; a log without reverse thrust holds F_rev and names it; the
steady circle's b_rot / dtheta confounding is flagged and one of them held; logs of one stem
or of two periods are refused before any fit; vehicle.toml and calibration.json go through
the run folder, whose meta.json holds the logs' hashes."""

import dataclasses
import hashlib
import importlib.util
import json
import math
from pathlib import Path

import jax
import numpy as np
import pytest

from hovercraft_jax.analyses.calibrate import (
    CORRELATION_LIMIT,
    RMS_LIMIT,
    WHITENESS_LAGS,
    WHITENESS_P,
    CalibrationOptions,
    ResidualSettings,
    calibrate,
    check_logs,
    covariance,
    judge,
    layout,
    levenberg_marquardt,
    make_windows,
    not_excited,
    open_loop_rollout,
)
from hovercraft_jax.analyses.calibrate.files import calibration_record, log_files, save_calibration, vehicle_toml
from hovercraft_jax.core.disturbances import DisturbanceSettings, draw_disturbance
from hovercraft_jax.core.keys import stream, vehicle_key
from hovercraft_jax.core.params import RunSettings, VehicleParams
from hovercraft_jax.core.reference import Circle, Lissajous
from hovercraft_jax.core.simulate import single_run
from hovercraft_jax.study.flightlog import commands_of_forces, parse_log, read_log, write_log
from hovercraft_jax.study.run_folder import RunFolder, load_run

#: the craft the logs come from: J, b_lin, b_rot, F_fwd, F_rev each 20 % off MODEL.md's defaults
TRUE = VehicleParams(J=0.0108, b_lin=0.48, b_rot=0.0054, F_fwd=0.48, F_rev=0.32)
FITTED = ("J", "b_lin", "b_rot", "F_fwd", "F_rev")
#: camera noise, standard deviations [m, rad]
SIGMA = (0.005, 0.02)
#: the disturbance level of the constant draw: planar norm [m/s^2], yaw bound [rad/s^2]
LEVEL = (0.03, 0.03, 0.1)
#: the circle R = 2 m, v = 0.5 m/s written as a Lissajous curve, so both logs share one compiled closed loop
CIRCLE = Lissajous(ax=2.0, ay=2.0, wx=0.25, wy=0.25, px=math.pi / 2, py=0.0)
OPTIONS = CalibrationOptions(m=0.8, l=0.075)


def camera(pose, seed):
    """The logged pose: true pose plus Gaussian camera noise of SIGMA from an explicit key."""
    noise = np.asarray(jax.random.normal(jax.random.fold_in(jax.random.key(seed), 7), pose.shape))
    return pose + noise * np.asarray([SIGMA[0], SIGMA[0], SIGMA[1]])


def closed_loop_log(path, reference, *, seed, level, X0):
    """A 60 s log of ``TRUE`` under the paper's law (the controller believes MODEL.md's
    defaults); returns the disturbance the run drew."""
    cols = single_run(
        reference=reference,
        X0=X0,
        seed=seed,
        vehicle=TRUE,
        model=VehicleParams(),
        noise=[SIGMA[0], SIGMA[0], SIGMA[1], 0.0, 0.0, 0.0],
        disturbance=level,
        run=RunSettings(duration=60.0, substeps=1),  # RK4 at h = Ts: its error is far below the camera noise
    )
    pose = np.stack([cols["x"], cols["y"], cols["theta"]], axis=1)
    write_log(path, cols["t"], camera(pose, seed), commands_of_forces(cols["Fs"], cols["Fp"]))
    drawn = draw_disturbance(stream(vehicle_key(seed, 0, 0), "disturbance"), DisturbanceSettings(level=level))
    return np.asarray(drawn.value, float)


_replay = jax.jit(open_loop_rollout, static_argnums=5)
#: the fans of the lag test: first-order lag [s] and command delay [samples]
TAU, DELAY = 0.1, 1


def open_loop_log(path, commands, *, seed, Ts=0.04, delta=(0.0, 0.0, 0.0), lag=None):
    """A log of ``TRUE`` replaying ``commands`` (n, 2) open loop from rest at the origin;
    ``lag = (tau, delay)``: the fans lag by tau [s] (from 0 force) and act ``delay`` samples
    late; ``None``: ideal fans (the same compiled replay, its lag switched off)."""
    applied = np.asarray(commands, float)
    tau, on = TAU, False
    if lag is not None:
        applied = np.concatenate([np.zeros((lag[1], 2)), applied[: len(applied) - lag[1]]])
        tau, on = lag[0], True
    X = _replay(np.zeros(6), applied, TRUE, np.asarray(delta), Ts, 1, lag=(tau, np.zeros(2)), lag_on=on)
    t = Ts * np.arange(len(commands))
    write_log(path, t, camera(np.asarray(X)[:, :3], seed), commands)


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("logs")
    dist = closed_loop_log(d / "eight.csv", Lissajous(), seed=3, level=LEVEL, X0=[0.0] * 6)
    closed_loop_log(d / "circle.csv", CIRCLE, seed=0, level=0.0, X0=[2.0, 0.0, math.pi / 2, 0, 0, 0])
    dist_c = closed_loop_log(d / "windy.csv", CIRCLE, seed=1, level=LEVEL, X0=[2.0, 0.0, math.pi / 2, 0, 0, 0])
    eight = read_log(d / "eight.csv")
    no_reverse = np.where(eight.commands[:500] < 0, 0, eight.commands[:500])  # 20 s, reverse never commanded
    open_loop_log(d / "forward.csv", no_reverse, seed=4)
    open_loop_log(d / "laggy.csv", eight.commands[:500], seed=6, delta=(0.01, -0.02, 0.03), lag=(TAU, DELAY))
    return {
        "eight": eight,
        "circle": read_log(d / "circle.csv"),
        "windy": read_log(d / "windy.csv"),
        "forward": read_log(d / "forward.csv"),
        "laggy": read_log(d / "laggy.csv"),
        "dist": dist,
        "dist_windy": dist_c,
    }


@pytest.fixture(scope="module")
def fits(logs):
    return {
        "eight": calibrate([logs["eight"]], OPTIONS),
        "both": calibrate([logs["eight"], logs["circle"]], OPTIONS),
        "circle": calibrate([logs["circle"]], OPTIONS),
        "windy": calibrate([logs["windy"]], OPTIONS),
        "forward": calibrate([logs["forward"]], OPTIONS),
    }


def test_the_true_craft_is_15_percent_off_the_defaults_and_the_circle_is_a_circle():
    nominal = VehicleParams()
    assert all(abs(getattr(TRUE, k) / getattr(nominal, k) - 1) >= 0.15 for k in FITTED)
    for t in (0.0, 3.0, 11.0, 29.0):
        assert np.allclose(np.asarray(CIRCLE(t)), np.asarray(Circle()(t)), atol=1e-12)


def _errors(cal):
    """Relative error of each fitted parameter against the true craft."""
    return {k: getattr(cal.vehicle, k) / getattr(TRUE, k) - 1 for k in FITTED}


@pytest.mark.parametrize("which", ["eight", "both"])
def test_recovers_every_parameter_within_3_percent_and_the_disturbance(fits, logs, which):
    cal = fits[which]
    assert not [h for h in cal.held if h.name in FITTED]  # no vehicle parameter held
    assert set(cal.stderr) == set(FITTED)
    errors = _errors(cal)
    assert all(abs(e) < 0.03 for e in errors.values()), errors
    assert np.all(np.abs(cal.logs[0].disturbance - logs["dist"]) <= 0.005)
    if which == "both":  # the circle flew without disturbance
        assert np.all(np.abs(cal.logs[1].disturbance) <= 0.005)
    # the standard errors are the fit's real uncertainty: every error within 4 of them
    for k in FITTED:
        assert abs(getattr(cal.vehicle, k) - getattr(TRUE, k)) <= 4 * cal.stderr[k], k
    assert cal.converged
    assert abs(cal.sigma[0] / SIGMA[0] - 1) < 0.05 and abs(cal.sigma[1] / SIGMA[1] - 1) < 0.05


def test_a_circle_alone_determines_J_only_to_a_few_percent_and_says_so(fits):
    circle, eight = fits["circle"], fits["eight"]
    rel_circle = circle.stderr["J"] / circle.vehicle.J
    rel_eight = eight.stderr["J"] / eight.vehicle.J
    assert 0.01 <= rel_circle <= 0.10  # "a few per cent"
    assert rel_circle >= 5 * rel_eight
    assert abs(circle.vehicle.J - TRUE.J) <= 3 * circle.stderr["J"]


def test_the_steady_circle_confounds_b_rot_and_dtheta_and_one_is_held(fits):
    for which, stem in (("windy", "windy"), ("circle", "circle")):
        cal = fits[which]
        line = [c for c in cal.confounded if "b_rot and dtheta[" + stem + "]" in c]
        assert len(line) == 1 and "confounded" in line[0], cal.confounded
        corr = float(line[0].split("correlation ")[1].split(",")[0])
        assert abs(corr) >= CORRELATION_LIMIT
        held = set(cal.held_names()) & {"b_rot", f"dtheta[{stem}]"}
        assert len(held) == 1  # exactly one of the pair held, the other fitted
        assert ("b_rot" in cal.stderr) != ("b_rot" in held)


def test_a_log_without_reverse_thrust_holds_F_rev_and_names_it(fits):
    cal = fits["forward"]
    (h,) = [h for h in cal.held if h.name == "F_rev"]
    assert "reverse" in h.reason and "not excited" in h.reason
    assert cal.vehicle.F_rev == VehicleParams().F_rev == h.value
    assert "F_rev" not in cal.stderr and "F_fwd" in cal.stderr


def test_fit_lag_recovers_the_fan_lag_and_the_command_delay(logs, fits):
    cal = calibrate([logs["laggy"]], CalibrationOptions(m=0.8, l=0.075, fit_lag=True))
    fans = [(f["fans"], f["delay"]) for f in cal.actuator_fits]
    assert fans == [("ideal", 0), ("lag", 0), ("ideal", 1), ("lag", 1)]
    assert cal.delay == DELAY and [f["chosen"] for f in cal.actuator_fits] == [False, False, False, True]
    assert cal.lag_test.detected and cal.lag_test.statistic > 100 * cal.lag_test.threshold
    assert cal.lag_test.bound is None
    assert abs(cal.tau / TAU - 1) < 0.05 and abs(cal.tau - TAU) <= 4 * cal.tau_stderr
    errors = _errors(cal)
    assert all(abs(e) < 0.03 for e in errors.values()), errors
    assert cal.quality.verdict == "good", cal.quality.reasons
    assert fits["eight"].tau is None and fits["eight"].delay == 0  # without --fit-lag: ideal fans
    assert fits["eight"].lag_test is None


LAG_OPTIONS = CalibrationOptions(m=0.8, l=0.075, fit_lag=True)


def _example_log_module():
    """``studies/logs/make_example_log.py`` (the example flight's script) as a module."""
    path = Path(__file__).resolve().parents[2] / "studies" / "logs" / "make_example_log.py"
    spec = importlib.util.spec_from_file_location("make_example_log", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def lag_fits(logs, tmp_path_factory):
    """``--fit-lag`` on the 60 s figure-eight of the craft with ideal fans, and on the example
    flight (``make_example_log.py``: 60 s, its craft, uniform camera noise) with fan lags of
    0.05 and 0.2 s (no command delay)."""
    d = tmp_path_factory.mktemp("lag")
    example = _example_log_module()
    out = {0.0: calibrate([logs["eight"]], LAG_OPTIONS), "truth": example.TRUE}
    for tau in (0.05, 0.2):
        example.example_log(d / f"tau{tau}.csv", tau=tau)
        out[tau] = calibrate([read_log(d / f"tau{tau}.csv")], LAG_OPTIONS)
    return out


def test_fit_lag_on_a_craft_without_lag_detects_none_bounds_it_and_fits_as_without(lag_fits, fits):
    cal, plain = lag_fits[0.0], fits["eight"]
    test = cal.lag_test
    assert cal.tau == 0.0 and cal.tau_stderr is None and not test.detected
    assert test.statistic <= test.threshold and test.delay_determined
    # the bound keeps the truth (0) inside and excludes the smallest of the known lags
    assert 0.0 < test.bound < 0.05
    assert cal.delay == 0 and cal.vehicle == plain.vehicle  # ideal fans on every row: the plain fit
    assert cal.quality.verdict == "good" and plain.quality.verdict == "good"


@pytest.mark.parametrize("tau", [0.05, 0.2])
def test_fit_lag_recovers_known_lags_within_10_percent(lag_fits, tau):
    cal = lag_fits[tau]
    assert cal.lag_test.detected and cal.delay == 0 and cal.lag_test.delay_determined
    assert abs(cal.tau / tau - 1) < 0.10, cal.tau
    assert abs(cal.tau - tau) <= 4 * cal.tau_stderr
    truth = lag_fits["truth"]
    errors = {k: getattr(cal.vehicle, k) / getattr(truth, k) - 1 for k in FITTED}
    assert all(abs(e) < 0.01 for e in errors.values()), errors  # as on the example log without lag


def test_commands_shifted_by_5_samples_are_flagged_poor_and_the_log_itself_is_not(logs, fits, tmp_path):
    eight = logs["eight"]
    shifted = tmp_path / "shifted.csv"
    write_log(shifted, eight.t[5:], eight.pose[5:], eight.commands[:-5])  # each command 5 rows late
    cal = calibrate([read_log(shifted)], OPTIONS)
    assert cal.quality.verdict == "poor"
    assert any("shifted: theta residuals are not white" in r for r in cal.quality.reasons), cal.quality.reasons
    good = fits["eight"].quality
    assert good.verdict == "good" and good.reasons == ()
    assert [(t.log, t.component) for t in good.tests] == [("eight", c) for c in ("x", "y", "theta")]
    assert all(t.p >= WHITENESS_P for t in good.tests)


def test_the_correct_models_residuals_are_correlated_by_construction_as_the_hat_matrix_says(fits):
    # each window's fitted initial state pulls the residuals' autocorrelation below 0 (about
    # -6 unknowns over 100 rows x 3 channels); the hat matrix predicts it to the sampling error
    n_sigma = []
    for t in fits["eight"].quality.tests:
        assert np.all(t.rho0 < -0.005) and np.all(t.rho0 > -0.1)
        n_sigma.append(np.mean(t.rho - t.rho0) * np.sqrt(t.n * WHITENESS_LAGS))
    assert np.mean([np.mean(t.rho) for t in fits["eight"].quality.tests]) < -0.005
    assert np.all(np.abs(n_sigma) < 4), n_sigma


def test_the_rms_rule_judges_only_a_given_camera_noise():
    white = ()  # no whiteness test fails
    assert judge(white, (0.01, 0.02), None).verdict == "good"  # an estimated noise is not judged
    q = judge(white, (0.01, 0.02), (0.005, 0.02))
    assert q.verdict == "poor" and q.rms_ratio == (2.0, 1.0)
    assert len(q.reasons) == 1 and "xy residual RMS 0.01 m exceeds 1.5 x" in q.reasons[0]
    assert judge(white, (0.0075, 0.03), (0.005, 0.02)).verdict == "good"  # 1.5 x exactly: not above
    assert RMS_LIMIT == 1.5


def test_not_excited_names_what_the_commands_never_drive():
    assert not_excited(np.asarray([[1, 0], [0, -1]])) == []
    assert [k for k, _ in not_excited(np.asarray([[1, 0], [0, 1]]))] == ["F_rev"]
    assert [k for k, _ in not_excited(np.asarray([[-1, 0], [0, 0]]))] == ["F_fwd"]
    assert [k for k, _ in not_excited(np.asarray([[1, 1], [0, 0]]))] == ["F_rev", "J"]


def test_windows_stay_inside_segments_with_their_own_initial_state():
    rows = ["t,x,y,theta,cs,cp"]
    t = [0.04 * i for i in range(300)] + [0.04 * i for i in range(310, 560)]  # a 0.4 s gap after row 300
    rows += [f"{ti!r},{0.1 * ti},0.0,0.0,1,0" for ti in t]
    lg = parse_log("\n".join(rows) + "\n", "gap.csv")
    win = make_windows((lg,), window_s=2.0)
    assert lg.segments == ((0, 300), (300, 550))
    assert win.length == 50 and list(win.rows) == [50] * 11
    for s, n, g in zip(win.start, win.rows, win.segment, strict=True):
        a, b = lg.segments[g]
        assert a <= s and s + n <= b
    assert np.allclose(win.x0[:, 3], 0.1) and np.allclose(win.x0[:, 4:], 0.0)  # velocity guess: the slope


def test_covariance_is_the_global_block_of_the_dense_inverse(logs):
    # the Schur-complement covariance against the dense (J^T J)^-1 of all unknowns
    win = make_windows((logs["eight"],), window_s=4.0)
    lay = layout(win, 1)
    theta = np.zeros(lay.size)
    theta[:5] = np.log([getattr(TRUE, k) for k in FITTED])
    theta[5] = np.log(0.05)  # ln tau: inert for ideal fans, held
    theta[6:9] = [0.01, -0.01, 0.02]
    for k in range(win.count):
        theta[lay.initial(k)] = win.x0[k]
    free = np.ones(lay.size, bool)
    free[5] = False
    fit = levenberg_marquardt(theta, free, win, lay, ResidualSettings(m=0.8, l=0.075, sigma=SIGMA, substeps=1))
    nrm = fit.normal
    G = lay.n_global
    A = np.zeros((lay.size, lay.size))
    A[:G, :G] = nrm.Agg
    for k in range(win.count):
        sl = lay.initial(k)
        A[sl, sl] = nrm.B[k]
        A[:G, sl] = nrm.C[k]
        A[sl, :G] = nrm.C[k].T
    assert np.all(A[5] == 0)  # tau is inert for ideal fans
    keep = np.flatnonzero(free)
    A = A[np.ix_(keep, keep)]
    s2 = fit.cost / (fit.n_residuals - keep.size)
    dense = np.linalg.inv(A)[: G - 1, : G - 1] * s2
    cov = covariance(fit, lay)
    assert np.all(cov[5] == 0) and np.all(cov[:, 5] == 0)
    assert np.allclose(np.delete(np.delete(cov, 5, 0), 5, 1), dense, rtol=1e-6, atol=0)
    # and at the minimum the gradient vanishes (to the solver's tolerance) in every unknown
    g = np.concatenate([nrm.gg, nrm.gw.reshape(-1)])[keep]
    step = np.linalg.solve(A, -g)
    assert -(g @ step) < 1e-6 * fit.cost


#: the keys of calibration.json (its provenance is the run folder's meta.json)
RECORD_KEYS = [
    "vehicle",
    "stderr",
    "relative_stderr",
    "user",
    "fitted",
    "correlation",
    "held",
    "confounded",
    "camera_noise",
    "residual_rms",
    "variance_factor",
    "fit",
    "actuator",
    "noise_study_units",
    "quality",
    "logs",
    "wall_s",
]


def test_the_files_go_through_the_run_folder_and_its_meta_json_holds_the_logs_hashes(fits, logs, tmp_path):
    cal = fits["both"]
    folder = RunFolder(tmp_path / "cal", "calibrate")
    folder.check()
    with folder.open(command=["hovercraft-mc", "calibrate"], inputs=log_files([logs["eight"], logs["circle"]])) as run:
        paths = save_calibration(run, cal)
        assert not load_run(run.path).meta.complete  # open: written at once, not complete
        run.finish()
    assert [p.name for p in paths] == ["vehicle.toml", "calibration.json"]
    r = load_run(tmp_path / "cal")
    assert r.kind == "calibrate" and r.meta.complete and r.files == ("calibration.json", "vehicle.toml")
    assert r.text("vehicle.toml") == vehicle_toml(cal)
    record = r.json("calibration.json")
    assert list(record) == RECORD_KEYS and record == json.loads(json.dumps(calibration_record(cal)))
    for lg in (logs["eight"], logs["circle"]):
        want = hashlib.sha256(Path(lg.path).read_bytes()).hexdigest()
        assert r.meta.fields["inputs"][lg.path]["sha256"] == want


def test_the_logged_pose_of_a_log_fit_is_nan_where_no_window_covers_it(fits):
    for lf in fits["both"].logs:
        uncovered = ~np.isfinite(lf.simulated)
        assert np.isnan(lf.logged[uncovered]).all()
        np.testing.assert_array_equal(lf.logged[~uncovered], lf.log.pose[~uncovered])


def test_logs_that_cannot_be_fitted_together_are_refused_before_any_fit(logs):
    eight = logs["eight"]
    with pytest.raises(ValueError, match=r"two logs are named 'eight': allowed is one log per file stem"):
        check_logs([eight, dataclasses.replace(eight, path="other/eight.csv")])
    slow = dataclasses.replace(logs["circle"], Ts=0.05)
    with pytest.raises(ValueError, match=r"circle\.csv: control period 0\.05 s: allowed is the first log's 0\.04 s"):
        check_logs([eight, slow])
    check_logs([eight, logs["circle"]])  # one period, two stems
