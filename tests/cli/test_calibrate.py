"""``hovercraft-mc calibrate``: vehicle.toml (parsed with tomllib, every value a valid vehicle),
calibration.json and the figures are written; a bad log or option exits 2 with one line
naming the row, and writes nothing."""

import json
import tomllib

import pytest

from hovercraft_jax.cli import main
from hovercraft_jax.core.params import VehicleParams
from hovercraft_jax.core.reference import Lissajous
from hovercraft_jax.study.flightlog import read_log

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
    assert record["residual_rms"]["xy_m"] == pytest.approx(0.005, rel=0.15)
    assert len(record["correlation"]["matrix"]) == len(record["fitted"]) and record["wall_s"] > 0
    assert record["provenance"]["package"]
    for kind in ("pose", "residuals", "histogram"):
        assert (out / f"{kind}_hover run.png").stat().st_size > 1000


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
