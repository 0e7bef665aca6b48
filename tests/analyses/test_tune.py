"""Gain tuning: the search finds a known optimum, common random numbers make
identical candidates score identically, the penalty ranks infeasible candidates last, the
``[tune]`` options and their one-line errors, the order-statistic interval, the figure data and
the committed run folders read back."""

import re
import tomllib

import numpy as np
import pytest

from hovercraft_jax.analyses import tune as tn
from hovercraft_jax.analyses.study_file import read_study_file
from hovercraft_jax.core.params import Gains
from hovercraft_jax.mc import run_candidates
from hovercraft_jax.mc.stats import quantile_order_ci
from hovercraft_jax.study.parse import parse_study
from hovercraft_jax.study.schema import StudyError

STUDY = """
[study]
name = "tiny"
seed = 3
vehicles = 6
duration = 2.0
transient = 1.0

[scenario]
reference.radius = 2.0
noise.level = 0.02
disturbance.level = 0.02
init.offset = 0.1
init.heading = 0.1
spread.gains = 0.1

[sweep]
"reference.speed" = [0.4, 0.5]
"""


def test_search_finds_the_optimum_of_a_quadratic_in_log_gains():
    space = tn.GainSpace(names=("a", "b", "c"), low=(0.1,) * 3, high=(10.0,) * 3, nominal=(1.0,) * 3)
    target = np.log([0.3, 2.0, 5.0])

    def score(x):
        f = ((np.log(space.decode(x)) - target) ** 2).sum(axis=1)
        feasible = space.decode(x)[:, 0] < 4.0  # a constraint that the optimum satisfies
        return tn.Scores(objective=f, feasible=feasible, penalised=np.where(feasible, f, 100.0 + f))

    res = tn.cmaes(score, space.dim, x0=space.x0(), budget=203, population=8, seed=2, inject=[space.x0()])
    assert len(res.x) == 203 and [h.evals for h in res.history][-2:] == [200, 203]  # a short last generation
    assert np.allclose(space.decode(res.x[:1]), 1.0)  # the nominal gains are scored first
    np.testing.assert_allclose(space.decode(res.best_x[None])[0], [0.3, 2.0, 5.0], rtol=0.02)
    assert all(a.best >= b.best for a, b in zip(res.history, res.history[1:], strict=False))
    again = tn.cmaes(score, space.dim, x0=space.x0(), budget=203, population=8, seed=2, inject=[space.x0()])
    assert np.array_equal(again.x, res.x)  # deterministic for a seed


def test_gain_space_round_trips_and_rounding():
    space = tn.GainSpace(names=("k", "eps"), low=(0.25, 0.01), high=(4.0, 0.2), nominal=(1.0, 0.05))
    g = np.array([[0.5, 0.02], [4.0, 0.01]])
    np.testing.assert_allclose(space.decode(space.encode(g)), g)
    assert space.x0()[0] == pytest.approx(0.5)
    assert tn.round_gains(np.array([3.0830223, 0.0456182])).tolist() == [3.083, 0.04562]


def _problem(opts=None):
    study = parse_study(tomllib.loads(STUDY), "tiny.toml")
    return tn.make_tune_problem(study, opts or tn.TuneOptions(gains=("lam", "lam_theta")))


def test_common_random_numbers_identical_candidates_score_bit_for_bit():
    pb = _problem()
    g = np.array([[1.0, 6.0], [1.0, 6.0], [2.0, 4.0]])
    ev = tn.evaluate_gains(pb, g)
    assert np.array_equal(ev.objective[0], ev.objective[1]) and np.array_equal(ev.converged[0], ev.converged[1])
    assert not np.array_equal(ev.objective[0], ev.objective[2])
    # the same draws for every candidate: starts, disturbances, plant; the gains' spread is relative
    gains = Gains(
        lam=np.array([1.0, 1.0, 2.0]),
        k=np.ones(3),
        lam_theta=np.array([6.0, 6.0, 4.0]),
        eps=np.full(3, 0.05),
        eps_theta=np.full(3, 0.05),
        theta_max=np.full(3, np.pi / 2),
    )
    res = run_candidates(pb.cells[0], gains, seed=3, cell_index=0, vehicles=6)
    for k, v in res.items():
        assert np.array_equal(v[0], v[1]), k
    assert np.array_equal(res["X0"][0], res["X0"][2]) and np.array_equal(res["disturbance"][0], res["disturbance"][2])
    np.testing.assert_allclose(res["gains.lam"][2] / res["gains.lam"][0], 2.0)


def test_penalty_ranks_every_infeasible_candidate_last():
    assert _problem().ceiling == 50.0  # study.cap for an ultimate_* column
    strict = tn.make_tune_problem(
        parse_study(tomllib.loads(STUDY.replace("transient = 1.0", "transient = 1.0\nconverge_bound = 1e-6")), "t"),
        tn.TuneOptions(gains=("lam", "lam_theta")),
    )
    ev = tn.evaluate_gains(strict, np.array([[1.0, 6.0], [1.0, 6.0], [2.0, 4.0]]))
    assert not ev.scores.feasible.any() and np.all(ev.scores.penalised >= 50.0 * (1 + 0.99 - 1e-12))


def _write(tmp_path, table):
    path = tmp_path / "tiny.toml"
    path.write_text(STUDY + table)
    return path


def test_options_defaults_layers_and_the_resolved_table(tmp_path):
    path = _write(tmp_path, "[tune]\nbudget = 20\nbounds.lam_theta = [1.0, 12.0]\n[tune.quick]\nbudget = 3\n")
    study, opts = _read_tune(path)
    assert opts.gains == ("lam", "k", "lam_theta", "eps", "eps_theta") and opts.objective == "ultimate_p90"
    assert opts.budget == 20 and opts.bounds == (("lam_theta", 1.0, 12.0),) and opts.min_converged == 0.99
    assert study.analysis_tables == ("tune",) and study.settings.converge_bound == 0.5
    assert _read_tune(path, quick=True)[1].budget == 3
    bounds = tn.gain_bounds(opts, {"lam": 1.0, "k": 1.0, "lam_theta": 6.0, "eps": 0.05, "eps_theta": 0.05})
    assert bounds["lam_theta"] == (1.0, 12.0) and bounds["k"] == (0.25, 4.0)
    assert "[tune]\ngains = " in opts.toml() and "bounds.lam_theta = [1.0, 12.0]" in opts.toml()


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ("gains = ['k', 'mu']", "tiny.toml: tune.gains = ['k', 'mu']: allowed is a non-empty list of distinct gains"),
        (
            "bounds.k = []",
            "tune.bounds.k = []: allowed is a list [low, high] of two finite numbers with 0 < low < high",
        ),
        ("bounds.k = [2.0, 1.0]", "tune.bounds.k = [2.0, 1.0]: allowed is a list [low, high]"),
        ("bounds.mu = [1, 2]", "tune.bounds.mu = [1, 2]: unknown gain; allowed is one of 'lam'"),
        ("gains = ['k']\nbounds.lam = [1, 2]", "tune.bounds.lam = [1.0, 2.0]: allowed is a bound on a tuned gain"),
        ("objective = 'ultimate_p95'", "tune.objective = 'ultimate_p95': allowed is one of 'ultimate_p90'"),
        ("budget = 0", "tune.budget = 0: allowed is an integer >= 1"),
        ("min_converged = 1.5", "tune.min_converged = 1.5: allowed is a number in [0, 1]"),
        ("budgett = 3", "tune.budgett = 3: unknown key; did you mean 'tune.budget'?"),
        ("zzz = 3", "tune.zzz = 3: unknown key; allowed keys: bounds, budget, gains, min_converged"),
        ("[tune.quick]\nbudget = -1", "tune.quick.budget = -1: allowed is an integer >= 1"),
    ],
)
def test_bad_tables_are_refused_with_one_line(tmp_path, table, message):
    with pytest.raises(StudyError, match=re.escape(message)):
        _read_tune(_write(tmp_path, "[tune]\n" + table + "\n"))


def test_a_tuned_gain_that_is_swept_is_refused(tmp_path):
    path = _write(tmp_path, '"gains.k" = [1.0, 2.0]\n[tune]\ngains = ["k", "lam"]\n')
    with pytest.raises(StudyError, match=re.escape("tune.gains = ['k', 'lam']: 'gains.k' is a swept axis")):
        _read_tune(path)


def test_order_statistic_interval_covers_the_quantile():
    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(400):
        lo, hi = quantile_order_ci(rng.uniform(size=200), 0.9)
        hits += lo <= 0.9 <= hi
    assert hits / 400 >= 0.93
    assert np.isnan(quantile_order_ci(np.arange(5.0), 0.9)[1])  # too few values for the upper end
    assert tn.objective_quantile("ultimate_p90") == 0.9 and tn.objective_quantile("ultimate_mean") is None


def test_search_series_best_so_far_is_nan_before_the_first_feasible_candidate():
    from types import SimpleNamespace

    scores = tn.Scores(
        objective=np.array([5.0, 4.0, 3.0, 2.5, 6.0, 1.0]),
        feasible=np.array([False, False, True, False, True, False]),
        penalised=np.zeros(6),
    )
    search = SimpleNamespace(generation=np.array([0, 0, 1, 1, 2, 2]), scores=scores)
    r = SimpleNamespace(search=search, problem=SimpleNamespace(objective="ultimate_p90"))
    s = tn.search_series(r)
    np.testing.assert_array_equal(s.best, [np.nan, 3.0, 3.0])  # generation 2's 1.0 is infeasible
    assert s.default == 5.0 and s.default_feasible is False and s.ylabel == "ultimate_p90, worst cell"


@pytest.mark.parametrize("name", ["experiment", "radius", "pareto"])
def test_the_committed_tune_folders_read_back_as_tune_runs(name):
    """results/tune/* were written before meta.json had a kind: load_run knows them by their files."""
    from pathlib import Path

    from hovercraft_jax.study.run_folder import load_run

    run = load_run(Path(__file__).parents[2] / "results" / "tune" / name)
    assert run.kind == "tune" and run.meta.complete and run.meta.command is None
    assert run.meta.fields["seed"] == 2013 and "candidates.csv" in run.files and run.table("validation.csv")
    assert ("pareto" in run.meta.fields) == (name == "pareto") and run.study().settings.seed == 2013


def _read_tune(path, *, quick=False):
    """The study and ``[tune]`` options of a study file, as ``tune`` reads them."""
    sf = read_study_file(path, quick=quick, analysis="tune")
    return sf.study, sf.tune
