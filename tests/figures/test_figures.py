"""Figures (data in, PNG out): every panel has labelled axes, the bound plot shades cells that
are not D-feasible and shows the margin on its own panel, fan plots have a zoomed window,
bands are small multiples, and importing the figures leaves matplotlib's backend alone."""

import os
import subprocess
import sys

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.patches import Polygon, Rectangle

from hovercraft_jax.analyses.worstcase.run_figure_data import MethodsPanelData, SearchPanelData, WorstCaseFigureData
from hovercraft_jax.figures import common, compare, general, runs, sensitivity, theorem6, worstcase
from hovercraft_jax.figures import sweep as sweep_figures
from hovercraft_jax.study import UltimateSeries


@pytest.fixture
def drawn(monkeypatch):
    """The figures drawn during the test (``save`` closes them: kept open here)."""
    common.use_agg()
    figs = []
    monkeypatch.setattr(plt, "close", lambda fig=None: figs.append(fig))
    yield figs
    monkeypatch.undo()
    plt.close("all")


def _assert_labelled(fig):
    axes = [ax for ax in fig.axes if ax.axison and (ax.lines or ax.collections or ax.patches)]
    assert axes
    for ax in axes:
        assert ax.get_ylabel().strip(), f"panel {ax.get_title()!r} has no y label"
        siblings = ax.get_shared_x_axes().get_siblings(ax)
        assert any(s.get_xlabel().strip() for s in siblings), f"panel {ax.get_title()!r} has no x label"
    positions = [tuple(np.round(ax.get_position().bounds, 3)) for ax in axes]
    assert len(set(positions)) == len(positions), "a twin axis (two scales on one panel)"


def _run(n=2001, Ts=0.04):
    t = np.arange(n, dtype=np.float32) * np.float32(Ts)
    r = {"t": t, "x_ref": 2 * np.cos(t / 4), "y_ref": 2 * np.sin(t / 4)}
    r |= {"x": r["x_ref"] + 0.01, "y": r["y_ref"], "theta": t / 4, "theta_d": t / 4 + 0.01}
    r |= {"vx": -np.sin(t / 4) / 2, "vy": np.cos(t / 4) / 2, "omega": np.full(n, 0.25)}
    r |= {"vx_ref": r["vx"], "vy_ref": r["vy"]}
    sign = np.sign(np.sin(7 * t))
    return r | {"Fs": 0.4 * sign, "Fp": -0.4 * sign}


def test_single_run_figures_are_labelled_and_the_fan_plot_has_a_zoom(drawn, tmp_path):
    paths = runs.single_run_figures(_run(), tmp_path, title="(test)")
    assert [p.name for p in paths] == ["path.png", "position.png", "velocities.png", "orientation.png", "fans.png"]
    for fig in drawn:
        _assert_labelled(fig)
    fans = drawn[-1]
    spans = sorted(ax.get_xlim()[1] - ax.get_xlim()[0] for ax in fans.axes)
    assert spans[0] < 5 < 70 < spans[-1]  # a 4 s window beside the 80 s run


def test_bound_plot_shades_non_d_feasible_cells_and_has_a_margin_panel(drawn, tmp_path):
    x = np.asarray([0.6, 0.8, 1.0, 2.0])
    q = {"p50": np.asarray([0.3, 0.2, 0.15, 0.1]), "p90": np.asarray([0.4, 0.25, 0.2, 0.15])}
    q["max"] = q["p90"] + 0.05
    margin = {"": np.asarray([-0.1, 0.0, 0.05, 0.2])}
    common.ultimate_vs_axis(
        common.BoundCurves(x, {"": q}, xlabel="reference.radius [m]", margin=margin), tmp_path / "u.png"
    )
    (fig,) = drawn
    _assert_labelled(fig)
    assert len(fig.axes) == 2 and "margin" in fig.axes[1].get_ylabel()
    shaded = [p for p in fig.axes[0].patches if isinstance(p, (Rectangle, Polygon))]
    assert len(shaded) == 2  # margins -0.1 and 0.0: not D-feasible
    lo, hi = shaded[0].get_window_extent(), shaded[1].get_window_extent()
    assert lo.x1 <= hi.x0 + 1 and fig.axes[0].get_legend() is not None
    # several families with different margins: each family's band is shaded
    common.ultimate_vs_axis(
        common.BoundCurves(x, {"a": q, "b": q}, xlabel="x [m]", margin={"a": margin[""], "b": -margin[""]}),
        tmp_path / "v.png",
    )
    labels = [t.get_text() for t in drawn[-1].axes[0].get_legend().get_texts()]
    assert sum("not D-feasible" in t for t in labels) == 2


def _band_y(ax):
    """The y range of each shaded band (fill_between) on ``ax``, in drawing order."""
    out = []
    for coll in ax.collections:
        verts = np.concatenate([p.vertices for p in coll.get_paths()]) if coll.get_paths() else np.empty((0, 2))
        if len(verts):
            out.append((float(verts[:, 1].min()), float(verts[:, 1].max())))
    return out


def test_sweep_bound_figure_draws_the_p50_and_p90_intervals(drawn, tmp_path):
    x = np.asarray([1.0, 2.0, 4.0])
    q = {"p50": np.asarray([0.2, 0.15, 0.1]), "p90": np.asarray([0.3, 0.2, 0.15]), "max": np.asarray([0.5, 0.3, 0.2])}
    ci = {
        "p50": (np.asarray([0.18, 0.14, 0.09]), np.asarray([0.22, 0.16, 0.11])),
        "p90": (np.asarray([0.27, 0.19, np.nan]), np.asarray([0.33, 0.21, np.nan])),  # NaN: too few vehicles
    }
    u = UltimateSeries(
        x=x,
        xlabel="reference.radius [m]",
        xs={"": x},
        series={"": q},
        margin=None,
        diverged={"": np.zeros(3)},
        log_x=False,
        log_y=False,
        breakdown=None,
        ci={"": ci},
    )
    data = type("Data", (), {"name": "t", "vehicles": 9, "ultimate": u, "trace_t": None, "traces": {}, "paths": {}})
    (path,) = sweep_figures.study_figures(data, tmp_path)
    assert path.name == "t_ultimate.png" and path.stat().st_size > 0
    (fig,) = drawn
    _assert_labelled(fig)
    ax = fig.axes[0]
    assert _band_y(ax) == [(0.09, 0.22), (0.19, 0.33)]  # p50 band, then p90 band (its NaN cell left out)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "p50 95 % CI (shaded)" in labels and "p90 95 % CI (shaded)" in labels
    # without intervals (e.g. an older UltimateSeries): no band
    common.ultimate_vs_axis(common.BoundCurves(x, {"": q}, xlabel="x [m]"), tmp_path / "n.png")
    assert _band_y(drawn[-1].axes[0]) == []


def test_bands_are_small_multiples_and_paths_are_labelled(drawn, tmp_path):
    rng = np.random.default_rng(0)
    t = np.arange(50) * 0.2
    traces = {f"R = {r}": rng.uniform(0.01, 0.5, (20, 50)) for r in (1, 2, 4)}
    common.error_bands(t, traces, tmp_path / "b.png")
    paths = {f"R = {r}": (rng.normal(size=(3, 40, 2)), rng.normal(size=(40, 2))) for r in (1, 2)}
    common.sample_paths(paths, tmp_path / "p.png")
    bands, sample = drawn
    assert len([ax for ax in bands.axes if ax.axison]) == 3
    for fig in drawn:
        _assert_labelled(fig)


def test_other_figures_are_labelled(drawn, tmp_path):
    x = np.asarray([0.01, 0.1, 0.2])
    fam = {"x": x, "p50": x, "p90": 2 * x, "max": 3 * x}
    compare.compare_figure({"a": fam, "b": fam}, tmp_path / "c.png", xlabel="level a")
    sq = (np.asarray([0.0, 1.0, 0.0, -1.0, 0.0]), np.asarray([1.0, 0.0, -1.0, 0.0, 1.0]))
    general.reference_input_path({"eight": sq}, {"feasible": sq, "d_feasible": sq, "actions": sq}, tmp_path / "g.png")
    t = np.arange(30) * 0.1
    panel = SearchPanelData(
        label="R = 1",
        generation=np.arange(3.0),
        best=np.ones(3),
        gen_max=np.ones(3),
        gen_p50=np.ones(3),
        mc={"p50": 0.5, "p99": 0.8, "max": 0.9},
        fixed_max=float("nan"),
        t=t,
        e=t + 0.1,
        delta=np.ones((30, 3)),
        t0=t,
        e0=t + 0.2,
    )
    curve = (np.asarray([4.0, 8.0]), np.asarray([0.2, 0.3]))
    mp = MethodsPanelData(
        label="R = 2",
        curves={"random": [curve, curve], "cem": [curve]},
        first={("random", "b_mc"): np.asarray([4.0, np.nan]), ("cem", "b_bias"): np.asarray([8.0])},
        mc_max=0.15,
        bias_best=0.25,
        b={"b_mc": 0.225, "b_bias": 0.25},
    )
    data = WorstCaseFigureData(name="w", transient=1.0, panels=(panel, panel), methods=(mp,))
    paths = worstcase.worstcase_figures(data, tmp_path)
    assert [p.name for p in paths] == ["w_generations.png", "w_traces.png", "w_methods.png"]
    frac = drawn[-1].axes[1].get_lines()[0].get_ydata()  # random vs b_mc: one seed of two falsifies at 4
    assert frac[0] == 0.0 and frac[-1] == 0.5
    cells = [{"label": f"R = {r}", "t_pos": [1.0, 2.0], "t_theta": [0.5, 1.5]} for r in (1, 2)]
    theorem6.fig_transient(cells, tmp_path / "t.png")
    assert len(drawn) == 6
    for fig in drawn:
        _assert_labelled(fig)


def test_importing_the_figures_leaves_the_backend_alone():
    code = (
        "import matplotlib; import hovercraft_jax.figures.common, hovercraft_jax.figures.sweep, "
        "hovercraft_jax.figures.runs, hovercraft_jax.figures.theorem6; print(matplotlib.get_backend())"
    )
    env = {**os.environ, "MPLBACKEND": "svg"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.strip() == "svg"


def test_tail_figure_with_no_exceedance_at_any_threshold_is_drawn(tmp_path):
    """A cell whose every threshold is beyond every run (p = 0 everywhere) has nothing for a
    log axis: the figure says so instead of failing."""
    from hovercraft_jax.figures.tail import TailCurve, tail_figure

    zero = np.zeros(3)
    curve = TailCurve("cell 0", np.asarray([0.3, 0.4, 0.5]), zero, zero, zero, np.asarray([0.3]), zero[:1],
                      zero[:1], zero[:1], crude_vehicles=8)  # fmt: skip
    out = tail_figure([curve], tmp_path / "tail.png")
    assert out.stat().st_size > 1000


def test_sensitivity_bars_and_heat_map_draw_intervals_labels_and_nan_outputs(drawn, tmp_path):
    from hovercraft_jax.analyses.sensitivity.output import BarSeries, HeatSeries

    first = np.array([[0.6, 0.1, 0.0], [np.nan] * 3])
    total = np.array([[0.8, 0.2, 0.0], [np.nan] * 3])
    bars = BarSeries(
        groups=("mass m", "measurement noise (whole sequence)", "dummy (read by nothing)"),
        outputs=("ultimate bound (window-max ||e|| [m])", "converged"),
        first=first,
        first_low=first - 0.05,
        first_high=first + 0.05,
        total=total,
        total_low=total - 0.1,
        total_high=total + 0.1,
        confidence=0.95,
        title="cell 0",
    )
    path = sensitivity.bar_figure(bars, tmp_path / "bars.png")
    assert path.stat().st_size > 0
    fig = drawn[-1]
    left, right = fig.axes[:2]
    assert left.get_title() == bars.outputs[0] and left.get_ylabel() == "input group"
    assert "95 % bootstrap intervals" in left.get_xlabel()
    assert [t.get_text() for t in left.get_yticklabels()] == list(bars.groups)
    assert len(left.containers) >= 2  # S1 and S_T bars, each with its error bars
    assert any("zero variance" in t.get_text() for t in right.texts)
    heat = HeatSeries(
        x=np.array([0.8, 1.0, 2.0]),
        xlabel="reference.radius [m]",
        groups=bars.groups,
        outputs=bars.outputs,
        total=np.stack([total.T, total.T * 0.5], axis=-1)[..., [0, 1, 1]].transpose(1, 0, 2),
        title="S_T",
    )
    sensitivity.heat_figure(heat, tmp_path / "heat.png")
    fig = drawn[-1]
    ax = fig.axes[0]
    assert ax.get_xlabel() == "reference.radius [m]" and [t.get_text() for t in ax.get_xticklabels()] == [
        "0.8",
        "1",
        "2",
    ]
    assert "0.80" in {t.get_text() for t in ax.texts}
    assert any("total Sobol' index" in a.get_ylabel() for a in fig.axes)  # the colour bar
