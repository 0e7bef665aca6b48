"""``vehicle.file``: a calibrated vehicle (``hovercraft-mc calibrate``'s vehicle.toml) as the nominal
vehicle, its standard errors as spreads (``spread.from_stderr``), recorded in the run folder, and
``--resume`` / ``verify`` refusing a run whose vehicle file changed."""

import hashlib
import json
import tomllib

import pytest

from hovercraft_jax.cli import main
from hovercraft_jax.study import RunFolder, StudyError, parse_study, store, to_toml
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
        (("[vehicle]", "[vehicles]"), r"vehicle\.toml: vehicles = \{'m': 0\.93.*unknown key; did you mean 'vehicle'\?"),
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
    with RunFolder(out, "sweep").open(command=["test"], inputs=input_files(study), x64=False) as run:
        run.write_study(study)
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


FULL = (
    CALIBRATED
    + """
[actuator]
tau = 0.12
delay = 1

[noise]
level = 0.0034641016151377548
weights = [1.0, 1.0, 2.5, 0.0, 0.0, 0.0]

[calibration]
quality = "good"
reasons = []

[disturbance.log2]
dx = -0.03
dy = 0.0
dtheta = 0.25
"""
)


def test_the_file_sets_the_actuator_and_the_noise_and_pins_a_disturbance(tmp_path):
    study = _study(tmp_path, {"noise.level": "file", "disturbance.vector": "file:log2"}, text=FULL)
    cfg = study.cells()[0]
    assert (cfg.actuator.tau, cfg.actuator.delay) == (0.12, 1)
    assert cfg.noise.level == 0.0034641016151377548 and cfg.noise.weights == (1.0, 1.0, 2.5, 0.0, 0.0, 0.0)
    assert cfg.disturbance.vector == (-0.03, 0.0, 0.25) and cfg.disturbance.level == 0.0
    # the run folder's study.toml holds the values, so it reruns without the file
    again = parse_study(tomllib.loads(to_toml(study)), "again.toml")
    assert again.cells() == study.cells()
    # explicit study keys win over the file's: actuator.delay and noise.weights
    cfg = _study(tmp_path, {"noise.level": "file", "noise.weights": [1.0] * 6, "actuator.delay": 0}, text=FULL).cells()[
        0
    ]
    assert (cfg.actuator.tau, cfg.actuator.delay, cfg.noise.weights) == (0.12, 0, (1.0,) * 6)
    # without noise.level = "file" the camera noise is not taken; without [actuator] ideal fans
    cfg = _study(tmp_path, {}, text=CALIBRATED).cells()[0]
    assert (cfg.noise.level, cfg.actuator.tau, cfg.disturbance.vector) == (0.0, 0.0, None)


@pytest.mark.parametrize(
    ("scenario", "text", "message"),
    [
        (
            {"disturbance.vector": "file:log3"},
            FULL,
            r"has no \[disturbance\.log3\]; allowed is 'file:log1', 'file:l",
        ),
        ({"noise.level": "file"}, CALIBRATED, r"allowed only with a vehicle\.file that has a \[noise\] table"),
        ({}, FULL.replace("tau = 0.12", "tau = -0.1"), r"vehicle\.toml: actuator\.tau = -0\.1: allowed is"),
        (
            {},
            FULL.replace("weights = [", "weight = ["),
            r"noise\.weight = .*did you mean 'noise\.weights'",
        ),
        ({}, FULL.replace("dtheta = 0.25", "dtheta = 'x'"), r"disturbance\.log2 = .*allowed is a table of finite dx"),
        ({}, FULL + "[camera]\nfps = 30\n", r"vehicle\.toml: camera = \{'fps': 30\}: unknown key"),
    ],
)
def test_a_bad_table_or_reference_names_the_file_and_the_key(tmp_path, scenario, text, message):
    with pytest.raises(StudyError, match=message) as exc:
        _study(tmp_path, scenario, text=text)
    assert "\n" not in str(exc.value)


def test_a_file_reference_needs_the_vehicle_file(tmp_path):
    data = {"study": SETTINGS, "scenario": {"disturbance.vector": "file:log1"}}
    with pytest.raises(StudyError, match=r"scenario\.disturbance\.vector = 'file:log1': .*only with scenario\.vehicle"):
        parse_study(data, str(tmp_path / "s.toml"))
    data = {"study": SETTINGS, "scenario": {"disturbance.vector": [0.1, 0.0]}}
    with pytest.raises(StudyError, match=r"disturbance\.vector = \[0\.1, 0\.0\]: allowed is a list of 3 finite"):
        parse_study(data, str(tmp_path / "s.toml"))
