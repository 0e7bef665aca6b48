"""Figures fit for a paper: human axis labels with units from the schema's one table, a zipped
sweep drawn as one curve against its first axis with the other axes annotated, band panels whose
comparison lines (the other panels' medians) are named, plain log tick labels, and no text running into another
panel; ``plot sweep`` redraws a sweep folder's figures from its files."""

from __future__ import annotations

import csv
import itertools
import subprocess
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest

from hovercraft_jax.cli import main
from hovercraft_jax.figures import common
from hovercraft_jax.study.schema import LABELS, axis_label, value_label

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def drawn(monkeypatch):
    """The figures drawn during the test (``save`` closes them: kept open here)."""
    common.use_agg()
    figs = []
    monkeypatch.setattr(plt, "close", lambda fig=None: figs.append(fig))
    yield figs
    monkeypatch.undo()
    plt.close("all")


def _tick_labels(axis):
    """The tick labels drawn on ``axis``: visible, not empty, at a tick inside the view limits."""
    lo, hi = sorted(axis.get_view_interval())
    span = (hi - lo) * 1e-9
    ticks = axis.get_major_ticks() + axis.get_minor_ticks()
    return [
        t.label1
        for t in ticks
        if lo - span <= t.get_loc() <= hi + span and t.label1.get_visible() and t.label1.get_text().strip()
    ]


def _texts(fig):
    """(axes, artist) of every drawn text of every axes: axis labels, title, tick labels."""
    fig.canvas.draw()
    out = []
    for ax in fig.axes:
        if not ax.axison:
            continue
        items = [ax.xaxis.label, ax.yaxis.label, ax.title, *_tick_labels(ax.xaxis), *_tick_labels(ax.yaxis)]
        out += [(ax, t) for t in items if t.get_visible() and t.get_text().strip()]
    return out


def _overlapping_text(fig):
    """Pairs of texts of different panels that overlap, and texts that run into another panel."""
    renderer = fig.canvas.get_renderer()
    texts = [(ax, t, t.get_window_extent(renderer)) for ax, t in _texts(fig)]
    bad = []
    for (a1, t1, b1), (a2, t2, b2) in itertools.combinations(texts, 2):
        if a1 is not a2 and b1.overlaps(b2):
            bad.append((t1.get_text(), t2.get_text()))
    for ax, t, b in texts:
        for other in fig.axes:
            if other is not ax and other.axison and b.overlaps(other.get_window_extent(renderer)):
                bad.append((t.get_text(), other.get_title() or "a panel"))
    return bad


def test_axis_labels_come_from_the_one_table():
    assert axis_label("reference.radius") == "radius R [m]"
    assert axis_label("gains.lam") == "position gain λ [1/s]"
    assert value_label("reference.radius", 1.0) == "radius R = 1 m"
    # not in the table: the field's doc gives name and unit; no field: the name as it is
    assert "plant.m" not in LABELS and axis_label("plant.m") == "true plant mass [kg]"
    assert axis_label("ultimate_p99") == "ultimate_p99"
    for name, (head, unit) in LABELS.items():
        assert "." not in head.split(" (")[0], f"{name}: the label is a dotted name"
        assert axis_label(name) == (f"{head} [{unit}]" if unit else head)


def test_a_zipped_sweep_is_one_curve_with_its_other_axis_annotated(drawn, tmp_path):
    # three one-point families (a zip of wx with wy), given out of x order
    xs = {"wy = 0.5": np.asarray([0.25]), "wy = 0.4": np.asarray([0.2]), "wy = 0.6": np.asarray([0.3])}
    p50 = {"wy = 0.5": 0.4, "wy = 0.4": 0.15, "wy = 0.6": 0.87}
    series = {
        k: {"p50": np.asarray([v]), "p90": np.asarray([1.1 * v]), "max": np.asarray([1.2 * v])} for k, v in p50.items()
    }
    margin = {"wy = 0.5": np.asarray([-0.2]), "wy = 0.4": np.asarray([0.1]), "wy = 0.6": np.asarray([-0.5])}
    common.ultimate_vs_axis(
        common.BoundCurves(np.asarray([0.3]), series, xlabel="x rate ω_x [rad/s]", xs=xs, margin=margin),
        tmp_path / "z.png",
    )
    ax, axm = drawn[-1].axes
    line = next(l for l in ax.lines if l.get_label() == "p50")
    np.testing.assert_array_equal(line.get_xdata(), [0.2, 0.25, 0.3])
    np.testing.assert_array_equal(line.get_ydata(), [0.15, 0.4, 0.87])
    notes = sorted(t.get_text() for t in ax.texts)
    assert notes == ["wy = 0.4", "wy = 0.5", "wy = 0.6"]
    np.testing.assert_array_equal(axm.lines[0].get_ydata(), [0.1, -0.2, -0.5])
    assert len([l for l in ax.lines if l.get_label().startswith("p50")]) == 1
    assert _overlapping_text(drawn[-1]) == []


def test_bands_name_the_other_panels_medians_and_use_plain_ticks(drawn, tmp_path):
    rng = np.random.default_rng(1)
    t = np.arange(100) * 0.2
    labels = ["radius R = 0.8 m", "radius R = 1 m", "radius R = 4 m"]
    traces = {k: rng.uniform(0.02, 0.5, (30, 100)) for k in labels}
    common.error_bands(t, traces, tmp_path / "b.png", title="bands")
    fig = drawn[-1]
    fig.canvas.draw()
    for ax, label in zip(fig.axes, labels, strict=True):
        names = ax.get_legend_handles_labels()[1]
        assert f"median, {label}" in names
        assert sorted(n for n in names if n.startswith("median, ") and n != f"median, {label}") == sorted(
            f"median, {o}" for o in labels if o != label
        )
        shown = [x.get_text() for x in _tick_labels(ax.yaxis)]
        # plain numbers (a "3×10⁻¹" label is mathtext, which float() refuses), a decade's 2, 3, 5 among them
        assert shown and all(float(s) > 0 for s in shown), shown
        assert {"0.1", "0.2", "0.3"} <= set(shown), shown
    assert _overlapping_text(fig) == []


def test_sample_paths_and_bound_figure_have_no_overlapping_text(drawn, tmp_path):
    rng = np.random.default_rng(2)
    paths = {
        f"radius R = {r} m": (rng.normal(size=(3, 40, 2)) * r, rng.normal(size=(40, 2)) * r) for r in (0.8, 1, 2, 4)
    }
    common.sample_paths(paths, tmp_path / "p.png", title="paths")
    assert _overlapping_text(drawn[-1]) == []
    x = np.asarray([0.8, 1.0, 2.0, 4.0])
    q = {"p50": x * 0 + 0.13, "p90": x * 0 + 0.15, "max": x * 0 + 0.17}
    common.ultimate_vs_axis(
        common.BoundCurves(x, {"": q}, xlabel=axis_label("reference.radius"), margin={"": x - 0.9}, log_y=True),
        tmp_path / "u.png",
    )
    assert _overlapping_text(drawn[-1]) == []
    assert drawn[-1].axes[1].get_xlabel() == "radius R [m]"


def test_plot_sweep_redraws_from_the_folders_files(drawn, tmp_path, capsys):
    folder = ROOT / "results" / "noise"  # no band or path cell: nothing is simulated
    assert main(["plot", "sweep", str(folder), "--into", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["noise_ultimate.png"]
    with open(folder / "summary.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    ax = drawn[-1].axes[0]
    x_name = next(iter(rows[0]))
    assert ax.get_xlabel() == axis_label(x_name) or drawn[-1].axes[-1].get_xlabel() == axis_label(x_name)
    got = sorted(
        (float(x), float(y)) for line in ax.lines if line.get_label().startswith("p50") for x, y in line.get_xydata()
    )
    assert got == sorted((float(r[x_name]), float(r["ultimate_p50"])) for r in rows)
    assert main(["plot", "sweep", str(ROOT / "results" / "tail")]) == 2
    assert "allowed is a sweep's output folder" in capsys.readouterr().err


@pytest.mark.slow
def test_plot_sweep_in_a_fresh_process_redraws_bands_and_paths(tmp_path):
    """The command in its default mode (float32, the study's keys): the radius sweep's three figures."""
    cmd = [
        sys.executable,
        "-m",
        "hovercraft_jax.cli",
        "plot",
        "sweep",
        str(ROOT / "results" / "radius"),
        "--into",
        str(tmp_path),
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["radius_bands.png", "radius_paths.png", "radius_ultimate.png"]
