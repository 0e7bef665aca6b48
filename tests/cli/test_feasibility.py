"""``hovercraft-mc feasibility``: the margins of a circle as JSON (the document's keys in their
order), and the path's mean and peak speed in a fresh process in the default float32 mode."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import quad

from hovercraft_jax.cli import main


def test_feasibility_json(capsys):
    assert main(["feasibility", "--radius", "0.8", "--speed", "0.5", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["d_feasible"] and 0 < res["d_feasibility_margin"] < 0.05
    # the document as the command has always printed it: the circle, the margins, the speeds
    assert list(res) == [
        "radius",
        "speed",
        "d_feasibility_margin",
        "feasibility_margin",
        "d_feasible",
        "feasible",
        "mean_speed",
        "peak_speed",
        "speed_span",
        "periodic",
    ]
    assert (res["radius"], res["speed"]) == (0.8, 0.5)
    assert main(["feasibility", "--radius", "0.5", "--speed", "0.5", "--json"]) == 0
    assert not json.loads(capsys.readouterr().out)["d_feasible"]


def _fresh(*argv: str) -> subprocess.Popen:
    """``hovercraft-mc ARGV`` in a fresh process, in its default float32 mode (as a user runs it)."""
    cmd = [sys.executable, "-m", "hovercraft_jax.cli", *argv]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _figure_eight_peak(ax: float, ay: float, wx: float, wy: float) -> float:
    """The largest ||p'|| of x = ax sin(wx t), y = ay sin(wy t) (wy = 2 wx) on a fine grid."""
    t = np.linspace(0.0, 2 * math.pi / wx, 200001)
    return float(np.max(np.hypot(ax * wx * np.cos(wx * t), ay * wy * np.cos(wy * t))))


@pytest.mark.slow
def test_feasibility_prints_the_mean_and_peak_speed_in_float32(tmp_path):
    # (the text form's line: tests/study/test_plausibility.py, whose fresh process prints it)
    study = tmp_path / "eight.toml"
    study.write_text(
        "[study]\nvehicles = 4\nduration = 20.0\ntransient = 10.0\n[scenario]\n"
        'reference.kind = "lissajous"\nreference.speed = 0.4\n'
    )
    procs = [
        _fresh("feasibility", "--radius", "2", "--speed", "0.5", "--json"),
        _fresh("feasibility", "--study", str(study), "--json"),
    ]
    (circle, err0), (eight, err1) = (p.communicate(timeout=300) for p in procs)
    assert [p.returncode for p in procs] == [0, 0], err0 + err1
    circle, eight = json.loads(circle), json.loads(eight)
    assert [eight[k] for k in ("study", "cell", "horizon", "for")] == [str(study), 0, 20.0, "vehicle"]
    assert circle["mean_speed"] == pytest.approx(0.5, rel=1e-5) and circle["peak_speed"] == pytest.approx(0.5, rel=1e-5)
    assert circle["periodic"] and circle["speed_span"] == pytest.approx(2 * math.pi * 2 / 0.5, rel=1e-12)
    # the default figure-eight (ax, ay = 2, 1 m; wx : wy = 1 : 2) scaled to a mean of 0.4 m/s
    assert eight["periodic"] and eight["mean_speed"] == pytest.approx(0.4, rel=1e-5)
    mean = quad(lambda t: math.hypot(0.5 * math.cos(0.25 * t), 0.5 * math.cos(0.5 * t)), 0.0, 8 * math.pi)[0] / (
        8 * math.pi
    )
    c = 0.4 / mean  # the common factor of wx and wy (SciPy's quadrature: mean 0.4852 m/s before)
    assert eight["speed_span"] == pytest.approx(8 * math.pi / c, rel=1e-9)
    assert eight["peak_speed"] == pytest.approx(_figure_eight_peak(2.0, 1.0, 0.25 * c, 0.5 * c), rel=1e-4)
