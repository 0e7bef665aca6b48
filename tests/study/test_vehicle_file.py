"""``vehicle.file``: a calibrated vehicle (``hovercraft-mc calibrate``'s vehicle.toml) as the nominal
vehicle, its standard errors as spreads (``spread.from_stderr``), recorded in the run folder, and
``--resume`` / ``verify`` refusing a run whose vehicle file changed."""

import hashlib
import json
import tomllib

import pytest

from hovercraft_jax.cli import main
from hovercraft_jax.study import StudyError, parse_study, store, to_toml
from hovercraft_jax.study.parse import input_files

CALIBRATED = """\
[vehicle]
m = 0.93
J = 0.011
l = 0.075
b_lin = 0.5
b_rot = 0.004
F_fwd = 0.42
F_rev = 0.38

[vehicle.stderr]
m = 0.0186
b_lin = 0.05
F_fwd = 0.0042

[disturbance.log1]
dx = 0.01
dy = -0.02
dtheta = 0.0
"""
SETTINGS = {"vehicles": 2, "duration": 0.08, "transient": 0.04, "chunk": 2}


def _study(tmp_path, scenario, text=CALIBRATED, axes=None):
    (tmp_path / "cal").mkdir(exist_ok=True)
    (tmp_path / "cal" / "vehicle.toml").write_text(text)
    data = {"study": SETTINGS, "scenario": {"vehicle.file": "cal/vehicle.toml", **scenario}, "sweep": axes or {}}
    return parse_study(data, str(tmp_path / "s.toml"))


def test_vehicle_file_sets_the_nominal_vehicle_and_stderr_spreads(tmp_path):
    study = _study(tmp_path, {"spread.from_stderr": 2.0, "spread.vehicle": 0.05, "spread.F_fwd": 0.1})
    cfg = study.cells()[0]
    assert (cfg.vehicle.m, cfg.vehicle.J, cfg.vehicle.b_lin, cfg.vehicle.F_rev) == (0.93, 0.011, 0.5, 0.38)
    assert cfg.spread.m == pytest.approx(2 * 0.0186 / 0.93, rel=1e-12)  # 0.04: K stderr / value
    assert cfg.spread.b_lin == pytest.approx(2 * 0.05 / 0.5, rel=1e-12)  # 0.2
    assert cfg.spread.F_fwd == 0.1  # an explicit spread wins over the stderr
    assert cfg.spread.J == cfg.spread.F_rev == 0.05  # no stderr stated: the group spread
    # an explicit vehicle.* key overrides the file's value and drops its stderr (no uncertainty stated)
    cfg = _study(tmp_path, {"spread.from_stderr": 2.0, "vehicle.m": 0.9}).cells()[0]
    assert cfg.vehicle.m == 0.9 and cfg.spread.m == 0.0 and cfg.vehicle.J == 0.011
    # K = 0 (the default): no spread from the file
    cfg = _study(tmp_path, {}).cells()[0]
    assert cfg.spread.m == cfg.spread.b_lin == 0.0 and cfg.stderr.m == 0.0186


def test_spreads_from_stderr_of_one_or_more_are_refused(tmp_path):
    with pytest.raises(StudyError, match=r"spread\.from_stderr = 10\.0: gives spread\.b_lin = 1 \(") as exc:
        _study(tmp_path, {"spread.from_stderr": 10.0})
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("m = 0.93", "m = -1.0"), r"vehicle\.toml: vehicle\.m = -1\.0: allowed is"),
        (("J = 0.011", "inertia = 0.011"), r"vehicle\.toml: vehicle\.inertia = 0\.011: unknown key"),
        (("b_lin = 0.05", "b_rot = nan"), r"vehicle\.toml: vehicle\.stderr\.b_rot = nan: must be finite"),
        (("[vehicle]", "[vehicles]"), r"vehicle\.toml: vehicle\.stderr\.m = 0\.0186: allowed is a standard error of"),
        (
            (CALIBRATED, "[disturbance.log1]\ndx = 0.0\n"),
            r"vehicle\.toml: vehicle = None: allowed is a \[vehicle\] table",
        ),
    ],
)
def test_a_bad_vehicle_file_names_the_file_and_the_key(tmp_path, edit, message):
    with pytest.raises(StudyError, match=r"s\.toml: vehicle\.file = 'cal/vehicle\.toml': .*" + message):
        _study(tmp_path, {}, text=CALIBRATED.replace(*edit, 1))


def test_vehicle_file_only_in_the_scenario(tmp_path):
    with pytest.raises(StudyError, match=r"sweep\.vehicle\.file = .*allowed is vehicle\.file in \[scenario\] only"):
        _study(tmp_path, {}, axes={"vehicle.file": ["cal/vehicle.toml", "other.toml"]})


def test_the_run_folder_records_the_values_and_the_files_hash(tmp_path, capsys):
    study = _study(tmp_path, {"spread.from_stderr": 1.0})
    text = to_toml(study)
    scenario = tomllib.loads(text)["scenario"]
    assert scenario["vehicle.m"] == 0.93 and scenario["stderr.b_lin"] == 0.05 and "vehicle.file" not in scenario
    assert '# vehicle.file = "cal/vehicle.toml" was read' in text
    assert parse_study(tomllib.loads(text), "again.toml").cells() == study.cells()  # self-contained
    path = tmp_path / "cal" / "vehicle.toml"
    assert input_files(study) == {"cal/vehicle.toml": path}

    # the run folder as a sweep leaves it (study.toml; meta.json with the inputs sweep records)
    out = tmp_path / "run"
    out.mkdir()
    store.write_study(out, study)
    store.write_meta(out, {"x64": False, "inputs": store.input_hashes(input_files(study))})
    inputs = json.loads((out / "meta.json").read_text())["inputs"]
    assert inputs == {"cal/vehicle.toml": {"path": str(path), "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}}
    store.check_inputs(out)  # unchanged: accepted

    study_file = tmp_path / "s.toml"
    study_file.write_text(
        "study = {vehicles = 2, duration = 0.08, transient = 0.04, chunk = 2}\n"
        'scenario = {"vehicle.file" = "cal/vehicle.toml", "spread.from_stderr" = 1.0}\n'
    )
    path.write_text(CALIBRATED.replace("m = 0.93", "m = 0.95", 1))  # recalibrated after the run
    for argv in (["sweep", str(study_file), "--out", str(out), "--resume"], ["verify", str(out)]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"{path}: has changed (its SHA-256 differs) since the run in {out}" in err[0]
    path.unlink()
    assert main(["verify", str(out)]) == 2
    assert f"{path}: is missing or unreadable since the run" in capsys.readouterr().err
