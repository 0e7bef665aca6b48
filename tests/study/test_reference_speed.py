"""``reference.speed`` is the mean speed over one period of every periodic reference: a circle's
and a waypoint path's speed, a Lissajous's (``wx : wy`` kept), a closed CSV path's (its time
axis rescaled); refused for a kind without a period; unset, every reference is built as before."""

import math
import tomllib

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import quad

from hovercraft_jax import Lissajous
from hovercraft_jax.study import StudyError, parse_study, reference_from


def _doc(scenario: str, sweep: str = "") -> dict:
    text = f"[study]\nvehicles = 4\nduration = 20.0\ntransient = 10.0\n[scenario]\n{scenario}\n"
    return tomllib.loads(text + (f"[sweep]\n{sweep}\n" if sweep else ""))


def _mean_speed(ref: Lissajous, period: float) -> float:
    """(1/T) int_0^T ||p'|| dt of the closed-form derivative by adaptive quadrature (SciPy)."""

    def speed(t: float) -> float:
        return math.hypot(
            ref.ax * ref.wx * math.cos(ref.wx * t + ref.px), ref.ay * ref.wy * math.cos(ref.wy * t + ref.py)
        )

    return quad(speed, 0.0, period, limit=500, epsabs=1e-13, epsrel=1e-13)[0] / period


FIGURE_EIGHT = (
    'reference.kind = "lissajous"\nreference.ax = 1.5\nreference.ay = 0.75\nreference.wx = 0.3\nreference.wy = 0.6'
)


def test_a_swept_lissajous_speed_keeps_the_figure_eight():
    study = parse_study(_doc(FIGURE_EIGHT + "\nreference.py = 0.4", '"reference.speed" = [0.2, 0.35, 0.5]'), "s.toml")
    for speed, cfg in zip([0.2, 0.35, 0.5], study.cells(), strict=True):
        ref = reference_from(cfg)
        assert ref.wx / ref.wy == pytest.approx(0.5, rel=1e-15)  # the shape: one x oscillation per two in y
        assert (ref.ax, ref.ay, ref.px, ref.py) == (1.5, 0.75, 0.0, 0.4)
        assert _mean_speed(ref, 2 * math.pi / ref.wx) == pytest.approx(speed, rel=1e-9)


def test_without_reference_speed_the_references_are_built_as_given():
    cfg = parse_study(_doc(FIGURE_EIGHT), "s.toml").cells()[0]
    assert cfg.reference.speed is None
    assert reference_from(cfg) == Lissajous(ax=1.5, ay=0.75, wx=0.3, wy=0.6)  # the study's own rates, exactly
    circle = parse_study(_doc('reference.kind = "circle"'), "c.toml").cells()[0]
    assert circle.reference.speed == 0.5 and reference_from(circle).speed == 0.5  # the circle's default


def _circle_csv(path, *, lap: float, laps: float = 1.0) -> None:
    """Samples of a circle of radius 1 m, one lap in ``lap`` seconds, over ``laps`` laps."""
    t = np.linspace(0.0, lap * laps, int(200 * laps) + 1)
    a = 2 * math.pi * t / lap
    np.savetxt(path, np.c_[t, np.cos(a), np.sin(a)], delimiter=",", header="t,x,y", comments="")


def test_a_closed_csv_path_runs_its_lap_at_the_asked_mean_speed(tmp_path):
    _circle_csv(tmp_path / "c.csv", lap=10.0)  # 2 pi m in 10 s: 0.628 m/s as recorded
    doc = _doc('reference.kind = "csv"\nreference.file = "c.csv"\nreference.speed = 0.4')
    ref = reference_from(parse_study(doc, str(tmp_path / "s.toml")).cells()[0])
    lap_time = 10.0 / ref.rate
    p = np.asarray(jax.vmap(ref)(jnp.asarray(np.linspace(0.0, lap_time, 20001))))
    length = np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))  # the polyline of one lap
    assert length / lap_time == pytest.approx(0.4, rel=1e-6)
    assert length == pytest.approx(2 * math.pi, rel=1e-5)  # the same curve
    np.testing.assert_allclose(np.asarray(ref(jnp.zeros(()))), [1.0, 0.0], atol=1e-9)  # from the same start
    unset = reference_from(
        parse_study(_doc('reference.kind = "csv"\nreference.file = "c.csv"'), str(tmp_path / "u.toml")).cells()[0]
    )
    assert unset.rate == 1.0  # the file's own times


@pytest.mark.parametrize(
    ("scenario", "expect"),
    [
        (
            'reference.kind = "csv"\nreference.file = "c.csv"\nreference.closed = false',
            "scenario.reference.speed = 0.4: allowed is no reference.speed with an open CSV path",
        ),
        (
            'reference.kind = "python"\nreference.function = "m:f"',
            "scenario.reference.speed = 0.4: allowed is no reference.speed with reference.kind = 'python'",
        ),
        (
            'reference.kind = "lissajous"\nreference.wx = 0.25\nreference.wy = 0.35355339',
            "reference.wx : reference.wy = 0.25 : 0.35355339; allowed is a ratio p : q of integers up to 64",
        ),
    ],
)
def test_reference_speed_is_refused_for_a_reference_without_a_period(tmp_path, scenario, expect):
    _circle_csv(tmp_path / "c.csv", lap=10.0, laps=3.0)  # open: 30 s, longer than the run
    path = str(tmp_path / "s.toml")
    with pytest.raises(StudyError) as exc:
        parse_study(_doc(scenario + "\nreference.speed = 0.4"), path)
    text = str(exc.value)
    assert "\n" not in text and text.startswith(f"{path}: ") and expect in text
    parse_study(_doc(scenario), path)  # without the speed: accepted
