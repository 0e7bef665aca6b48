"""Waypoint, CSV and Python references (``reference.kind = "waypoints" | "csv" | "python"``):
validation (one line, no user code run), the constant-speed C4 path and its largest
D-feasible speed, CSV smoothing, and a Python-function study against its Lissajous twin."""

import dataclasses
import math
import tomllib
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax import Circle, VehicleParams
from hovercraft_jax.mc import run_cell
from hovercraft_jax.mc.stats import quantile_order_ci
from hovercraft_jax.study import StudyError, load_study, parse_study, reference_from, run_cell_config
from hovercraft_jax.study.build import build_cell, cell_margin, check_references, fitted_speed, reference_note
from hovercraft_jax.study.trajectories import (
    as_ppoly,
    csv_path,
    module_file,
    path_speed_margin,
    waypoint_path,
)

STUDIES = Path(__file__).resolve().parents[2] / "studies"
WAYPOINTS = tomllib.loads((STUDIES / "waypoints.toml").read_text())["scenario"]["reference"]["points"]


def speed_deviation(spline, *, n: int = 20001) -> float:
    """``max | ||P'(s)|| - 1 |`` over ``n`` equally spaced parameters of a unit-speed path (in
    float64): the relative deviation from constant speed of ``P(v t)``, whatever ``v``."""
    s = np.linspace(float(spline.breaks[0]), float(spline.breaks[-1]), n)
    return float(np.max(np.abs(np.linalg.norm(as_ppoly(spline).derivative()(s), axis=-1) - 1.0)))


def _doc(reference: str, extra: str = "") -> dict:
    return tomllib.loads(f"[study]\nvehicles = 4\nduration = 20.0\ntransient = 10.0\n[scenario]\n{reference}\n{extra}")


def _error(doc: dict, path: str) -> str:
    with pytest.raises(StudyError) as exc:
        parse_study(doc, path)
    text = str(exc.value)
    assert "\n" not in text and text.startswith(f"{path}: ")
    return text


@pytest.mark.parametrize(
    ("reference", "expect"),
    [
        ('reference.kind = "waypoints"', "reference.points = []"),
        ('reference.kind = "waypoints"\nreference.points = [[0.0, 0.0], [1.0, 0.0]]', "at least 3 [x, y] pairs"),
        ('reference.kind = "waypoints"\nreference.points = [[0, 0], [1, 0], [1, 0]]', "consecutive points distinct"),
        ('reference.kind = "waypoints"\nreference.points = [[0, 0], [1, nan], [1, 1]]', "reference.points"),
        ('reference.kind = "circle"\nreference.fit_speed = true', "only with reference.kind = 'waypoints'"),
        ('reference.kind = "python"', "reference.function = ''"),
        ('reference.kind = "python"\nreference.function = "no colon"', "'module:attr'"),
        ('reference.kind = "csv"\nreference.file = "absent.csv"', "cannot read"),
        ('reference.kind = "spiral"', "one of 'circle', 'lissajous', 'waypoints', 'csv', 'python'"),
    ],
)
def test_reference_kinds_are_validated_in_one_line(tmp_path, reference, expect):
    assert expect in _error(_doc(reference), str(tmp_path / "s.toml"))


def test_validation_never_runs_user_code_and_a_failing_import_is_one_line(tmp_path):
    (tmp_path / "boom.py").write_text("raise RuntimeError('imported!')\n")
    (tmp_path / "three.py").write_text("import jax.numpy as jnp\ndef f(t):\n    return jnp.stack([t, t, t])\n")
    path = tmp_path / "s.toml"
    for spec, expect in [
        ("boom:f", "cannot import: RuntimeError: imported!"),
        ("absent_module_r13:f", "cannot import: ModuleNotFoundError"),
        ("three:g", "cannot import: AttributeError"),
        ("three:f", "returns shape (3,)"),
    ]:
        study = parse_study(_doc(f'reference.kind = "python"\nreference.function = "{spec}"'), str(path))  # no import
        with pytest.raises(StudyError) as exc:
            check_references(study)  # the cells are built: now the module is imported
        text = str(exc.value)
        assert "\n" not in text and text.startswith(f"{path.resolve()}: reference.function = '{spec}'"), text
        assert expect in text
    assert module_file("boom:f", tmp_path) == tmp_path / "boom.py"  # found without running it
    assert module_file("absent_module_r13:f", tmp_path) is None


def test_rounded_square_runs_at_constant_speed_through_its_waypoints():
    path = waypoint_path(WAYPOINTS, closed=True)
    length = float(path.breaks[-1])
    assert length == pytest.approx(8.0 + 2 * math.pi, rel=2e-3)  # 4 straight 2 m sides + a circle of 1 m
    assert speed_deviation(path) < 1e-7  # max | ||p'|| / v - 1 |, measured 2.3e-10
    # the path passes through every waypoint (to the interpolation error)
    s = np.linspace(0.0, length, 40001)
    dense = np.asarray(jax.vmap(path)(jnp.asarray(s)))
    gap = np.min(np.linalg.norm(dense[:, None, :] - np.asarray(WAYPOINTS)[None], axis=-1), axis=0)
    assert gap.max() < 1e-3
    # closed: after one lap at v = 0.4 m/s the reference is back at the start
    lap = type(path)(breaks=path.breaks, coefs=path.coefs, rate=0.4, closed=True)
    np.testing.assert_allclose(np.asarray(lap(jnp.asarray(length / 0.4))), np.asarray(WAYPOINTS[0]), atol=1e-9)


def test_csv_smoothing_recovers_a_circle_from_noisy_samples(tmp_path):
    R, v, sigma = 2.0, 0.5, 0.01
    T = 2 * math.pi * R / v
    t = np.linspace(0.0, T, 251)
    rng = np.random.default_rng(1)
    xy = np.c_[R * np.cos(v / R * t), R * np.sin(v / R * t)] + sigma * rng.standard_normal((len(t), 2))
    np.savetxt(tmp_path / "c.csv", np.c_[t, xy], delimiter=",", header="t,x,y", comments="")
    ref = csv_path(tmp_path / "c.csv", closed=True, smoothing=1.25 * sigma)
    ts = jnp.asarray(np.linspace(0.0, 2 * T, 801))  # two laps: the closed fit repeats
    circle = Circle(radius=R, speed=v)
    pos = np.abs(np.asarray(jax.vmap(ref)(ts)) - np.asarray(jax.vmap(circle)(ts))).max()
    vel = np.abs(np.asarray(jax.vmap(jax.jacfwd(ref))(ts)) - np.asarray(jax.vmap(jax.jacfwd(circle))(ts))).max()
    assert pos < sigma and vel < 0.02  # measured 0.0052 m, 0.0075 m/s


@pytest.mark.slow
def test_python_ellipse_study_matches_its_lissajous_twin():
    """Pre-registered: same seed, 64 vehicles, 20 s ([quick] of studies/ellipse.toml); each
    study's p50 and p90 of the ultimate bound inside the other's 95 % order-statistic interval."""
    ellipse = load_study(STUDIES / "ellipse.toml", quick=True)
    doc = tomllib.loads((STUDIES / "ellipse.toml").read_text())
    ref = doc["scenario"]["reference"]
    ref.clear()
    ref.update(kind="lissajous", ax=2.0, ay=1.0, wx=0.25, wy=0.25, px=math.pi / 2, py=0.0)
    twin = parse_study(doc, "twin.toml", quick=True)
    assert ellipse.settings == twin.settings
    ult = [run_cell_config(st, 0, st.cells()[0])["ult"] for st in (ellipse, twin)]
    # the Monte Carlo engine takes the plain function itself (a tuple return): the same numbers
    cfg, s = ellipse.cells()[0], ellipse.settings
    raw = dataclasses.replace(build_cell(cfg, s), reference=reference_from(cfg).fn)
    same = run_cell(raw, seed=s.seed, cell_index=0, vehicles=s.vehicles, chunk=s.chunk)
    np.testing.assert_array_equal(same["ult"], ult[0])
    for q in (0.5, 0.9):
        for a, b in ((0, 1), (1, 0)):
            low, high = quantile_order_ci(ult[b], q, conf=0.95)
            assert low <= np.quantile(ult[a], q) <= high


def test_the_waypoint_study_reports_its_fitted_speed_the_edge_of_d_feasibility():
    study = load_study(STUDIES / "waypoints.toml", quick=True)
    cfg = study.cells()[0]
    assert reference_from(cfg).rate == pytest.approx(0.2)
    v = fitted_speed(cfg)
    assert 0.3 < v < 0.8  # measured 0.528 m/s
    note = reference_note(cfg)
    assert note is not None and f"every speed in (0, {v:.4g}] m/s is D-feasible" in note
    # every slower speed is D-feasible, 0.1 % faster is not (the fit's tolerance is 1e-4)
    path = waypoint_path(WAYPOINTS, closed=True)
    margins = path_speed_margin(path, VehicleParams(), [*np.linspace(0.02, v, 15), v * 1.001])
    assert np.all(margins[:-1] > 0) and margins[-1] <= 0
    # fit_speed: the cell runs at the fitted speed, D-feasible on the study's own horizon grid
    points = "reference.points = " + repr(WAYPOINTS)
    fit = parse_study(_doc(f'reference.kind = "waypoints"\nreference.fit_speed = true\n{points}'), "fit.toml")
    cfg = fit.cells()[0]
    assert reference_from(cfg).rate == fitted_speed(cfg) == pytest.approx(0.5276, abs=1e-3)
    assert 0 < cell_margin(cfg, fit.settings) < 0.01
    text = _error(
        _doc(f'reference.kind = "waypoints"\nreference.fit_speed = true\nreference.speed = 0.3\n{points}'), "f.toml"
    )
    assert "scenario.reference.speed: allowed is no reference.speed with reference.fit_speed = true" in text


def test_an_open_path_must_last_the_run():
    ref = 'reference.kind = "waypoints"\nreference.closed = false\nreference.points = [[0, 0], [1, 0.5], [2, 0]]'
    study = parse_study(_doc(ref), "open.toml")  # 2.3 m at 0.5 m/s: 4.6 s < 20 s
    assert speed_deviation(waypoint_path([[0, 0], [1, 0.5], [2, 0]], closed=False)) < 1e-4  # measured 2.9e-6
    with pytest.raises(StudyError, match=r"open.toml: reference.closed = false: the open path takes 4.\d+ s"):
        check_references(study)
