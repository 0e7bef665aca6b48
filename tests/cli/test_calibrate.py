"""``hovercraft-mc calibrate``: vehicle.toml (parsed with tomllib, every value a valid vehicle;
the camera noise in a study's units; the quality verdict; with ``--fit-lag`` the actuator),
calibration.json, meta.json (kind, command, the log's SHA-256, the provenance) and the figures
are written; an interrupted run leaves meta.json with ``complete = false``; a bad log or option,
a heading in degrees too, exits 2 with one line naming the row, and writes nothing;
``--fit-lag`` runs as a user runs it (a fresh process, the default float32 mode) to exit 0
without a traceback or a warning."""

import hashlib
import json
import math
import os
import subprocess
import sys
import tomllib

import numpy as np
import pytest

import hovercraft_jax.cli.calibrate as calibrate_command
from hovercraft_jax.cli import main
from hovercraft_jax.core.params import VehicleParams
from hovercraft_jax.core.reference import Lissajous
from hovercraft_jax.study.flightlog import read_log
from hovercraft_jax.study.run_folder import load_run

from ..analyses.test_calibrate import LEVEL, TRUE, closed_loop_log


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    """24 s of a closed-loop figure-eight of the true craft (the analysis test's closed loop, so
    the compiled run is shared) with a dropped-frame gap (rows 300-304 removed): two segments."""
    path = tmp_path_factory.mktemp("cli") / "hover run.csv"
    closed_loop_log(path, Lissajous(), seed=5, level=LEVEL, X0=[0.0] * 6)
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:301] + lines[306:606]) + "\n")  # header + rows 0..299, then 305..604
    return path


def test_calibrate_writes_vehicle_toml_json_and_figures(tmp_path, log, capsys):
    out = tmp_path / "cal"
    argv = ["calibrate", str(log), "--mass", "0.8", "--arm", "0.075", "--out", str(out)]
    assert main(argv + ["--camera-noise", "0.005,0.02"]) == 0
    printed = capsys.readouterr().out
    assert "J      =" in printed and "wrote" in printed
    doc = tomllib.loads((out / "vehicle.toml").read_text())
    vehicle = doc["vehicle"]
    stderr = vehicle.pop("stderr")
    assert list(vehicle) == ["m", "J", "l", "b_lin", "b_rot", "F_fwd", "F_rev"]
    VehicleParams(**vehicle)  # every value passes the vehicle's validation
    assert (vehicle["m"], vehicle["l"]) == (0.8, 0.075)
    record = json.loads((out / "calibration.json").read_text())
    fitted = [k for k in record["fitted"] if k in vehicle]
    assert sorted(stderr) == sorted(fitted) and all(v > 0 for v in stderr.values())
    assert set(doc["disturbance"]) == {"hover run"} and list(doc["disturbance"]["hover run"]) == ["dx", "dy", "dtheta"]
    # the fit lands near the true craft (within 5 standard errors)
    for k in fitted:
        assert abs(vehicle[k] - getattr(TRUE, k)) <= 5 * stderr[k], k
    (lg,) = record["logs"]
    assert [s["rows"] for s in lg["segments"]] == [[0, 300], [300, 600]]
    assert all(len(s["initial_state"]) == 6 for s in lg["segments"])
    assert record["camera_noise"] == {"sigma_xy_m": 0.005, "sigma_theta_rad": 0.02, "estimated": False}
    # the given noise in a study's units: a uniform half-width sqrt(3) sigma, theta's weight the ratio
    assert doc["noise"] == {"level": math.sqrt(3) * 0.005, "weights": [1.0, 1.0, 4.0, 0.0, 0.0, 0.0]}
    assert "given by --camera-noise" in (out / "vehicle.toml").read_text()
    assert "actuator" not in doc and record["actuator"]["lag_test"] is None  # no --fit-lag: ideal fans
    quality = record["quality"]
    assert doc["calibration"] == {"quality": quality["verdict"], "reasons": quality["reasons"]}
    assert quality["rms_ratio"]["xy"] == pytest.approx(record["residual_rms"]["xy_m"] / 0.005)
    assert [(w["component"], w["passed"]) for w in quality["whiteness"]] == [
        (c, w["p"] >= 0.01) for c, w in zip(("x", "y", "theta"), quality["whiteness"], strict=True)
    ]
    assert f"quality: {quality['verdict'].replace('poor', 'POOR')} (whiteness p-values" in printed
    assert record["residual_rms"]["xy_m"] == pytest.approx(0.005, rel=0.15)
    assert len(record["correlation"]["matrix"]) == len(record["fitted"]) and record["wall_s"] > 0
    # the provenance is the run folder's meta.json, with the command, its options and the log's hash
    assert "provenance" not in record
    run = load_run(out)
    assert run.kind == "calibrate" and run.meta.complete and run.meta.fields["package"]
    assert run.meta.command == ("hovercraft-mc", *argv, "--camera-noise", "0.005,0.02")
    (logged,) = run.meta.fields["inputs"].values()
    assert logged["sha256"] == hashlib.sha256(log.read_bytes()).hexdigest()
    assert run.meta.fields["options"]["m"] == 0.8 and run.meta.fields["options"]["camera_noise"] == [0.005, 0.02]
    assert run.meta.fields["outputs"] == ["vehicle.toml", "calibration.json"]
    assert run.meta.figures == ("pose_hover run.png", "residuals_hover run.png", "histogram_hover run.png")
    for kind in ("pose", "residuals", "histogram"):
        assert (out / f"{kind}_hover run.png").stat().st_size > 1000


def test_an_interrupted_calibration_leaves_meta_json_incomplete(tmp_path, log, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(calibrate_command, "calibrate", interrupted)
    out = tmp_path / "cut"
    argv = ["calibrate", str(log), "--mass", "0.8", "--arm", "0.075", "--out", str(out)]
    assert main(argv) == 130
    run = load_run(out)
    assert run.kind == "calibrate" and not run.meta.complete and run.meta.finished is None
    assert run.meta.command == ("hovercraft-mc", *argv) and run.files == ()


def _bad(tmp_path, text, capsys, *extra):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    out = tmp_path / "never"
    status = main(["calibrate", str(path), "--mass", "0.8", "--arm", "0.075", "--out", str(out), *extra])
    err = capsys.readouterr().err.strip()
    assert status == 2 and "\n" not in err and not out.exists()
    return err


def test_a_bad_log_exits_2_with_one_line_naming_the_row(tmp_path, log, capsys):
    lines = log.read_text().splitlines()
    bad = lines[:5] + [",".join(lines[5].split(",")[:4] + ["2", "0"])] + lines[6:]
    err = _bad(tmp_path, "\n".join(bad) + "\n", capsys)
    assert "row 6" in err and "cs = 2" in err
    err = _bad(tmp_path, "t,x,y,theta,cs\n0,0,0,0,1\n", capsys)
    assert "row 1" in err and "'cp' is missing" in err
    short = "\n".join(lines[:100]) + "\n"  # 3.96 s: too short
    assert "at least 10 s" in _bad(tmp_path, short, capsys)


def test_a_bad_option_exits_2_with_one_line(tmp_path, log, capsys):
    assert "did you mean b_rot" in _bad(tmp_path, log.read_text(), capsys, "--hold", "b_rott=0.004")
    assert "--hold J" in _bad(tmp_path, log.read_text(), capsys, "--hold", "J=-1")
    assert read_log(log).duration >= 10  # the log itself is good


def test_a_log_with_its_heading_in_degrees_exits_2_with_one_line(tmp_path, log, capsys):
    lines = log.read_text().splitlines()
    rows = [r.split(",") for r in lines[1:]]
    # the fixture's heading in degrees (theta is the 4th column of log_text)
    deg = [",".join([*r[:3], repr(math.degrees(float(r[3]))), *r[4:]]) for r in rows]
    err = _bad(tmp_path, "\n".join([lines[0], *deg]) + "\n", capsys)
    assert "bad.csv: theta = a median heading rate of" in err and "allowed is a heading in radians" in err


@pytest.mark.slow
def test_fit_lag_in_a_fresh_process_in_float32_finds_no_lag_and_writes_the_actuator(tmp_path, log):
    out = tmp_path / "lag"
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    cmd = [sys.executable, "-m", "hovercraft_jax.cli", "calibrate", str(log), "--mass", "0.8", "--arm", "0.075"]
    cmd += ["--fit-lag", "--no-figures", "--out", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr and "Warning" not in proc.stderr, proc.stderr
    record = json.loads((out / "calibration.json").read_text())
    assert load_run(out).meta.x64 is False  # the user's default mode
    doc = tomllib.loads((out / "vehicle.toml").read_text())
    # the craft has ideal fans: no lag detectable, tau 0 and the bound it excludes
    test = record["actuator"]["lag_test"]
    assert doc["actuator"] == {"tau": 0.0, "delay": 0} and not test["detected"]
    assert 0 < test["tau_bound_s"] < 0.05
    assert f"tau < {test['tau_bound_s']:.3g} s at 95 %" in proc.stdout
    assert f"tau < {test['tau_bound_s']:.3g} s at 95 %" in (out / "vehicle.toml").read_text()
    sxy, sth = record["camera_noise"]["sigma_xy_m"], record["camera_noise"]["sigma_theta_rad"]
    assert doc["noise"]["level"] == pytest.approx(math.sqrt(3) * sxy, rel=1e-12)
    assert doc["noise"]["weights"] == pytest.approx([1.0, 1.0, sth / sxy, 0.0, 0.0, 0.0], rel=1e-12)
    assert f"noise.level = {doc['noise']['level']:.4g} m (sqrt(3) x sigma_xy" in proc.stdout
    assert doc["calibration"]["quality"] in ("good", "poor") and "quality: " in proc.stdout
    assert np.isfinite(list(doc["vehicle"]["stderr"].values())).all()
