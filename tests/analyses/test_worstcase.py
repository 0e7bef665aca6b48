"""Worst-case search (falsification of Theorem 6's bound): admissibility of every proposal, the
search finds the known worst constant push of a noise-free scenario, the objective's divergence
scoring, the ``[worstcase]`` options; the noise search: its space, the budget and falsification
bookkeeping, its run folder (meta.json, tables, figure data) and the stored worst case replays
to the reported error exactly."""

import dataclasses
import math
import re
import tomllib
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax.analyses import worstcase as wc
from hovercraft_jax.analyses.study_file import read_study_file
from hovercraft_jax.core.disturbances import disturbance_fn
from hovercraft_jax.study.build import build_cell
from hovercraft_jax.study.parse import parse_study, to_toml
from hovercraft_jax.study.run_folder import RunFolder, RunFolderError, json_ready, load_run
from hovercraft_jax.study.schema import StudyError

STUDY = """
[study]
name = "wc"
seed = 5
vehicles = 8
duration = {duration}
transient = {transient}

[scenario]
reference.kind = "circle"
reference.radius = 1.0
reference.speed = 0.5
noise.level = {noise}
disturbance.level = 0.05
disturbance.weights = [1.0, 1.0, 0.6]
init.offset = 0.0
init.heading = 0.0
"""


def _problem(duration=4.0, transient=2.0, noise=0.0):
    st = parse_study(tomllib.loads(STUDY.format(duration=duration, transient=transient, noise=noise)), "wc.toml")
    cell = build_cell(st.cells()[0], st.settings)
    return wc.make_worstcase_problem(cell, seed=st.settings.seed, cell_index=0), st


def _score(pb, space):
    return lambda z: wc.evaluate_candidates(pb, space.decode(jnp.asarray(z), pb.level))[0]


def _dense_deltas(space, z, level, duration, Ts=0.04, sub=7):
    ts = jnp.arange(int(round(duration / Ts)) + 1, dtype=jnp.float64) * Ts
    frac = jnp.linspace(0.0, 1.0, sub)

    def member(d):
        return jax.vmap(lambda t0: jax.vmap(lambda f: disturbance_fn(d, t0)(t0 + f * Ts))(frac))(ts)

    # one compiled program (decode and evaluate), not op by op: the same delta(t), far fewer compilations
    deltas = jax.jit(lambda zz, lv: jax.vmap(member)(space.decode(zz, lv)))
    return np.asarray(deltas(jnp.asarray(z), jnp.asarray(level)))  # (P, samples, sub, 3)


@pytest.mark.slow
def test_search_never_proposes_beyond_the_bound():
    pb, _ = _problem(duration=3.0, transient=1.0, noise=0.01)
    level = np.asarray(pb.level)
    for bound in ("box", "disk"):
        space = wc.SearchSpace(pieces=5, sinusoids=2, span=3.0, f_min=0.0, f_max=2.0, bound=bound)
        seen = []
        if bound == "disk":  # run the search itself (one compile); "box": its proposals' distribution
            init = wc.constant_params(space, np.random.default_rng(0).uniform(-1, 1, (12, 3)))
            wc.cem(
                _score(pb, space),
                space.dim,
                wc.CemSettings(population=12, generations=3, sigma0=3.0),
                seed=1,
                init_population=init,
                callback=lambda g, z, s, out=seen: out.append(np.array(z)),
            )
            assert len(seen) == 4
        z_all = np.concatenate(seen + [np.random.default_rng(2).normal(0, 10, (40, space.dim))])
        d = _dense_deltas(space, z_all, level, 3.0)
        assert np.all(np.abs(d) <= level * (1 + 1e-12) + 1e-15), bound
        if bound == "disk":
            assert np.all(np.hypot(d[..., 0], d[..., 1]) <= level[0] * (1 + 1e-12))
        assert np.max(np.abs(d[..., 0])) > 0.9 * level[0]  # the bound is reached, not just respected


def test_objective_is_the_trace_maximum_and_a_diverged_run_scores_the_cap():
    pb, _ = _problem(duration=3.0, transient=1.0, noise=0.01)
    space = wc.SearchSpace(pieces=5, sinusoids=2, span=3.0, f_min=0.0, f_max=2.0, bound="disk")
    z = np.random.default_rng(4).normal(0, 1, (12, space.dim))  # the batch size of the test above: no new compile
    dist = space.decode(jnp.asarray(z), pb.level)
    ult, div = wc.evaluate_candidates(pb, dist)
    assert not div.any()
    tr = wc.worst_trace(pb, space, z[3])
    assert ult[3] == pytest.approx(tr.e[tr.t >= 1.0].max(), rel=1e-9)
    cap = 0.5 * float(ult.min())
    low = dataclasses.replace(pb, cell=dataclasses.replace(pb.cell, cap=jnp.asarray(cap)))
    ult_c, div_c = wc.evaluate_candidates(low, dist)
    assert div_c.all() and np.all(ult_c == cap)


def test_search_finds_the_worst_constant_push():
    # noise-free, exact start on the reference: the worst constant disturbance of full
    # planar magnitude is found by a fine scan over its direction (and the yaw sign)
    pb, _ = _problem(duration=10.0, transient=5.0, noise=0.0)
    space = wc.SearchSpace(pieces=4, sinusoids=1, span=10.0, f_min=0.0, f_max=0.5, bound="disk")
    ang = np.arange(32) * 2 * np.pi / 32
    units = np.asarray([[np.cos(a), np.sin(a), w] for w in (-1.0, 0.0, 1.0) for a in ang])  # 96 pushes, one batch
    known = float(np.max(_score(pb, space)(wc.constant_params(space, units))))
    assert known > 0.0
    search = wc.CemSettings(population=96, generations=8, sigma0=1.0)
    res = wc.cem(_score(pb, space), space.dim, search, seed=3)  # not seeded
    assert res.best_score >= 0.9 * known
    assert res.history[-1].best == res.best_score
    assert all(a.best <= b.best for a, b in zip(res.history, res.history[1:], strict=False))
    assert [h.evals for h in res.history] == [96 * (g + 1) for g in range(8)]


def test_the_searches_old_call_forms_keep_working_or_name_the_new_one():
    def score(z):
        return -np.sum((z - 0.5) ** 2, axis=1)

    by_name = wc.cem(score, 3, population=8, generations=3, sigma0=0.5, seed=2)  # the settings one by one
    bundled = wc.cem(score, 3, wc.CemSettings(population=8, generations=3, sigma0=0.5), seed=2)
    assert by_name.best_score == bundled.best_score and by_name.history == bundled.history
    np.testing.assert_array_equal(by_name.best_z, bundled.best_z)
    old = dict(seeds=1, base_seed=0, population=8, generations=2, sigma0=1.0, elite_frac=0.1, gs=wc.GradientSettings())
    with pytest.raises(TypeError, match=r"^compare_methods: .* call compare_methods\(pb, space, opts, b_mc=\.\.\., "):
        wc.compare_methods(None, None, b_mc=0.1, cell=0, own=np.zeros(3), **old)  # refused before any work


def _write(tmp_path, table):
    path = tmp_path / "wc.toml"
    path.write_text(STUDY.format(duration=4.0, transient=2.0, noise=0.0) + table)
    return path


def test_options_defaults_layers_and_the_resolved_table(tmp_path):
    path = _write(tmp_path, "[worstcase]\npopulation = 20\ncells = [0]\n[worstcase.quick]\npopulation = 4\n")
    _, opts = _read_wc(path)
    assert opts == wc.WorstCaseOptions(population=20, cells=(0,))
    assert opts.space(4.0) == wc.SearchSpace(span=4.0)  # the defaults of the table are those of the space
    _, quick = _read_wc(path, quick=True)
    assert quick.population == 4
    assert list(opts.as_dict()) == list(wc.WORSTCASE_KEYS)
    assert opts.toml().startswith("\n[worstcase]\npopulation = 20\n") and "cells = [0]\n" in opts.toml()


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ("population = 1", "wc.toml: worstcase.population = 1: allowed is an integer >= 2"),
        ("elite_frac = 1.0", "worstcase.elite_frac = 1.0: allowed is a number in (0, 1)"),
        ("bound = 'ball'", "worstcase.bound = 'ball': allowed is one of 'box', 'disk'"),
        ("seeded = 1", "worstcase.seeded = 1: allowed is true or false"),
        ("cells = [-1]", "worstcase.cells = [-1]: allowed is a list of cell indices"),
        ("popul = 3", "worstcase.popul = 3: unknown key; did you mean 'worstcase.population'?"),
        ("f_min = 0.4\nf_max = 0.2", "worstcase.f_max = 0.2: allowed is a number >= f_min = 0.4"),
        ("[worstcase.quick]\nsigma0 = 0", "worstcase.quick.sigma0 = 0: allowed is a finite number > 0"),
        ("search = ['noise']", "worstcase.search = ['noise']: allowed is the list [\"disturbance\"] or"),
        ("noise_pieces = 0", "worstcase.noise_pieces = 0: allowed is an integer >= 1"),
        ("width_min = 0.0", "worstcase.width_min = 0.0: allowed is a finite number > 0"),
    ],
)
def test_options_are_refused_with_one_line(tmp_path, table, message):
    with pytest.raises(StudyError, match=re.escape(message)):
        _read_wc(_write(tmp_path, "[worstcase]\n" + table + "\n"))


def test_search_space_checks_its_fields():
    with pytest.raises(ValueError, match="SearchSpace.pieces = 0: allowed is an integer >= 1"):
        wc.SearchSpace(pieces=0)
    with pytest.raises(ValueError, match="SearchSpace.f_max = 0.1: allowed is a number >= f_min = 0.2"):
        wc.SearchSpace(f_min=0.2, f_max=0.1)
    assert wc.option_error("bound", "disk") is None and wc.option_error("population", 2.5) is not None


def test_noise_space_is_admissible_and_a_bias_is_constant():
    ns = wc.NoiseSpace(pieces=3, sinusoids=2, span=2.0, f_max=12.5)
    js = wc.JointSpace(wc.SearchSpace(pieces=2, sinusoids=1, span=2.0), ns)
    assert ns.dim == 6 * (3 + 1 + 6) and js.dim == js.dist.dim + ns.dim
    assert js.bounded().sum() == 3 * (2 + 1 + 1) + 6 * (3 + 1 + 2)  # pieces, constant, amplitudes
    pats = wc.bias_patterns()
    assert pats.shape == (96, 6) and len({tuple(p) for p in pats}) == 96
    assert np.all(np.abs(pats[:64]) == 1.0) and np.all(pats[64:, 2] == 0.0)
    assert np.all(np.abs(pats[64:, [0, 1, 3, 4, 5]]) == 1.0)
    z = np.random.default_rng(0).normal(0, 10, (16, js.dim))
    zb = wc.bias_params(js, np.zeros((96, 3)), pats)
    decode = jax.jit(lambda zz: js.decode(zz, jnp.full((3,), 0.05), 50, 0.04)[1])  # one compilation
    u = np.asarray(decode(jnp.asarray(np.concatenate([z, zb]))))
    assert u.shape == (112, 50, 6) and np.abs(u).max() <= 1.0
    assert np.abs(u[:16]).max() == 1.0  # the bound is reached (clipped), not just respected
    np.testing.assert_array_equal(u[16:], np.broadcast_to(pats[:, None, :], (96, 50, 6)))


def test_budget_counts_simulations_to_the_first_violation():
    bud = wc.Budget(lambda z: z[:, 0], (0.5, 0.85))
    bud.score(np.asarray([[0.1], [0.7], [0.9]]))  # the 2nd simulation breaks 0.5, the 3rd 0.85
    bud.charge(10)  # e.g. gradients
    bud.score(np.asarray([[0.95], [0.2]]))
    run = bud.run("cem", 7)
    assert run.first_violation == (2.0, 3.0) and run.sims == 15 and run.best == 0.95 and run.best_z[0] == 0.95
    assert run.curve_sims.tolist() == [3, 15] and run.curve_best.tolist() == [0.9, 0.95]
    late = wc.Budget(lambda z: z[:, 0], (0.5,))
    late.charge(19)
    late.score(np.asarray([[0.1], [0.6]]))
    assert late.run("grad_cem", 0).first_violation == (21.0,)
    runs = [dataclasses.replace(run, first_violation=(v,)) for v in (10.0, 20.0, 30.0, math.nan)]
    sm = wc.summarise(runs, seed=1, cell=0, b=0.5)
    assert (sm.falsified, sm.runs, sm.rate, sm.sims_median) == (3, 4, 0.75, 20.0)
    assert 10.0 <= sm.sims_ci_low <= 20.0 <= sm.sims_ci_high <= 30.0


NOISE_SEARCH = """run.substeps = 1

[worstcase]
population = 96
generations = 2
pieces = 2
sinusoids = 1
random_fixed = 0
search = ["disturbance", "noise"]
noise_pieces = 2
noise_sinusoids = 1
seeds = 1
grad_starts = 1
grad_steps = 1
rollout_horizon = 2
rollout_interior = 1
rollout_directions = 2
"""


@pytest.mark.slow
def test_noise_search_stores_an_admissible_worst_case_that_replays_exactly(tmp_path):
    path = tmp_path / "wc.toml"
    path.write_text(STUDY.format(duration=1.2, transient=0.6, noise=0.02) + NOISE_SEARCH)
    study, opts = _read_wc(path)
    out = tmp_path / "out"
    argv = ["hovercraft-mc", "worst-case", str(path), "--out", str(out)]
    folder = RunFolder(out, "worst-case")
    folder.check()
    drawn = []

    def draw(run):  # the figures' data, read back from the folder before the run is finished
        assert load_run(out).meta.complete is False
        drawn.append(wc.worstcase_figure_data(run))
        return [run.path / "wc_generations.png"]

    (r,) = wc.write_worst_case(folder, study, opts, [0], command=argv, draw=draw).results
    run = load_run(out)
    assert (run.kind, run.meta.complete, run.meta.command) == ("worst-case", True, tuple(argv))
    meta = run.meta.fields
    assert (meta["seed"], meta["cells"], meta["search"]) == (5, [0], {"0": ["disturbance", "noise"]})
    assert meta["options"] == json_ready(opts.as_dict()) and meta["stalled_cells"] == ([0] if r.stalled else [])
    assert meta["outputs"] == ["study.toml", "worst_cell000.npz", *wc.TABLES] and meta["wall_s"] > 0
    assert run.meta.figures == ("wc_generations.png",) and meta["finished"] >= meta["started"]
    assert run.study_text() == to_toml(study) + opts.toml()  # the resolved study and [worstcase] table
    (row,) = wc.read_worstcase_rows(out)
    got, tr = wc.rerun_stored(out, 0)
    assert got == r.worst_found == float(row["worst_found"])  # exactly: the stored realisation's true loop
    for m in wc.METHODS:
        assert wc.rerun_stored(out, 0, method=m)[0] == float(row[f"{m}_worst"]) == r.methods[m].worst
    assert r.worst_found in {r.methods[m].worst for m in wc.METHODS}
    u = run.arrays(wc.npz_name(0))["noise_unit"]
    assert u.shape == (30, 6) and np.abs(u).max() <= 1.0
    # the figures' data, as read back, is the run's
    (fd,) = drawn
    (panel,) = fd.panels
    assert (fd.name, fd.transient, panel.label) == ("wc", 0.6, "cell 0")
    assert panel.best.tolist() == [h.best for h in r.history]
    assert panel.mc == {"p50": r.mc.p50, "p99": r.mc.p99, "max": r.mc.max}
    np.testing.assert_array_equal(panel.e, r.trace.e)
    np.testing.assert_array_equal(panel.e0, r.trace0.e)
    (mp,) = fd.methods
    assert (mp.mc_max, mp.bias_best, mp.b) == (
        r.mc.max,
        r.comparison.bias_best,
        {"b_mc": r.comparison.b[0], "b_bias": r.comparison.b[1]},
    )
    for x in r.comparison.runs:  # one seed: one curve per method
        ((sims, best),) = mp.curves[x.method]
        assert sims.tolist() == x.curve_sims.tolist() and best.tolist() == x.curve_best.tolist()
        for q, v in zip(wc.REQUIREMENTS, x.first_violation, strict=True):
            np.testing.assert_array_equal(mp.first[(x.method, q)], [v])
    assert np.all(np.abs(tr.delta) <= np.asarray(r.level) * (1 + 1e-12))
    sims = {x.method: x.sims for x in r.comparison.runs}
    rollout = 66 + 4 * 6 * 2 + 1  # per sample: 66 noise candidates, 4 pairs x 6 pushes x 2 samples, the advance
    assert sims == {"random": 192, "cem": 192, "grad_cem": 1 * (wc.GRAD_COST + 1) + 1 + 96, "rollout": rollout}
    a = run.arrays(wc.npz_name(0))
    assert str(a["rollout.model"]) == "held" and a["rollout.held"].shape == (30, 3)
    assert float(row["rollout_search_worst"]) == float(row["rollout_worst"])  # the replay is the run it advanced
    assert r.comparison.b[0] == wc.REQUIREMENT_FACTOR * r.mc.max and r.comparison.b[1] == r.comparison.bias_best
    # the gradient is the surrogate's: a small ascent step raises the smoothed objective
    space = opts.joint(1.2)
    pb = wc.make_worstcase_problem(build_cell(study.cells()[0], study.settings), seed=study.settings.seed, cell_index=0)
    z0 = r.methods["grad_cem"].z[None]
    v0, g = wc.surrogate_gradient(pb, space, z0, width=0.5, temperature=0.005)
    v1, _ = wc.surrogate_gradient(pb, space, z0 + 1e-4 * g / np.abs(g).max(), width=0.5, temperature=0.005)
    assert np.all(np.isfinite(g)) and v1[0] > v0[0]


def test_default_search_is_noise_and_disturbance_and_the_disturbance_alone_without_noise(tmp_path):
    assert wc.WorstCaseOptions().search is None  # unset: resolved per cell
    assert wc.default_search(np.zeros(6)) == ("disturbance",)
    assert wc.default_search([0.0, 0.0, 0.0, 0.0, 0.0, 1e-3]) == ("disturbance", "noise")
    assert wc.resolve_search(("disturbance",), np.full(6, 0.05)) == ("disturbance",)  # as given
    with pytest.raises(ValueError, match="worstcase.search is unset"):
        wc.resolve_search(None)
    for noise, want in ((0.0, ("disturbance",)), (0.02, ("disturbance", "noise"))):
        path = tmp_path / f"n{noise}.toml"
        path.write_text(STUDY.format(duration=4.0, transient=2.0, noise=noise))
        study, opts = _read_wc(path)
        assert wc.cell_search(study, opts, 0) == want
        assert (opts.joint(4.0, np.full(6, noise)).noise is not None) == (noise > 0)
    # the committed runs: the no-noise study keeps its disturbance-only search, worstcase.toml says its own
    for name, want in (("worstcase_nonoise", ("disturbance",)), ("worstcase", ("disturbance", "noise"))):
        study, opts = _read_wc(Path(__file__).resolve().parents[2] / "studies" / f"{name}.toml")
        assert {wc.cell_search(study, opts, i) for i in range(len(study.cells()))} == {want}


def _history(bests):
    return tuple(wc.CemGeneration(g, b, b, b, b, 1.0, 10 * (g + 1)) for g, b in enumerate(bests))


def test_a_search_that_never_beat_its_start_is_reported_stalled():
    assert wc.stalled(_history([0.3, 0.3, 0.3]))  # elitism keeps the start's best: nothing better found
    assert not wc.stalled(_history([0.3, 0.3, 0.31]))
    assert not wc.stalled(_history([0.3]))  # nothing followed the start: nothing to judge
    r = wc.CellResult(
        **{f.name: None for f in dataclasses.fields(wc.CellResult) if f.default is dataclasses.MISSING}
        | {"history": _history([0.25, 0.25]), "mc": wc.Quantiles(), "fixed": wc.Quantiles(), "values": {}}
        | {"worst_found": 0.25, "evals": 2, "search": ("disturbance", "noise")}
    )
    row = r.row()
    assert (row["start_best"], row["stalled"], row["search"]) == (0.25, True, "disturbance+noise")


def test_search_costs_count_every_batch_of_the_method_comparison(tmp_path):
    path = tmp_path / "wc.toml"
    path.write_text(STUDY.format(duration=4.0, transient=2.0, noise=0.02))
    study, opts = _read_wc(path)
    given = {"population": 16, "generations": 4, "seeds": 2, "grad_starts": 2, "grad_steps": 1, "random_fixed": 10}
    opts = dataclasses.replace(opts, **given)
    sp = wc.SearchProbe(
        16, 0.01, 10, 0.01, 2, 0.3, 4.0, 20.0, draws_s=0.02, trace_s=0.005, trace_compile_s=2.5, block_s=0.05
    )
    # a batch above the population costs in proportion (the two sizes probed give no slope), below it the same
    assert [sp.batch_s(p) for p in (1, 16, 96)] == pytest.approx([0.01, 0.01, 0.06])
    line = wc.SearchProbe(10, 0.02, 110, 0.12, 2, math.nan, 0.0, 0.0)
    assert line.batch_s(60) == pytest.approx(0.07) and line.batch_s(0) == pytest.approx(0.01)  # a + b P
    costs = {c.label: c for c in wc.search_costs(study, opts, [0], sp)}
    # per seed: random and CEM 4 generations each; grad_cem 1 step (its 2 starts scored: a batch of 2),
    # then (64 - 2 x 19 - 1) // 16 = 1 generation after its start (a batch of 1); and the 17 bias batches of 96
    batches = costs["search batches"]
    assert batches.calls == 17 + 2 * 2 * 4 + 2 * (1 + 1 + 1)
    assert batches.call_s * batches.calls == pytest.approx(17 * 0.06 + 22 * 0.01)
    assert batches.compilations == 3  # batches of 96, 2 and 1 (the population's and the draws' were probed)
    # 2 + one per method; compiled: the searched noise's trace and the rollout's (the held model)
    assert (costs["traces"].calls, costs["traces"].compilations) == (6, 2)
    # the rollout: per seed one block per simulated second of the 4 s run, its compilation probed
    assert (costs["rollout blocks"].calls, costs["rollout blocks"].call_s, costs["rollout blocks"].compilations) == (
        2 * 4,
        0.05,
        0,
    )
    assert (costs["gradients"].calls, costs["gradients"].compilations) == (2, 0)
    assert costs["random constant draws"].calls == 1 and costs["random constant draws"].call_s == pytest.approx(0.03)


def test_a_rerun_clears_the_earlier_tables_and_another_kind_of_folder_is_refused(tmp_path):
    (tmp_path / "worst_cell007.npz").write_bytes(b"")
    assert wc.stale_outputs(tmp_path) == [*wc.TABLES, "worst_cell007.npz"]  # a comparison's runs.csv too
    assert wc.stale_outputs(tmp_path / "new") == list(wc.TABLES)
    with RunFolder(tmp_path / "tail", "tail").open(command=["hovercraft-mc", "tail"]) as run:
        run.write_text("worstcase.csv", "cell\n0\n")
    with pytest.raises(
        RunFolderError, match="tail: a tail run folder; allowed is the --out folder of hovercraft-mc worst"
    ):
        wc.read_worstcase_rows(tmp_path / "tail")
    with pytest.raises(RunFolderError, match="study.toml: no such file"):
        wc.worstcase_figure_data(load_run(tmp_path / "tail"))


def _read_wc(path, *, quick=False):
    """The study and ``[worstcase]`` options of a study file, as ``worst-case`` reads them."""
    sf = read_study_file(path, quick=quick, analysis="worstcase")
    return sf.study, sf.worstcase
