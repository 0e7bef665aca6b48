"""Subset simulation (:mod:`hovercraft_jax.analyses.tail`): closed-form tails, the interval's
coverage, agreement with crude Monte Carlo on a project cell, the command's one-line errors.

Pre-registered criteria.  First registration (commit "pre-registered coverage test"): the
coverage of the 95 % interval built on the uncorrelated-levels cov over 200 repetitions
(N = 500, p = 1e-6, linear Gaussian in 50 dimensions, seed 17) within 3 binomial standard
deviations of 0.95, [0.904, 0.996].  Verdict: FAILED (179/200 = 0.895; 0.887 and 0.89 in
300 more repetitions each at N = 500 and 1000, seed 99).  The interval was then changed to
Au & Beck's fully-correlated-levels bound and the criterion re-registered (after seeing
that data) on a fresh seed (2026): its coverage is at least 0.95 - 3 sd = 0.904 (never
under-covering beyond binomial noise); the spread of the estimates lies between the two
covs (Au & Beck's bracket); the mean estimate is within 3 standard errors of p; a
project cell's subset estimate agrees with crude Monte Carlo within 3 combined standard
deviations."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from hovercraft_jax.analyses.tail import (
    SubsetOptions,
    SubsetRun,
    TailEstimate,
    chain_gamma,
    gaussian_coverage,
    linear_performance,
    replicate_estimate,
    subset_simulation,
    tail_estimate,
)
from hovercraft_jax.analyses.tail.cost import predicted_levels

REPS, N, P, CONF = 200, 500, 1e-6, 0.95


@pytest.fixture(scope="module")
def coverage():
    return gaussian_coverage(reps=REPS, p=P, dim=50, options=SubsetOptions(n=N, conf=CONF), seed=2026)


def test_interval_coverage_on_a_closed_form_tail_is_at_least_nominal(coverage):
    tol = 3 * math.sqrt(CONF * (1 - CONF) / REPS)
    assert coverage.coverage >= CONF - tol, coverage
    assert coverage.groups == REPS // 4
    assert coverage.coverage_replicates >= CONF - 3 * math.sqrt(CONF * (1 - CONF) / coverage.groups), coverage


def test_replicate_estimate_closed_form():
    est = [TailEstimate(1.0, p, 0.5, 1.0, 0.0, 1.0, 3, 100) for p in (1e-6, 2e-6, 3e-6, 6e-6)]
    e = replicate_estimate(est, 0.95)
    sd = float(np.std([1e-6, 2e-6, 3e-6, 6e-6], ddof=1))
    assert e.p_hat == pytest.approx(3e-6) and e.cov == pytest.approx(sd / (3e-6 * 2))
    half = stats.t.ppf(0.975, 3) * sd / 2
    assert e.ci_low == pytest.approx(max(3e-6 - half, 0)) and e.ci_high == pytest.approx(3e-6 + half)
    assert e.simulations == 400 and e.levels == 3
    # the bound of a mean: sqrt(sum (p_k * 1.0)^2) / (4 p_hat)
    assert e.cov_bound == pytest.approx(math.sqrt(1 + 4 + 9 + 36) * 1e-6 / 12e-6)


def test_mean_estimate_is_unbiased_and_spread_is_within_the_au_beck_bracket(coverage):
    se = coverage.empirical_cov * P / math.sqrt(REPS)
    assert abs(coverage.mean_p_hat - P) <= 3 * se, coverage
    assert coverage.mean_cov <= coverage.empirical_cov <= coverage.mean_cov_bound, coverage
    # 1e-6 with N = 500: six or seven levels (p0^5 = 1e-5 above, 1e-6 near the 6th level's 0.1 quantile)
    assert coverage.simulations in (N + 5 * (N - N // 10), N + 6 * (N - N // 10))


def test_one_run_answers_every_threshold_within_its_interval():
    dim = 50  # the coverage runs' shapes: no new compilation
    a = jnp.full((dim,), 1 / math.sqrt(dim), jnp.float64)  # not weakly typed: the coverage runs' compiled chains
    cs = stats.norm.isf([1e-2, 1e-4, 1e-6])
    run = subset_simulation(
        linear_performance, a, jax.random.key(3), dim=dim, target=float(cs[-1]), options=SubsetOptions(n=N)
    )
    for c, p in zip(cs, (1e-2, 1e-4, 1e-6), strict=True):
        e = tail_estimate(run, float(c))
        assert e.ci_low <= p <= e.ci_high, e
        assert e.levels == round(-math.log10(p)) or e.levels == round(-math.log10(p)) + 1
    # beyond every sample: zero, with an upper bound
    e = tail_estimate(run, 40.0)
    assert e.p_hat == 0 and e.ci_low == 0 and 0 < e.ci_high < 1e-6


def test_chain_gamma_closed_forms():
    # independent positions: gamma ~ 0; chains frozen at their seed: every lag fully
    # correlated, gamma = 2 sum_{k<L} (1 - k/L) = L - 1
    rng = np.random.default_rng(0)
    assert abs(chain_gamma(rng.random((2000, 10)) < 0.3)) < 0.1
    frozen = np.repeat(rng.random((200, 1)) < 0.3, 10, axis=1)
    assert chain_gamma(frozen) == pytest.approx(9.0)


def _short_radius_study():
    import tomllib
    from pathlib import Path

    from hovercraft_jax.study import parse_study

    path = Path(__file__).parents[2] / "studies" / "radius.toml"
    doc = tomllib.loads(path.read_text())
    doc["study"].update(duration=2.0, transient=1.0, vehicles=5000, chunk=2500)
    doc["sweep"] = {"reference.radius": [0.8]}
    for k in ("figures", "quick", "tune"):
        doc.pop(k, None)
    return parse_study(doc, "radius.toml")


@pytest.mark.slow
def test_subset_matches_crude_monte_carlo_on_a_project_cell_at_p_1e_3():
    from hovercraft_jax.analyses.tail.run import tail_cell
    from hovercraft_jax.mc import run_cell
    from hovercraft_jax.study.build import build_cell

    study = _short_radius_study()
    cell = build_cell(study.cells()[0], study.settings)
    n = 5000
    res = run_cell(cell, seed=study.settings.seed, cell_index=0, vehicles=n, chunk=2500)
    g = np.where(res["diverged"], float(cell.cap), np.asarray(res["ult"], float))
    B = float(np.sort(g)[-11])  # 10 of the 5000 crude vehicles above: p_crude = 2e-3
    p_crude = np.count_nonzero(g > B) / n
    assert p_crude == 2e-3
    r = tail_cell(study, 0, [B], options=SubsetOptions(n=300), replicates=2)
    e = r.estimates[0]
    assert e.levels == 3 or e.levels == 4  # 2e-3 is beyond two levels of 0.1
    tol = 3 * math.sqrt((e.cov_bound * e.p_hat) ** 2 + p_crude * (1 - p_crude) / n)
    assert abs(e.p_hat - p_crude) <= tol, (e, p_crude)
    assert e.simulations < n / 2


def test_refresh_after_the_first_crossing_keeps_the_exceedance_and_the_crossing():
    from hovercraft_jax.analyses.tail.run import cell_performance
    from hovercraft_jax.mc import input_dim
    from hovercraft_jax.study.build import build_cell

    study = _short_radius_study()
    cell = build_cell(study.cells()[0], study.settings)
    n_samples = cell.run.n_samples()
    perf, refresh = cell_performance(n_samples)
    z = jax.random.normal(jax.random.key(5), (16, input_dim(n_samples)))
    g0, _ = perf(cell, z, jnp.zeros(16))
    b = jnp.full(16, float(np.median(np.asarray(g0))), jnp.float64)  # the dtype of the zeros above: no recompile
    g, first = perf(cell, z, b)
    up = np.asarray(g > b)
    assert 4 <= up.sum() <= 12
    np.testing.assert_array_equal(np.asarray(first) >= 0, up)  # crossed iff exceeded
    xi = jax.random.normal(jax.random.key(6), z.shape)
    z2 = refresh(cell, z, first, xi)
    g2, first2 = perf(cell, z2, b)
    assert np.all(np.asarray(g2 > b)[up]) and np.array_equal(np.asarray(first2)[up], np.asarray(first)[up])
    changed = np.any(np.asarray(z2 != z), axis=1)
    assert np.all(changed[up])  # the noise after the crossing was redrawn
    assert not np.any(np.asarray(g2 != g)[up] & ~changed[up])


def test_levels_a_run_needs_from_its_first_two_levels():
    """The dry run's level count (analyses/tail/cost.py): ``ceil(log P / log p0)`` for
    ``P = P(g > target)`` read off level 1, or its exponential tail extrapolated."""
    o = SubsetOptions(n=100, max_levels=8)
    g0 = np.arange(100) / 100.0  # level 0: 10 samples above 0.9
    stopped = SubsetRun(o, (g0,), (), (), (), 100)
    assert predicted_levels(stopped, 0.5) == (1, 0.49)  # 49 of 100 above 0.5: level 0 answers it
    g1 = 0.9 + 0.1 * np.arange(100).reshape(10, 10) / 100.0  # level 1, above b1 = 0.9
    run = SubsetRun(o, (g0, g1), (0.9,), (0.5,), (0.5,), 190)
    levels, p = predicted_levels(run, 0.995)  # 4 of level 1 above: P = 0.1 x 0.04
    assert p == pytest.approx(0.004) and levels == math.ceil(math.log(0.004) / math.log(0.1)) == 3
    # an exponential tail S(g) = exp(-(g - 0.9) / 0.01) above b1, extrapolated to 1.0: P = 0.1 exp(-10)
    g1 = 0.9 - 0.01 * np.log((np.arange(100) + 1) / 100.0)
    levels, p = predicted_levels(SubsetRun(o, (g0, g1.reshape(10, 10)), (0.9,), (0.5,), (0.5,), 190), 1.2)
    assert p == pytest.approx(0.1 * math.exp(-30), rel=1e-6) and levels == 8  # beyond max_levels: capped
    levels, p = predicted_levels(SubsetRun(o, (g0, g1.reshape(10, 10)), (0.9,), (0.5,), (0.5,), 190), 0.96)
    assert p == pytest.approx(0.1 * math.exp(-6), rel=1e-6) and levels == math.ceil(math.log(p) / math.log(0.1))


# ----------------------------------------------------------------------------- the run folder of a tail run


def _hand_run(tmp_path):
    """A tail run of two thresholds on a one-axis study, its results written by hand (no simulation)."""
    from hovercraft_jax.analyses.tail.coverage import Coverage
    from hovercraft_jax.analyses.tail.run import CrudeEstimate, TailPlan, TailResult, TailRun
    from hovercraft_jax.study import parse_study

    study = parse_study(
        {"study": {"name": "t", "vehicles": 8}, "sweep": {"reference.radius": [1.0, 2.0]}}, str(tmp_path / "t.toml")
    )
    plan = TailPlan(study, (1,), (0.2, 0.3), SubsetOptions(n=20), 2, 8, 4)
    est = (TailEstimate(0.2, 0.1, 0.3, 0.5, 0.02, 0.4, 1, 40), TailEstimate(0.3, 1e-3, 0.5, 0.9, 0.0, 0.01, 3, 76))
    crude = (CrudeEstimate(0.2, 8, 1, 0.125, 0.003, 0.53), CrudeEstimate(0.3, 8, 0, 0.0, 0.0, 0.37))
    result = TailResult(1, {"reference.radius": 2.0}, "R = 2", est, (est, est), crude, ((0.21,),) * 2,
                        ((0.5,),) * 2, ((0.4,),) * 2, 80, 606, 1.5, 0.25)  # fmt: skip
    cov = Coverage(1e-6, 0.95, 4, 3, 0.75, 2, 0.5, 1.1e-6, 0.6, 0.5, 1.2, 110, 20, 50, 2, 2)
    return TailRun(plan=plan, results=(result,), coverage=cov, coverage_wall_s=0.5, wall_s=2.0)


def test_a_tail_run_folder_holds_its_tables_document_and_meta(tmp_path):
    """The tables by the one CSV writer (floats as ``repr``), ``tail.json``'s data keys without
    the provenance (in ``meta.json``, kind "tail", with the command as typed), read back by
    :func:`read_tail_rows` through :func:`load_run`."""
    from hovercraft_jax.analyses.tail.run import read_tail_rows, save_tail
    from hovercraft_jax.study.run_folder import RunFolder, load_run

    tr = _hand_run(tmp_path)
    argv = ["hovercraft-mc", "tail", "t.toml", "--threshold", "0.2", "0.3", "--out", "o"]
    folder = RunFolder(tmp_path / "o", "tail")
    with folder.open(command=argv, **tr.plan.fields()) as run:
        paths = save_tail(run, tr)
        assert load_run(folder.path).meta.complete is False  # written at once, complete only at finish
        run.finish(wall_s=tr.wall_s)
    assert [p.name for p in paths] == ["tail.csv", "crude.csv", "tail.json"]
    assert (tmp_path / "o" / "tail.csv").read_text() == (
        "reference.radius,threshold,p_hat,ci_low,ci_high,cov,simulations,levels\n"
        "2.0,0.2,0.1,0.02,0.4,0.3,40,1\n2.0,0.3,0.001,0.0,0.01,0.5,76,3\n"
    )
    assert (tmp_path / "o" / "crude.csv").read_text() == (
        "reference.radius,threshold,vehicles,exceed,p_crude,ci_low,ci_high\n"
        "2.0,0.2,8,1,0.125,0.003,0.53\n2.0,0.3,8,0,0.0,0.0,0.37\n"
    )
    r = load_run(tmp_path / "o")
    assert r.kind == "tail" and r.meta.complete and r.meta.command == tuple(argv)
    f = r.meta.fields
    assert f["thresholds"] == [0.2, 0.3] and f["replicates"] == 2 and f["seed"] == 0 and f["wall_s"] == 2.0
    assert f["options"]["n"] == 20 and f["cells"] == [1] and "jax" in f and "git_commit" in f
    doc = r.json("tail.json")
    assert list(doc) == [
        "study", "seed", "options", "replicates", "crude_vehicles", "thresholds", "wall_s", "coverage", "cells"
    ]  # fmt: skip
    assert doc["coverage"]["covered"] == 3 and doc["coverage"]["wall_s"] == 0.5
    cell = doc["cells"][0]
    assert cell["cell"] == 1 and cell["runs"][1][0]["p_hat"] == 0.1 and cell["crude"][0]["exceed"] == 1
    assert cell["thresholds"] == [[0.21], [0.21]] and cell["dim"] == 606
    assert read_tail_rows(tmp_path / "o") == r.table("tail.csv")
    assert read_tail_rows(tmp_path / "o")[1] == {
        "reference.radius": "2.0", "threshold": "0.3", "p_hat": "0.001", "ci_low": "0.0", "ci_high": "0.01",
        "cov": "0.5", "simulations": "76", "levels": "3",
    }  # fmt: skip


def test_read_tail_rows_refuses_another_kind_of_folder_in_one_line(tmp_path):
    from hovercraft_jax.analyses.tail.run import read_tail_rows
    from hovercraft_jax.study.run_folder import RunFolder

    folder = RunFolder(tmp_path / "t", "tune")
    with folder.open(command=["hovercraft-mc", "tune"]) as run:
        run.finish()
    with pytest.raises(ValueError, match=r"t: a tune run folder; allowed is the --out folder of hovercraft-mc tail$"):
        read_tail_rows(tmp_path / "t")
    with pytest.raises(ValueError, match=r"meta.json: no such file"):
        read_tail_rows(tmp_path)


def test_the_committed_tail_folder_reads_back_as_a_tail_run():
    """results/tail: meta.json of kind "tail" with the command of results/reproduce.sh; the Theorem 6
    report's reader gets one row per cell and threshold (11 radii x 31 thresholds)."""
    from pathlib import Path

    from hovercraft_jax.analyses.tail.run import read_tail_rows
    from hovercraft_jax.study.run_folder import load_run

    out = Path(__file__).parents[2] / "results" / "tail"
    run = load_run(out)
    assert run.kind == "tail" and run.meta.complete and run.meta.x64 is False
    assert run.meta.command[:3] == ("hovercraft-mc", "tail", "studies/radius.toml")
    assert run.meta.command[-11:] == (
        "--out", "results/tail", "--samples", "500", "--replicates", "4", "--crude-vehicles", "1000",
        "--coverage-reps", "200", "--force",
    )  # fmt: skip
    f = run.meta.fields
    assert f["seed"] == 2013 and f["replicates"] == 4 and len(f["thresholds"]) == 31 and f["cells"] == list(range(11))
    rows = read_tail_rows(out)
    assert len(rows) == 11 * 31 and rows[0]["reference.radius"] == "0.8" and rows[-1]["threshold"] == "0.3"
    assert "git_commit" not in run.json("tail.json") and "git_commit" in f
