"""The independent re-checker of the exported certificate (``tests/analyses/certify_recheck.py``): on
real exports of small checks (state and law charts) it confirms every search-accepted cell it is
given; negative controls (a needed neighbour removed, the forward thrust lowered by 30 %) make it
fail a specific accepted cell; the verdict is "not a certificate" wherever the export is not
certified, only sampled or its ``U`` below the set's own bound; and its interval pieces match closed
forms, a fine integration and the package's point maps (imported here only to produce and compare,
never by the re-checker)."""

from __future__ import annotations

import copy
import dataclasses
import itertools
import json
import math

import jax.numpy as jnp
import numpy as np
import pytest
from mpmath import iv, mp
from scipy.integrate import solve_ivp

from hovercraft_jax.analyses.certify.charts import Chart
from hovercraft_jax.analyses.certify.closed_loop import law_command
from hovercraft_jax.analyses.certify.commands import command_set, law_signals
from hovercraft_jax.analyses.certify.export import certificate_arrays, certificate_document
from hovercraft_jax.analyses.certify.interval import FloatInterval
from hovercraft_jax.analyses.certify.invariance import CheckSettings
from hovercraft_jax.analyses.certify.reduced import reduced_cell, rk4_map
from hovercraft_jax.analyses.certify.run import CertifyOptions, LevelResult, certify_level, scaled
from hovercraft_jax.core.controller import hysteresis_sign
from hovercraft_jax.core.plant import normalised_inputs, table2
from hovercraft_jax.study import load_study
from hovercraft_jax.study.build import build_cell
from tests.analyses import certify_recheck as rk
from tests.analyses.certify_recheck import CellGrid, System, main, precision, recheck, verdict_of


def _export(rc, chart, n, trajectories, steps):
    opts = CertifyOptions(
        cells=(n,) * 4,
        chart=chart,
        trajectories=trajectories,
        steps=steps,
        keep_from=100,
        check=CheckSettings(depth=2, screen_depth=1, rounds=1, verdict_tries=1),
    )
    inv, s = certify_level(rc, opts, seed=0)
    level = LevelResult(level=0.01, reduced=rc, result=inv, simulated_s_bound=s, found_random=float("nan"))
    return certificate_document(level), certificate_arrays(level)


@pytest.fixture(scope="module")
def cell():
    st = load_study("studies/certify.toml")
    return build_cell(st.cells()[0], st.settings)


@pytest.fixture(scope="module")
def rc(cell):
    return scaled(reduced_cell(cell), 0.01)


@pytest.fixture(scope="module")
def state_export(rc):
    return _export(rc, "state", 12, 100, 300)


@pytest.fixture(scope="module")
def law_export(rc):
    return _export(rc, "law", 8, 50, 200)


def _accepted_sample(arrays, n, seed):
    """``n`` rows of search-accepted cells, the deepest ones among them (every depth present)."""
    depth = arrays["depth"]
    rows = []
    for d in sorted(set(depth[depth >= 0].tolist()), reverse=True):
        rows += np.flatnonzero(depth == d)[:2].tolist()
    rest = np.setdiff1d(np.flatnonzero(depth >= 0), rows)
    rows += np.random.default_rng(seed).choice(rest, n - len(rows), replace=False).tolist()
    return sorted(rows)


def _drop(arrays, row):
    keep = np.arange(len(arrays["cells"])) != row
    return {"cells": arrays["cells"][keep], "depth": arrays["depth"][keep]}


def _row_of(arrays, cell):
    return int(np.flatnonzero(np.all(arrays["cells"] == np.asarray(cell), 1))[0])


# ---------------------------------------------------------------------------- agreement on real exports


@pytest.mark.parametrize("which", ["state_export", "law_export"])
def test_every_search_accepted_cell_of_a_sample_is_confirmed(which, request):
    doc, arrays = request.getfixturevalue(which)
    assert doc["chart"]["name"] == which.split("_")[0]
    rows = _accepted_sample(arrays, 8, seed=3)
    res = recheck((doc, arrays), cells=rows)
    assert len(res.checks) == 8 and len(res.accepted) == 8
    assert {c.depth for c in res.checks} == set(arrays["depth"][arrays["depth"] >= 0].tolist())
    assert res.confirmed == 8 and res.unconfirmed == () and not res.disagreement
    assert res.leaves == sum(2**c.depth for c in res.checks)  # the export's leaf rule, in full
    assert all(c.needed for c in res.checks)  # the set cells the images overlap


def test_a_random_sample_agrees_and_the_failed_cells_are_counted(state_export):
    doc, arrays = state_export
    res = recheck((doc, arrays), cells=20, seed=1)
    assert len(res.checks) == 20 and not res.complete
    assert res.unconfirmed == ()
    assert res.also_failed + res.recheck_accepts == len(res.failed) > 0
    assert all(c.leaves == 1 for c in res.failed)  # a failed cell: depth 0
    assert res.leaves_per_s > 20


# ---------------------------------------------------------------------------- negative controls


def test_removing_a_needed_neighbour_makes_that_cell_fail(state_export):
    doc, arrays = state_export
    target = int(np.flatnonzero(arrays["depth"] == 0)[0])
    cell = tuple(int(v) for v in arrays["cells"][target])
    (before,) = recheck((doc, arrays), cells=[target]).checks
    assert before.holds
    neighbour = sorted(before.needed - {cell})[0]
    cut = _drop(arrays, _row_of(arrays, neighbour))
    res = recheck((doc, cut), cells=[_row_of(cut, cell)])
    (after,) = res.checks
    assert after.cell == cell and after.depth == 0 and not after.holds
    assert f"needs cell {list(neighbour)}" in after.culprit
    assert res.disagreement and len(res.unconfirmed) == 1
    v, why = res.verdict
    assert v == "not a certificate" and "cannot confirm 1 search-accepted cell" in why


def test_a_thirty_percent_weaker_forward_thrust_fails_the_lowest_sigma_x_cell(state_export):
    """With ``u1_fwd = 0.35 < u1r = 0.395`` [m/s^2] every command drives ``sigma_x`` down (``w |sigma_y|
    + rho`` is below the gap), so an accepted cell with no set cell below it along ``sigma_x`` must
    fail: the first accepted cell of the lowest ``sigma_x`` index."""
    doc, arrays = state_export
    acc = np.flatnonzero(arrays["depth"] >= 0)
    low = acc[arrays["cells"][acc, 0] == arrays["cells"][acc, 0].min()]
    row = int(low[0])
    below = arrays["cells"][row] - np.array([1, 0, 0, 0])
    assert not np.any(np.all(arrays["cells"] == below, 1))
    assert recheck((doc, arrays), cells=[row]).checks[0].holds
    weak = copy.deepcopy(doc)
    weak["cell"]["u1_fwd"] *= 0.7
    weak["cell"]["u1_rev"] *= 0.7
    (c,) = recheck((weak, arrays), cells=[row]).checks
    assert not c.holds and ("needs cell" in c.culprit or "leaves the grid along axis 0" in c.culprit)


# ---------------------------------------------------------------------------- the verdict


def test_the_verdict(state_export):
    doc, arrays = state_export
    assert doc["certified"] is False
    res = recheck((doc, arrays), cells=[int(np.flatnonzero(arrays["depth"] == 0)[0])])
    v, why = res.verdict
    assert v == "not a certificate" and "the export says not certified" in why and not res.disagreement
    # a certified claim with failing cells, and a U below the set's own bound: disagreements
    claim = {**doc, "certified": True, "U": 0.01}
    res = recheck((claim, arrays), cells=[0])
    v, why = res.verdict
    assert res.disagreement and not res.u_ok and res.u_floor > 0.01
    assert "cell(s) have depth -1" in why and "U is below" in why and "only a sample" in why
    ok = {
        "certified": True,
        "export_reason": "",
        "complete": True,
        "checked": 5,
        "total": 5,
        "unconfirmed": 0,
        "failed_in_export": 0,
        "u_ok": True,
    }
    assert verdict_of(**ok) == ("certificate confirmed", "")
    assert verdict_of(**{**ok, "complete": False, "checked": 4})[0] == "not a certificate"
    assert verdict_of(**{**ok, "unconfirmed": 1})[0] == "not a certificate"


def test_the_command_line(state_export, tmp_path, capsys):
    doc, arrays = state_export
    good, bad = tmp_path / "good", tmp_path / "bad"
    target = int(np.flatnonzero(arrays["depth"] == 0)[0])
    (chk,) = recheck((doc, arrays), cells=[target]).checks
    cell = tuple(int(v) for v in arrays["cells"][target])
    cut = _drop(arrays, _row_of(arrays, sorted(chk.needed - {cell})[0]))
    cut = {"cells": cut["cells"][[_row_of(cut, cell)]], "depth": cut["depth"][[_row_of(cut, cell)]]}
    for d, a in ((good, arrays), (bad, cut)):
        d.mkdir()
        (d / "certificate.json").write_text(json.dumps(doc))
        np.savez(d / "certificate.npz", **a)
    assert main([str(good), "--cells", "6", "--seed", "2"]) == 0
    out = capsys.readouterr().out
    assert "re-checked a sample of 6 of" in out and "leaves/s" in out and "0 unconfirmed" in out
    assert "verdict: not a certificate (the export says not certified" in out
    assert main([str(bad)]) == 1  # the one cell left, its neighbour gone: a disagreement
    assert "1 unconfirmed" in capsys.readouterr().out
    assert main([str(tmp_path / "missing")]) == 2


# ---------------------------------------------------------------------------- the interval pieces


def _system(doc, **cell):
    d = copy.deepcopy(doc)
    d["cell"].update(cell)
    return System(d)


def _pt(z):
    return tuple(iv.mpf(float(x)) for x in z)


def _holds(x, value, slack=0.0):
    """Whether the interval ``x`` holds the float ``value`` widened by ``slack``."""
    return x.a <= value + slack and x.b >= value - slack


def test_the_exact_flow_matches_its_closed_forms(state_export):
    """Without disturbance: the yaw pair is linear (closed form at 50 digits), and with no thrust the
    sliding vector only turns and drifts (closed form): the enclosures hold them to 1e-25."""
    doc, _ = state_export
    with precision(), mp.workdps(50):
        s = _system(doc, disturbance=[0.0, 0.0, 0.0], u1_fwd=0.0, u1_rev=0.0)
        T, g = mp.mpf(doc["cell"]["Ts"]), mp.mpf(doc["cell"]["gamma"])
        R, v, beta = (mp.mpf(doc["cell"][k]) for k in ("radius", "speed", "beta"))
        w = v / R
        u1r = R * w * mp.sqrt(w**2 + beta**2)
        z0 = (0.03, -0.02, 0.1, 0.4)
        for c in range(4):
            u2 = mp.mpf(s.inputs[c][1].a)
            out = s.exact_flow(_pt(z0), c)
            om = mp.exp(-g * T) * z0[3] + u2 * (1 - mp.exp(-g * T)) / g
            psi = z0[2] - w * T + z0[3] * (1 - mp.exp(-g * T)) / g + u2 * (T - (1 - mp.exp(-g * T)) / g) / g
            a = w * T
            sx = mp.cos(a) * z0[0] + mp.sin(a) * z0[1] - u1r * mp.sin(a) / w
            sy = mp.cos(a) * z0[1] - mp.sin(a) * z0[0] + u1r * (1 - mp.cos(a)) / w
            for x, exact in zip(out, (sx, sy, psi, om), strict=True):
                assert mp.mpf(x.a) <= exact <= mp.mpf(x.b) and mp.mpf(x.b) - mp.mpf(x.a) < 1e-25


def _reduced_rhs(s_doc, command, d):
    """The reduced system (module docstring of the re-checker) for a disturbance ``d(t)``, in floats."""
    c = s_doc["cell"]
    w = c["speed"] / c["radius"]
    u1r = c["radius"] * w * math.hypot(w, c["beta"])
    su1, su2 = rk.COMMAND_SIGNS[command]
    u1 = c["u1_fwd"] if su1 > 0 else -c["u1_rev"]
    u2 = (c["u2_fwd"] if su1 > 0 else c["u2_rev"]) * su2

    def f(t, z):
        dx, dy, dt = d(t)
        return [
            u1 * math.cos(z[2]) - u1r + w * z[1] + dx,
            u1 * math.sin(z[2]) - w * z[0] + dy,
            z[3] - w,
            -c["gamma"] * z[3] + u2 + dt,
        ]

    return f


def test_both_maps_hold_a_fine_integration_and_the_packages_rk4_map(state_export, rc):
    doc, _ = state_export
    rng = np.random.default_rng(5)
    lx, ly, lt = doc["cell"]["disturbance"]
    rho = math.hypot(lx, ly)
    with precision():
        s = System(doc)
        for _ in range(6):
            z0 = rng.uniform([-0.2, -0.1, -0.3, -0.5], [0.2, 0.1, 0.3, 1.0])
            a = rng.uniform(0, 2 * np.pi)
            f = rng.uniform(1, 20)
            d = lambda t, a=a, f=f: (rho * math.cos(a + f * t), rho * math.sin(a + f * t), lt * math.sin(f * t))  # noqa: E731
            d0 = d(0.0)
            for c in range(4):
                sol = solve_ivp(_reduced_rhs(doc, c, d), (0, doc["cell"]["Ts"]), z0, rtol=1e-12, atol=1e-14)
                exact = s.exact_flow(_pt(z0), c)
                assert all(_holds(x, y, 1e-11) for x, y in zip(exact, sol.y[:, -1], strict=True))
                # the RK4 map: the package's (equal to the project's step to 1e-12), a disturbance held
                got = s.rk4_map(_pt(z0), c)
                want = rk4_map(rc, tuple(float(x) for x in z0), c, d0)
                assert all(_holds(x, float(y), 1e-12) for x, y in zip(got, want, strict=True))
                assert all(x.b - x.a < 4 * rho * doc["cell"]["Ts"] + 1e-6 for x in got[:2])
        calm = _system(doc, disturbance=[0.0, 0.0, 0.0])
        for _ in range(6):
            z0 = rng.uniform([-0.2, -0.1, -0.3, -0.5], [0.2, 0.1, 0.3, 1.0])
            for c in range(4):  # no disturbance: a point image, within 1e-12 of the package's
                got = calm.rk4_map(_pt(z0), c)
                want = rk4_map(rc, tuple(float(x) for x in z0), c, (0.0, 0.0, 0.0))
                assert all(_holds(x, float(y), 1e-12) and x.b - x.a < 1e-25 for x, y in zip(got, want, strict=True))


def test_the_law_signals_and_charts_match_the_packages_at_points(state_export, rc):
    doc, _ = state_export
    rng = np.random.default_rng(11)
    with precision():
        s = _system(doc, noise=[0.0] * 6)
        law = _system({**doc, "chart": {"name": "law", "k": rc.k, "theta_max": rc.theta_max}}, noise=[0.0] * 6)
        chart = Chart("law", k=rc.k, theta_max=rc.theta_max)
        for _ in range(20):
            z = rng.uniform([-2.0, -2.0, -3.0, -1.0], [2.0, 2.0, 3.0, 1.5])  # |k s2| > theta_max, wraps
            s1, st = s.law_signals(_pt(z))
            w1, wt = law_signals(rc, tuple(np.asarray(x) for x in z))
            assert _holds(s1, float(w1), 1e-12) and _holds(st, float(wt), 1e-12)
            y = chart.to_chart(tuple(float(x) for x in z))
            assert all(_holds(a, float(b), 1e-12) for a, b in zip(law.to_chart(_pt(z)), y, strict=True))
            assert all(_holds(a, float(b), 1e-12) for a, b in zip(law.to_state(_pt(y)), z, strict=True))


def test_the_command_set_holds_the_laws_command_and_table_2(state_export, rc, cell):
    """At points (no noise) and either held sign: the core's hysteresis on the law's signals picks a
    command the re-checker allows, whose inputs are the core's Table 2 forces per mass and inertia."""
    doc, _ = state_export
    rng = np.random.default_rng(2)
    z = rng.uniform([-0.3, -0.3, -1.0, -1.0], [0.3, 0.3, 1.0, 1.5], (40, 4))
    s1, st = law_signals(rc, tuple(z.T))
    taken = set()
    with precision():
        s = _system(doc, noise=[0.0] * 6)
        for held in itertools.product((-1.0, 1.0), repeat=2):
            su1 = -np.asarray(hysteresis_sign(jnp.asarray(s1), rc.eps, held[0]))  # (19)
            su2 = -np.asarray(hysteresis_sign(jnp.asarray(st), rc.eps_theta, held[1]))  # (30)
            u1, u2 = (np.asarray(u) for u in normalised_inputs(*table2(su1, su2, cell.vehicle), cell.vehicle))
            for i in range(len(z)):
                c = rk.COMMAND_SIGNS.index((int(su1[i]), int(su2[i])))
                taken.add(c)
                assert c in s.commands(_pt(z[i]))
                assert _holds(s.inputs[c][0], float(u1[i])) and _holds(s.inputs[c][1], float(u2[i]))
    assert taken == {0, 1, 2, 3}
    # with noise (20 times the export's, so that it decides): the package's law on noisy measurements
    loud = dataclasses.replace(rc, noise=tuple(20 * x for x in rc.noise))
    n = 400
    z = np.repeat(rng.uniform([-0.2, -0.2, -0.6, -0.5], [0.2, 0.2, 0.6, 1.0], (20, 4)), n // 20, 0)
    unit = rng.uniform(-1, 1, (n, 6))
    cmd, _ = law_command(loud, z, unit, rng.uniform(0, 2 * np.pi, n), rng.choice([-1.0, 1.0], (n, 2)))
    with precision():
        s = _system(doc, noise=list(loud.noise))
        allowed = [s.commands(_pt(z[i])) for i in range(0, n, n // 20)]
    assert all(int(cmd[i]) in allowed[i // (n // 20)] for i in range(n))
    assert sum(len(a) for a in allowed) > len(allowed)  # the noise widens some command sets


def test_the_saturation_indicator_and_the_band_slack(state_export, rc):
    """A box across ``|k s2| = theta_max`` holds ``s_theta`` of a point on either side; a signal
    within ``signal_slack`` [m/s] above ``eps`` may still read ``sgn_eps = -1`` (as the package's
    command set reads it)."""
    doc, _ = state_export
    a = rc.theta_max / rc.k
    with precision():
        s = _system(doc, noise=[0.0] * 6)
        box = (iv.mpf(0.2), iv.mpf([a - 0.05, a + 0.05]), iv.mpf(0.0), iv.mpf(0.5))  # s2 = sigma_y
        _, st = s.law_signals(box)
        for s2 in (a - 0.05, a + 0.05):
            _, want = law_signals(rc, (np.asarray(0.2), np.asarray(s2), np.asarray(0.0), np.asarray(0.5)))
            assert _holds(st, float(want))
        z = (doc["cell"]["eps"] + 0.5 * doc["signal_slack"], 0.0, 0.0, 0.25)  # s1 = sigma_x at psi = 0
        ours = s.commands(_pt(z))
        assert {rk.COMMAND_SIGNS[c][0] for c in ours} == {1, -1}
        quiet = dataclasses.replace(rc, noise=(0.0,) * 6)
        theirs = command_set(quiet, tuple(FloatInterval.point(np.asarray([x])) for x in z))[:, 0]
        assert set(np.flatnonzero(theirs).tolist()) == set(ours)


def test_the_rotation_and_the_containment_on_a_two_cell_grid():
    with precision():
        a = iv.mpf(0.7)
        c, s = iv.cos(a), iv.sin(a)
        x, y = rk._rot(c, s, iv.mpf(1), iv.mpf(0))  # R(-a) (1, 0) = (cos a, -sin a)
        assert _holds(x, math.cos(0.7), 1e-15) and _holds(y, -math.sin(0.7), 1e-15)
        x, y = rk._rot(c, -s, *rk._rot(c, s, iv.mpf(0.3), iv.mpf(-0.2)))  # R(a) R(-a) = 1
        assert _holds(x, 0.3, 1e-30) and _holds(y, -0.2, 1e-30)
    doc = {"grid": {"lo": [0.0, 0.0, 0.0, 0.0], "step": [1.0, 1.0, 1.0, 1.0], "shape": [2, 1, 1, 1]}}
    one = CellGrid(doc, np.array([[0, 0, 0, 0]]))
    both = CellGrid(doc, np.array([[0, 0, 0, 0], [1, 0, 0, 0]]))
    inner = (0.5, 0.5, 0.5, 0.5)

    def box(x0, x1):
        return (iv.mpf([x0, x1]), *(iv.mpf([0.25, 0.75]) for _ in inner[1:]))

    assert one.needed(box(0.2, 0.8))[0] == [(0, 0, 0, 0)]
    assert one.needed(box(0.2, 1.0))[0] == [(0, 0, 0, 0), (1, 0, 0, 0)]  # touching the shared edge
    assert both.needed(box(1.0, 1.5))[0] == [(0, 0, 0, 0), (1, 0, 0, 0)]
    assert both.needed(box(1.2, 1.5))[0] == [(1, 0, 0, 0)]
    assert both.needed(box(0.0, 0.5))[0] is None  # touches the cell below the grid
    assert both.needed(box(1.5, 2.0))[0] is None
    assert both.needed(box(0.1, 1.9))[0] == [(0, 0, 0, 0), (1, 0, 0, 0)]
    assert both.needed((iv.mpf([0.2, 0.3]), iv.mpf([0.1, 1.0]), iv.mpf(0.5), iv.mpf(0.5)))[0] is None
    # the leaf rule: two bisections, along axes 0 then 1, at float64 midpoints
    leaves = both.leaves((1, 0, 0, 0), 2)
    assert [leaf[:2] for leaf in leaves] == [
        [(1.0, 1.5), (0.0, 0.5)],
        [(1.0, 1.5), (0.5, 1.0)],
        [(1.5, 2.0), (0.0, 0.5)],
        [(1.5, 2.0), (0.5, 1.0)],
    ]
