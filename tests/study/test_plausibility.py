"""Plausibility warnings of a study (one line each, on stderr): position noise above 1/4 of the
reference's smallest extent, and a disturbance the fans cannot reject (above U1 = F_fwd/m, or
U2 for dtheta).  Allowed, so the command runs on; every command that checks a study's
references (``check_references``) shows them."""

import math
import subprocess
import sys
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest

from hovercraft_jax.study import load_study, parse_study, reference_from
from hovercraft_jax.study.build import (
    NOISE_EXTENT_FRACTION,
    StudyWarning,
    check_references,
    plausibility_warnings,
    reference_extent,
)
from hovercraft_jax.study.trajectories import as_ppoly, waypoint_path

STUDIES = Path(__file__).resolve().parents[2] / "studies"
CIRCLE = 'reference.kind = "circle"\nreference.radius = 2.0\n'


def _study_text(scenario: str, sweep: str = "") -> str:
    text = f"[study]\nvehicles = 4\nduration = 20.0\ntransient = 10.0\n[scenario]\n{scenario}\n"
    return text + (f"[sweep]\n{sweep}\n" if sweep else "")


def _parse(scenario: str, sweep: str = "", path: str = "s.toml"):
    return parse_study(tomllib.loads(_study_text(scenario, sweep)), path)


@pytest.mark.slow
def test_metres_of_noise_on_a_2_m_circle_warn_in_one_line_in_a_fresh_float32_process(tmp_path):
    (tmp_path / "x.toml").write_text(_study_text(CIRCLE + "noise.level = 5\ndisturbance.level = 0.6"))
    (tmp_path / "ok.toml").write_text(_study_text(CIRCLE + "noise.level = 0.05\ndisturbance.level = 0.05"))
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "hovercraft_jax.cli", "feasibility", "--study", name],
            cwd=tmp_path,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name in ("x.toml", "ok.toml")
    ]
    (out, bad), (_, good) = (p.communicate(timeout=300) for p in procs)
    assert [p.returncode for p in procs] == [0, 0], bad + good  # allowed: the command runs on
    # feasibility's own text: the 2 m circle at the default 0.5 m/s, a lap of 8 pi s
    assert "path speed           mean 0.5 m/s, peak 0.5 m/s  (over one period, 25.13 s)" in out.splitlines()
    lines = bad.splitlines()
    assert lines[0].startswith("warning: x.toml: noise.level = 5: position noise exceeds 1/4 of the reference's ")
    assert "smallest extent (2 m: half the smaller side of its bounding box" in lines[0]
    assert lines[0].endswith("5 m of noise on a 2 m path; allowed, but check the units")
    assert lines[1].startswith("warning: x.toml: disturbance.level = 0.6: dx, dy up to 0.6 m/s^2 exceed U1 = ")
    assert "F_fwd/m = 0.5 m/s^2" in lines[1] and "the fans cannot reject it" in lines[1]  # 0.4 N / 0.8 kg
    assert len(lines) == 2 and "warning" not in good and "Traceback" not in bad + good


def test_the_extent_is_half_the_smaller_side_of_the_bounding_box():
    circle = _parse(CIRCLE).cells()[0]
    assert reference_extent(reference_from(circle), 20.0) == 2.0  # the radius
    eight = _parse('reference.kind = "lissajous"\nreference.ax = 2.0\nreference.ay = 0.5').cells()[0]
    assert reference_extent(reference_from(eight), 80.0) == 0.5  # min(ax, ay)
    # any other path: sampled on the horizon grid (80 s at 0.5 m/s, 2.5 laps of this 16 m loop);
    # the truth is its curve's bounding box from 200001 points of one lap (SciPy, float64)
    points = [[-3.0, -1.0], [0.0, -1.2], [3.0, -1.0], [3.0, 1.0], [0.0, 1.2], [-3.0, 1.0]]
    path = _parse(f'reference.kind = "waypoints"\nreference.points = {points}').cells()[0]
    curve = waypoint_path(points, closed=True)
    dense = as_ppoly(curve)(np.linspace(0.0, float(curve.breaks[-1]), 200001))
    want = 0.5 * float(np.min(np.ptp(dense, axis=0)))
    assert 1.2 < want < 1.5  # the quintic swings out past the points [-1.2, 1.2]
    assert reference_extent(reference_from(path), 80.0) == pytest.approx(want, abs=1e-4)


def test_the_noise_rule_fires_just_above_a_quarter_of_the_extent_and_names_the_first_cell():
    # figure-eight of ay = 1 m (extent 1 m): amplitude 0.25 m is the edge; weights scale the level
    eight = 'reference.kind = "lissajous"\nnoise.weights = [0.5, 0.5, 1.0, 0.0, 0.0, 0.0]'
    assert NOISE_EXTENT_FRACTION == 0.25
    assert plausibility_warnings(_parse(eight + "\nnoise.level = 0.5")) == []  # 0.25 m: not above the edge
    study = _parse(eight, '"noise.level" = [0.1, 0.49, 0.52, 0.6]')
    (line,) = plausibility_warnings(study)
    assert line.startswith("s.toml: noise.level = 0.52 (x noise.weights 0.5: 0.26 m) in cell 2 (noise.level = 0.52)")
    assert " and 1 other cell: " in line and "0.26 m of noise on a 1 m path" in line


def test_a_disturbance_above_what_the_fans_make_warns():
    # a plant of 1.6 kg with 0.4 N fans: U1 = 0.25 m/s^2, while the controller's model keeps 0.5
    plant = CIRCLE + "plant.m = 1.6\n"
    assert plausibility_warnings(_parse(plant + "disturbance.level = 0.24")) == []
    (line,) = plausibility_warnings(_parse(plant + "disturbance.level = 0.26"))
    assert "dx, dy up to 0.26 m/s^2 exceed U1 = F_fwd/m = 0.25 m/s^2 (the nominal plant)" in line
    # the yaw part against U2 = min(F_fwd, F_rev) l / J of the default vehicle (docs/model.md: 3.33 rad/s^2)
    u2 = 0.4 * 0.075 / 0.009
    yaw = "disturbance.weights = [0.0, 0.0, 100.0]\n"
    assert plausibility_warnings(_parse(CIRCLE + yaw + f"disturbance.level = {0.99 * u2 / 100}")) == []
    (line,) = plausibility_warnings(_parse(CIRCLE + yaw + f"disturbance.level = {1.01 * u2 / 100}"))
    assert f"dtheta up to {1.01 * u2:.3g} rad/s^2 exceeds U2 = min(F_fwd, F_rev) l/J = {u2:.3g} rad/s^2" in line
    # no disturbance model: no disturbance at all, whatever its level
    assert plausibility_warnings(_parse(CIRCLE + 'disturbance.model = "none"\ndisturbance.level = 3.0')) == []
    # a pinned vector adds its planar norm (a 0.15-0.2-0.25 triangle) and |dtheta| to the drawn level
    pinned = plant + "disturbance.vector = [0.15, 0.2, 0.0]\n"
    assert plausibility_warnings(_parse(pinned + "disturbance.level = 0.0")) == []
    (line,) = plausibility_warnings(_parse(pinned + "disturbance.level = 0.01"))
    assert "dx, dy up to 0.26 m/s^2 exceed U1" in line and "with disturbance.vector = [0.15, 0.2, 0.0]" in line
    (line,) = plausibility_warnings(_parse(CIRCLE + 'disturbance.model = "none"\ndisturbance.vector = [0, 0, 4.0]'))
    assert "dtheta up to 4 rad/s^2 exceeds U2" in line


def test_check_references_warns_each_line_as_a_study_warning():
    study = _parse(CIRCLE + "level = 0.6", path="w.toml")
    with pytest.warns(StudyWarning) as got:
        check_references(study)
    assert [str(w.message).split(": ")[1] for w in got] == ["level = 0.6", "level = 0.6"]  # noise, disturbance
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_references(_parse(CIRCLE + "level = 0.05"))  # a sane study: no warning at all
    assert math.isfinite(check_references(_parse(CIRCLE))[0])


def test_the_committed_studies_warn_only_where_they_sweep_past_the_breakdown():
    """noise.toml sweeps the level to 0.3 on a 1 m circle and theorem6/smallness.toml to 0.7 (past
    U1 = 0.5 m/s^2, the breakdown its claim predicts): both on purpose; every other study is quiet
    (at the edge, smallness.toml's 0.25 m on a 1 m circle and 0.5 m on 2 m, not above it)."""
    warned = {}
    for path in sorted(STUDIES.rglob("*.toml")):
        for quick in (False, True):
            study = load_study(path, quick=quick)
            for line in plausibility_warnings(study):
                warned.setdefault(str(path.relative_to(STUDIES)), []).append(line.split(": ", 2)[1])
    assert warned == {
        "noise.toml": ["level = 0.3 in cell 27 (level = 0.3, reference.radius = 1.0)"],
        "theorem6/smallness.toml": [
            "level = 0.3 in cell 15 (level = 0.3, reference.radius = 1.0) and 10 other cells",
            "level = 0.55 in cell 30 (level = 0.55, reference.radius = 1.0) and 8 other cells",
        ],
    }
