"""Theorem 6 checker: the pre-registered verdict rules on synthetic metrics (each can return
``violated`` on data built to contradict it, claim 4 included), the sensitivity variants, and
the ``check-theorem6 --quick`` path end to end on the studies' small tables."""

import importlib
import json

import numpy as np
import pytest

from hovercraft_jax.analyses import theorem6
from hovercraft_jax.analyses.theorem6 import (
    CLAIMS,
    DEFAULT,
    QUICK_PLAN,
    STUDY_NAMES,
    VARIANTS,
    VERDICTS,
    SequentialPlan,
    Thresholds,
    Verdict,
    combine_verdicts,
    derive_seed,
    floor_envelope,
    region_of_attraction,
    rule_boundedness,
    rule_dfeasibility,
    rule_floor,
    rule_monotone,
    rule_smallness,
    rule_tradeoff,
    rule_transient,
)
from hovercraft_jax.cli import main


def _rng(i=0):
    return np.random.default_rng([123, i])


def test_combine():
    assert combine_verdicts(["supported", "supported"]) == "supported"
    assert combine_verdicts(["supported", "inconclusive"]) == "inconclusive"
    assert combine_verdicts(["supported", "violated", "inconclusive"]) == "violated"
    assert combine_verdicts([]) == "inconclusive"


def test_verdict_is_typed_and_serialises():
    v = Verdict("supported", "a rule", {"x": 1})
    assert v.to_dict() == {"verdict": "supported", "rule": "a rule", "evidence": {"x": 1}} and v.label == "supported"
    w = v.with_evidence(y=2, x=3)
    assert list(w.evidence) == ["x", "y"] and w.evidence["x"] == 3 and v.evidence == {"x": 1}
    c = Verdict("supported", "r", {}, domain="D-margin < 0.2")
    assert c.label == "supported within D-margin < 0.2" and c.to_dict()["domain"] == "D-margin < 0.2"
    with pytest.raises(ValueError):
        Verdict("maybe", "a rule", {})


def test_registry_variants_and_plan():
    assert [c.number for c in CLAIMS] == list(range(1, 8))
    assert len({c.figure for c in CLAIMS}) == 7 and all(c.figure.endswith(".png") for c in CLAIMS)
    assert all(c.title and c.statement for c in CLAIMS)
    # at least 3 variants per claim, each changing existing thresholds to new values
    for num in range(1, 8):
        assert len(VARIANTS[num]) >= 3, num
        for v in VARIANTS[num]:
            th = DEFAULT.replace(**v.changes)
            assert th != DEFAULT, v.name
    # the quick plan: at most 25 % of the vehicles, spends summing to 1 (Bonferroni over the looks)
    assert QUICK_PLAN.fractions[-1] <= 0.25 and sum(QUICK_PLAN.spend) == pytest.approx(1)
    spent = DEFAULT.spent(0.1)
    assert spent.conf == pytest.approx(1 - 0.1 * 0.05) and spent.cp_conf == pytest.approx(1 - 0.1 * 0.01)
    assert QUICK_PLAN.vehicles(0, 1000) == 100 and QUICK_PLAN.vehicles(3, 400) == 100
    with pytest.raises(ValueError):
        SequentialPlan(fractions=(0.2, 0.1), spend=(0.5, 0.5))
    with pytest.raises(ValueError):
        SequentialPlan(fractions=(0.1, 0.2), spend=(0.5, 0.6))


@pytest.mark.parametrize(
    ("old", "name"),
    [
        ("data", "SweepData"),
        ("rules", "Verdict"),
        ("rules", "rule_boundedness"),
        ("rules_bound", "rule_floor"),
        ("rules_region", "rule_dfeasibility"),
        ("bound_claims", "BOUNDEDNESS"),
        ("region_claims", "TRANSIENT"),
        ("definitions", "VARIANTS"),
    ],
)
def test_the_earlier_module_paths_still_import_with_a_warning(old, name):
    """A name imported from its module before the split by claim is the same object, with a
    warning that names its new home."""
    module = importlib.import_module(f"hovercraft_jax.analyses.theorem6.{old}")
    with pytest.warns(DeprecationWarning, match=f"{old}.{name} is now "):
        value = getattr(module, name)
    assert value is getattr(theorem6, name)


def test_derive_seed_is_deterministic_and_separates_studies():
    assert derive_seed(7, 601) == derive_seed(7, 601)
    seeds = {derive_seed(s, own) for s in (0, 7) for own in (601, 602)}
    assert len(seeds) == 4 and all(0 <= x < 2**31 for x in seeds)


def test_boundedness_rule():
    assert rule_boundedness([0, 0], [5000, 5000]).verdict == "supported"
    r = rule_boundedness([0, 1], [5000, 5000])
    assert r.verdict == "violated" and r.evidence["lost"] == 1
    r = rule_boundedness([0], [50])
    assert r.verdict == "inconclusive"
    assert r.evidence["cp_upper"] == pytest.approx(1 - 0.01 ** (1 / 50))
    # 4603 clean runs certify 1e-3 at 99 % (ln 0.01 / ln 0.999 = 4602.9), 4602 do not
    assert rule_boundedness([0], [4603]).verdict == "supported"
    assert rule_boundedness([0], [4602]).verdict == "inconclusive"


def _samples(p90s, n=500, seed=0):
    # uniform on [0, p90 / 0.9]: its 90th percentile is p90
    rng = _rng(seed)
    return [rng.uniform(0, p / 0.9, n) for p in p90s]


def test_monotone_rule_flags_a_decreasing_bound():
    levels = [0.0, 0.01, 0.05, 0.1]
    r = rule_monotone(levels, _samples([0.02, 0.05, 0.15, 0.1]))
    assert r.verdict == "violated"
    pairs = r.evidence["significant_decreases"]
    assert {(p["low_level"], p["high_level"]) for p in pairs} == {(0.05, 0.1)}
    np.testing.assert_allclose(r.evidence["isotonic"][2], r.evidence["isotonic"][3])


def test_monotone_rule_supports_increasing_and_ignores_noise_sized_dips():
    levels = [0.0, 0.01, 0.05, 0.1]
    assert rule_monotone(levels, _samples([0.02, 0.05, 0.15, 0.3])).verdict == "supported"
    # a 1 % dip (within sampling noise, below the materiality threshold) is not a violation
    assert rule_monotone(levels, _samples([0.02, 0.05, 0.15, 0.1485])).verdict == "supported"
    # too few vehicles: inconclusive
    assert rule_monotone(levels, _samples([0.02, 0.05, 0.15, 0.3], n=20)).verdict == "inconclusive"
    with pytest.raises(ValueError):
        rule_monotone([0.1, 0.0], _samples([1, 2]))


_LEVELS = [0.0, 0.001, 0.01, 0.05]
_TS, _EPS = [0.02, 0.04], [0.02, 0.1]


def _floor(level_p90, floor_p90, **kw):
    lvl = _samples(level_p90, seed=5)
    grid = [_samples(row, seed=6 + t) for t, row in enumerate(floor_p90)]
    return rule_floor(_LEVELS, lvl, _TS, _EPS, grid, lam=1.0, U1=0.5, **kw)


def test_floor_envelope_closed_form():
    assert floor_envelope(0.05, 0.04, lam=1.0, U1=0.5) == pytest.approx(0.07)
    assert floor_envelope(0.05, 0.04, lam=2.0, U1=0.5, th=DEFAULT.replace(floor_k=0.5)) == pytest.approx(0.0175)


def test_floor_rule_supports_a_floor_under_the_envelope_that_the_bound_approaches():
    # envelope (eps + 0.5 Ts)/1 = [[0.03, 0.11], [0.04, 0.12]]
    r = _floor([0.01, 0.0103, 0.04, 0.15], [[0.01, 0.03], [0.015, 0.04]])
    assert r.verdict == "supported" and r.evidence["floor"] == "holds" and r.evidence["approach"] == "holds"
    np.testing.assert_allclose(r.evidence["envelope"], [[0.03, 0.11], [0.04, 0.12]])
    # a floor that falls as eps grows is reported (a class-K bound does not force it monotone), not scored
    r = _floor([0.01, 0.0103, 0.04, 0.15], [[0.025, 0.012], [0.03, 0.015]])
    assert r.verdict == "supported" and {d["axis"] for d in r.evidence["significant_decreases"]} == {"eps"}


def test_floor_rule_is_violated_above_the_envelope_or_without_approach():
    above = _floor([0.01, 0.0103, 0.04, 0.15], [[0.05, 0.03], [0.015, 0.04]])
    assert above.verdict == "violated" and above.evidence["cells_above_envelope"][0]["eps"] == 0.02
    # a plateau: the bound jumps to ~0.14 m as soon as the level is positive (no approach to b(0))
    plateau = _floor([0.01, 0.14, 0.145, 0.15], [[0.01, 0.03], [0.015, 0.04]])
    assert plateau.verdict == "violated" and plateau.evidence["approach"] == "contradicted"
    # grid variant: the smallest positive level left is 0.01 > 0.05/10, so the approach is untested
    r = _floor([0.01, 0.0103, 0.04, 0.15], [[0.01, 0.03], [0.015, 0.04]], th=DEFAULT.replace(min_level=0.005))
    assert r.verdict == "inconclusive" and not r.evidence["approach_applicable"]


def _smallness(converged, n=1000, **kw):
    levels = [0.05, 0.1, 0.2, 0.4, 0.6]
    return rule_smallness(levels, converged, [0] * 5, [n] * 5, [0.1] * 5, U1=0.5, **kw)


def test_smallness_rule_predicts_the_breakdown_range():
    # c_lo U1 = 0.1, c_hi U1 = 0.5: intact at 0.05 and 0.1, broken at 0.4
    r = _smallness([1000, 995, 990, 300, 0])
    assert r.verdict == "supported" and r.evidence["a_star"] == 0.4 and r.evidence["a_star_over_U1"] == 0.8
    assert r.evidence["states"] == ["intact", "intact", "intact", "broken", "broken"]


def test_smallness_rule_is_violated_by_an_early_or_a_missing_breakdown():
    early = _smallness([1000, 500, 0, 0, 0])  # broken at 0.1 = c_lo U1
    assert early.verdict == "violated" and early.evidence["a_star"] == 0.1
    never = _smallness([1000] * 5)  # intact up to 0.6 >= c_hi U1
    assert never.verdict == "violated" and never.evidence["a_star"] is None
    # exactly 90 % converged at every level from 0.2: undecided, so inconclusive
    assert _smallness([1000, 1000, 900, 900, 900]).verdict == "inconclusive"
    # the escape variant reads the lost fraction instead
    lost = rule_smallness(
        [0.05, 0.1, 0.2, 0.4, 0.6],
        [1000] * 5,
        [0, 0, 0, 50, 900],
        [1000] * 5,
        [0.1] * 5,
        U1=0.5,
        th=DEFAULT.replace(breakdown_by="lost"),
    )
    assert lost.verdict == "supported" and lost.evidence["a_star"] == 0.4


def test_region_of_attraction():
    assert region_of_attraction([0.5, 1, 2, 4], [1, 1, 0.995, 0.9]) == 2
    assert region_of_attraction([0.5, 1, 2, 4], [1, 0.5, 1, 1]) == 0.5
    assert region_of_attraction([0.5, 1], [0.9, 1]) == 0.0


def _slice(lam, noise, conv_far, bounds, n=500):
    # k = [1, 4], r0 = [0.5, 4]: converged counts at the small start all n, at r0 = 4 as given
    conv = np.array([[n, conv_far[0]], [n, conv_far[1]]])
    return {
        "lam": lam,
        "noise": noise,
        "Ts": 0.04,
        "converged": conv,
        "n": np.full((2, 2), n),
        "bound": [_samples([b], n=n, seed=int(100 * b))[0] for b in bounds],
    }


def test_tradeoff_rule_in_and_outside_its_domain():
    k, r0 = [1.0, 4.0], [0.5, 4.0]
    holds = _slice(1.0, 0.05, (500, 450), (0.15, 0.08))
    r = rule_tradeoff(k, r0, [holds, _slice(2.0, 0.0, (500, 400), (0.12, 0.07))])
    assert r.verdict == "supported" and r.domain and all(s["result"] == "holds" for s in r.evidence["slices"])
    assert r.evidence["slices"][0]["roa"] == [4.0, 0.5]
    # a larger bound at the larger gain outside the domain (noisy, λ = 2) is reported, not scored
    outside = _slice(2.0, 0.05, (500, 400), (0.12, 0.4))
    r = rule_tradeoff(k, r0, [holds, outside])
    assert r.verdict == "supported" and r.evidence["fails_outside"] == ["λ=2 noise=0.05 Ts=0.04"]
    # ... and violates the claim inside it (domain widened to λ ≤ 2), as does a region that grows
    assert rule_tradeoff(k, r0, [holds, outside], DEFAULT.replace(tradeoff_domain_lam=2.0)).verdict == "violated"
    grows = _slice(1.0, 0.05, (400, 500), (0.15, 0.08))
    assert rule_tradeoff(k, r0, [grows]).verdict == "violated"
    same = _slice(1.0, 0.05, (500, 500), (0.15, 0.149))
    assert rule_tradeoff(k, r0, [same]).verdict == "inconclusive"


def _cell6(label, speed, radius, dm, p90, conv=1.0, seed=0):
    return {
        "label": label,
        "speed": speed,
        "radius": radius,
        "d_margin": dm,
        "f_margin": 0.3,
        "ult": _samples([p90], seed=seed)[0],
        "conv": conv,
        "lost": 0.0,
    }


def test_dfeasibility_rule_scores_every_speed_in_the_edge_zone():
    edge_high = [
        _cell6("a", 0.5, 0.8, 0.02, 0.2, seed=1),
        _cell6("b", 0.5, 1.0, 0.1, 0.16, seed=2),
        _cell6("c", 0.5, 1.5, 0.18, 0.15, seed=3),
        _cell6("u", 0.5, 4.0, 0.24, 0.175, seed=4),  # outside the zone: the U-shape's far end is not scored
        _cell6("d", 0.5, 0.6, -0.1, 0.25, seed=5),
    ]
    r = rule_dfeasibility(edge_high)
    assert r.verdict == "supported" and r.domain == "D-margin < 0.2" and r.evidence["converged_outside"] == ["d"]
    # the bound lower at the edge than inside the zone contradicts the claim
    edge_low = [_cell6("a", 0.5, 0.8, 0.02, 0.1, seed=1), *edge_high[1:]]
    bad = rule_dfeasibility(edge_low)
    assert bad.verdict == "violated" and bad.evidence["per_speed"][0]["falls_toward_edge"]
    # widening the zone to every D-feasible radius scores the far end too: the U-shape violates
    assert rule_dfeasibility(edge_high, DEFAULT.replace(edge_zone=1.0)).verdict == "violated"
    # a speed whose D-feasible set keeps a wide margin is outside the domain: reported with its trend
    wide = [
        _cell6("w1", 0.25, 0.3, 0.44, 0.13, seed=6),
        _cell6("w2", 0.25, 1.0, 0.6, 0.22, seed=7),
        _cell6("w3", 0.25, 4.0, 0.62, 0.28, seed=8),
    ]
    r = rule_dfeasibility(edge_high + wide)
    assert r.verdict == "supported"
    slow = [p for p in r.evidence["per_speed"] if p["speed"] == 0.25][0]
    assert not slow["scored"] and slow["trend_over_d_feasible"] == "contradicted"
    assert slow["spearman_margin_p90"] == pytest.approx(1.0)
    assert rule_dfeasibility(wide).verdict == "inconclusive"  # no speed reaches the zone


def test_transient_rule():
    rng = _rng(15)
    tp = rng.uniform(8, 12, 400)
    first = [{"label": "x", "t_pos": tp, "t_theta": tp - rng.uniform(2, 4, 400)}]
    assert rule_transient(first).verdict == "supported"
    later = [{"label": "x", "t_pos": tp, "t_theta": tp + rng.uniform(2, 4, 400)}]
    assert rule_transient(later).verdict == "violated"
    tie = [{"label": "x", "t_pos": tp, "t_theta": tp.copy()}]
    assert rule_transient(tie).verdict == "inconclusive"
    # the lower-quartile variant: orientation first for most but not a quarter of the vehicles
    mixed = [{"label": "x", "t_pos": tp, "t_theta": tp - np.where(np.arange(400) < 140, -1.0, 3.0)}]
    assert rule_transient(mixed).verdict == "supported"
    assert rule_transient(mixed, Thresholds(transient_q=0.25)).verdict == "violated"


def test_cli_rejects_bad_input(tmp_path, capsys):
    assert main(["check-theorem6", "--out", str(tmp_path / "o"), "--vehicles", "0"]) == 2
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["check-theorem6", "--out", str(f)]) == 2
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    assert main(["check-theorem6", "--out", str(tmp_path / "full")]) == 2
    assert main(["check-theorem6", "--out", str(tmp_path / "s"), "--seed", "-1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 4 and "--force" in err and "--seed = -1" in err


@pytest.mark.slow
def test_quick_path_end_to_end_on_the_small_tables(tmp_path):
    """The sequential quick path (looks, spending, per-claim decisions, report, figures) on the
    studies' [quick] tables: a smoke test of the machinery, not of the verdicts."""
    from hovercraft_jax.analyses.theorem6 import Theorem6Options, check_theorem6
    from hovercraft_jax.figures.theorem6 import theorem6_figures

    out = tmp_path / "t6"
    names = {c.number: c.figure for c in CLAIMS}
    seen = {}

    def draw(plot, folder):
        seen["meta"] = json.loads((folder / "meta.json").read_text())  # while the figures are drawn
        return theorem6_figures(plot, folder, names)

    argv = ["hovercraft-mc", "check-theorem6", "--quick", "--out", str(out)]
    report = check_theorem6(out, Theorem6Options(quick=True, small=True), command=argv, draw=draw)
    assert [r.claim.number for r in report.results] == list(range(1, 8))
    assert seen["meta"]["kind"] == "theorem6" and seen["meta"]["complete"] is False
    run = json.loads((out / "meta.json").read_text())
    assert run["kind"] == "theorem6" and run["complete"] is True and run["command"] == argv
    assert run["figures"] == [names[n] for n in sorted(names)] and run["quick"] is True
    assert run["outputs"] == ["theorem6.json", "theorem6.md"] and run["started"] <= run["finished"]
    assert sorted(run["inputs"]) == sorted(f"{n}.toml" for n in STUDY_NAMES)
    js = json.loads((out / "theorem6.json").read_text())
    assert sorted(js["claims"], key=int) == [str(i) for i in range(1, 8)]
    md = (out / "theorem6.md").read_text()
    assert "## Pre-registered rules" in md and "Sequential plan" in md
    for num, c in js["claims"].items():
        assert c["verdict"] in VERDICTS
        for key in ("claim", "method", "evidence", "verdict", "conditions", "rule", "sequential"):
            assert c[key] not in (None, "", {}), (num, key)
        assert len(c["sensitivity"]) == len(VARIANTS[int(num)])
        assert set(c["fragile"]) <= {s["variant"] for s in c["sensitivity"]}
        q = c["sequential"]
        assert 1 <= q["look"] <= len(QUICK_PLAN.fractions) and q["runs"] <= 0.25 * q["runs_full"] + 64
        assert f"## {num}. " in md
    meta = js["meta"]
    assert meta["quick"] is True and meta["runs_used"] <= 0.25 * meta["runs_full"] + 200
    # the report's provenance is the run folder's
    assert all(meta[k] == run[k] for k in ("git_commit", "device", "jax", "x64", "cpu")), meta
    figs = sorted(p.name for p in out.glob("theorem6_c*.png"))
    assert len(figs) == 7 and all((out / f).stat().st_size > 1000 for f in figs)
    assert not (out / "sweeps").exists()  # the quick check keeps its results in memory
