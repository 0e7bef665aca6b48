"""Theorem 6 checker: the verdict rules on synthetic metrics (each can return
``violated``), and the ``check-theorem6 --quick`` command end to end."""

import json
import time

import numpy as np
import pytest

from hovercraft_jax.analyses.theorem6 import (
    CLAIMS,
    VERDICTS,
    Verdict,
    breakdown_level_per_doubling,
    combine,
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
from hovercraft_jax.mc.stats import rng_from_seed


def _rng(i=0):
    return rng_from_seed(123, i)


def test_combine():
    assert combine(["supported", "supported"]) == "supported"
    assert combine(["supported", "inconclusive"]) == "inconclusive"
    assert combine(["supported", "violated", "inconclusive"]) == "violated"
    assert combine([]) == "inconclusive"


def test_verdict_is_typed_and_serialises_as_before():
    v = Verdict("supported", "a rule", {"x": 1})
    assert v.to_dict() == {"verdict": "supported", "rule": "a rule", "evidence": {"x": 1}}
    w = v.with_evidence(y=2, x=3)
    assert list(w.evidence) == ["x", "y"] and w.evidence["x"] == 3 and v.evidence == {"x": 1}
    with pytest.raises(ValueError):
        Verdict("maybe", "a rule", {})


def test_registry_has_one_entry_per_claim():
    assert [c.number for c in CLAIMS] == list(range(1, 8))
    assert len({c.figure for c in CLAIMS}) == 7 and all(c.figure.endswith(".png") for c in CLAIMS)
    assert all(c.title and c.statement for c in CLAIMS)


def test_boundedness_rule():
    assert rule_boundedness([0, 0], [5000, 5000]).verdict == "supported"
    r = rule_boundedness([0, 1], [5000, 5000])
    assert r.verdict == "violated" and r.evidence["lost"] == 1
    r = rule_boundedness([0], [50])
    assert r.verdict == "inconclusive"
    assert r.evidence["cp_upper"] == pytest.approx(1 - 0.01 ** (1 / 50))


def _samples(p90s, n=500, seed=0):
    # uniform on [0, p90 / 0.9]: its 90th percentile is p90
    rng = _rng(seed)
    return [rng.uniform(0, p / 0.9, n) for p in p90s]


def test_monotone_rule_flags_a_decreasing_bound():
    levels = [0.0, 0.01, 0.05, 0.1]
    r = rule_monotone(levels, _samples([0.02, 0.05, 0.15, 0.1]), rng=_rng(1))
    assert r.verdict == "violated"
    pairs = r.evidence["significant_decreases"]
    assert {(p["low_level"], p["high_level"]) for p in pairs} == {(0.05, 0.1)}
    np.testing.assert_allclose(r.evidence["isotonic"][2], r.evidence["isotonic"][3])


def test_monotone_rule_supports_increasing_and_ignores_noise_sized_dips():
    levels = [0.0, 0.01, 0.05, 0.1]
    assert rule_monotone(levels, _samples([0.02, 0.05, 0.15, 0.3]), rng=_rng(2)).verdict == "supported"
    # a 1 % dip (within sampling noise, below the materiality threshold) is not a violation
    assert rule_monotone(levels, _samples([0.02, 0.05, 0.15, 0.1485]), rng=_rng(3)).verdict == "supported"
    # too few vehicles: inconclusive
    assert rule_monotone(levels, _samples([0.02, 0.05, 0.15, 0.3], n=20), rng=_rng(4)).verdict == "inconclusive"
    with pytest.raises(ValueError):
        rule_monotone([0.1, 0.0], _samples([1, 2]), rng=_rng())


def test_floor_rule():
    levels = [0.0, 0.0005, 0.01, 0.05]
    lvl = _samples([0.01, 0.0105, 0.04, 0.15], seed=5)
    Ts, eps = [0.02, 0.04], [0.02, 0.1]
    good = [_samples([0.01, 0.03], seed=6), _samples([0.015, 0.04], seed=7)]
    r = rule_floor(levels, lvl, Ts, eps, good, rng=_rng(5))
    assert r.verdict == "supported" and not r.evidence["significant_decreases"]
    assert "b(0.05)" in r.rule
    # the rule's text names the nominal level it was given
    r01 = rule_floor(levels, lvl, Ts, eps, good, rng=_rng(5), nominal_level=0.01)
    assert "b(0.01)" in r01.rule and "b(0.05)" not in r01.rule and r01.evidence["nominal_level"] == 0.01
    assert r.evidence["loglog_slopes"]["p_eps"] > 0 and r.evidence["loglog_slopes"]["p_Ts"] > 0
    # a floor that falls as eps grows is reported (eq. 39 only bounds it from above) ...
    down = [_samples([0.03, 0.01], seed=8), _samples([0.05, 0.015], seed=9)]
    r = rule_floor(levels, lvl, Ts, eps, down, rng=_rng(6))
    assert {d["axis"] for d in r.evidence["significant_decreases"]} == {"eps"}
    # ... but a bound that does not vanish, or a floor independent of eps and Ts, is a violation
    no_vanish = _samples([0.2, 0.2, 0.18, 0.15], seed=10)
    assert rule_floor(levels, no_vanish, Ts, eps, good, rng=_rng(7)).verdict == "violated"
    flat = [_samples([0.01, 0.0101], seed=11), _samples([0.0102, 0.0101], seed=12)]
    assert rule_floor(levels, lvl, Ts, eps, flat, rng=_rng(8)).verdict == "violated"
    # eps matters, Ts does not: inconclusive
    eps_only = [_samples([0.01, 0.03], seed=13), _samples([0.0101, 0.0302], seed=14)]
    assert rule_floor(levels, lvl, Ts, eps, eps_only, rng=_rng(9)).verdict == "inconclusive"


def test_breakdown_level_and_smallness_rule():
    levels = [0.05, 0.1, 0.2, 0.4, 0.6]
    # linear (ratio 2 per doubling) then a 20x jump from 0.2 to 0.4
    a, ratios = breakdown_level_per_doubling(levels, [0.1, 0.2, 0.4, 8.0, 9.0], [0, 0, 0, 0, 0])
    assert a == 0.4
    assert ratios[1] == pytest.approx(2.0) and ratios[3] == pytest.approx(20.0)
    assert breakdown_level_per_doubling(levels, [0.1, 0.2, 0.4, 0.8, 1.2], [0, 0, 0.02, 0, 0])[0] == 0.2
    assert breakdown_level_per_doubling(levels, [0.1, 0.2, 0.4, 0.8, 1.2], [0] * 5)[0] is None
    r = rule_smallness(levels, [0.1, 0.2, 0.4, 8.0, 9.0], [0] * 5, U1=0.5)
    assert r.verdict == "supported" and r.evidence["a_star_over_U1"] == pytest.approx(0.8)
    assert rule_smallness(levels, [0.1, 0.2, 0.4, 0.8, 1.2], [0] * 5, U1=0.5).verdict == "violated"
    assert rule_smallness(levels[:3], [0.1, 0.2, 0.4], [0] * 3, U1=0.5).verdict == "inconclusive"
    assert rule_smallness(levels, [0.1, 0.2, 0.4, 0.8, 1.2], [0.5] * 5, U1=0.5).verdict == "inconclusive"


def test_region_of_attraction():
    assert region_of_attraction([0.5, 1, 2, 4], [1, 1, 0.995, 0.9]) == 2
    assert region_of_attraction([0.5, 1, 2, 4], [1, 0.5, 1, 1]) == 0.5
    assert region_of_attraction([0.5, 1], [0.9, 1]) == 0.0


def test_tradeoff_rule():
    k, lam, r0 = [1.0, 4.0], [1.0], [0.5, 2.0, 4.0]
    cp = np.array([[[1.0, 1.0, 1.0]], [[1.0, 0.9, 0.8]]])
    small_b = [[_samples([0.15], seed=11)[0]], [_samples([0.08], seed=12)[0]]]
    r = rule_tradeoff(k, lam, r0, cp, small_b, rng=_rng(8))
    assert r.verdict == "supported" and r.evidence["roa"] == [[4.0], [0.5]]
    # larger gain with a larger region of attraction contradicts Remark 7
    cp_bad = np.array([[[1.0, 0.9, 0.8]], [[1.0, 1.0, 1.0]]])
    assert rule_tradeoff(k, lam, r0, cp_bad, small_b, rng=_rng(9)).verdict == "violated"
    # larger gain with a larger bound also contradicts it
    big_b = [[_samples([0.08], seed=13)[0]], [_samples([0.15], seed=14)[0]]]
    assert rule_tradeoff(k, lam, r0, cp, big_b, rng=_rng(10)).verdict == "violated"
    # same ROA: inconclusive
    assert rule_tradeoff(k, lam, r0, np.ones((2, 1, 3)), small_b, rng=_rng(11)).verdict == "inconclusive"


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


def test_dfeasibility_rule():
    edge_high = [
        _cell6("a", 0.5, 0.8, 0.02, 0.2, seed=1),
        _cell6("b", 0.5, 1.0, 0.1, 0.14, seed=2),
        _cell6("c", 0.5, 4.0, 0.24, 0.15, seed=3),
        _cell6("d", 0.5, 0.6, -0.1, 0.25, seed=4),
    ]
    r = rule_dfeasibility(edge_high, rng=_rng(12))
    assert r.verdict == "supported" and r.evidence["converged_outside"] == ["d"]
    edge_low = [_cell6("a", 0.5, 0.8, 0.02, 0.1, seed=1), *edge_high[1:]]
    assert rule_dfeasibility(edge_low, rng=_rng(13)).verdict == "violated"
    not_conservative = edge_high[:3] + [_cell6("d", 0.5, 0.6, -0.1, 0.25, conv=0.5, seed=4)]
    assert rule_dfeasibility(not_conservative, rng=_rng(14)).verdict == "inconclusive"
    # a speed whose D-feasible set keeps a wide margin is reported but not scored
    wide = [
        _cell6("w1", 0.25, 0.3, 0.44, 0.13, seed=5),
        _cell6("w2", 0.25, 1.0, 0.6, 0.22, seed=6),
        _cell6("w3", 0.25, 4.0, 0.62, 0.28, seed=7),
    ]
    r = rule_dfeasibility(edge_high + wide, rng=_rng(15))
    assert r.verdict == "supported"
    slow = [p for p in r.evidence["per_speed"] if p["speed"] == 0.25][0]
    assert slow["result"] == "n/a" and slow["spearman_margin_p90"] == pytest.approx(1.0)


def test_transient_rule():
    rng = _rng(15)
    tp = rng.uniform(8, 12, 400)
    first = [{"label": "x", "t_pos": tp, "t_theta": tp - rng.uniform(2, 4, 400)}]
    assert rule_transient(first, rng=_rng(16)).verdict == "supported"
    later = [{"label": "x", "t_pos": tp, "t_theta": tp + rng.uniform(2, 4, 400)}]
    assert rule_transient(later, rng=_rng(17)).verdict == "violated"
    tie = [{"label": "x", "t_pos": tp, "t_theta": tp.copy()}]
    assert rule_transient(tie, rng=_rng(18)).verdict == "inconclusive"


def test_cli_rejects_bad_input(tmp_path, capsys):
    assert main(["check-theorem6", "--out", str(tmp_path / "o"), "--vehicles", "0"]) == 2
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["check-theorem6", "--out", str(f)]) == 2
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    assert main(["check-theorem6", "--out", str(tmp_path / "full")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 3 and "--force" in err


def test_check_theorem6_quick_end_to_end(tmp_path, capsys):
    out = tmp_path / "t6"
    t0 = time.perf_counter()
    assert main(["check-theorem6", "--quick", "--out", str(out)]) == 0
    wall = time.perf_counter() - t0
    assert wall < 170, wall
    report = json.loads((out / "theorem6.json").read_text())
    assert sorted(report["claims"], key=int) == [str(i) for i in range(1, 8)]
    md = (out / "theorem6.md").read_text()
    for num, c in report["claims"].items():
        assert c["verdict"] in VERDICTS
        for key in ("claim", "method", "evidence", "verdict", "conditions", "rule"):
            assert c[key] not in (None, "", {}), (num, key)
        assert f"## {num}. " in md
    figs = sorted(p.name for p in out.glob("theorem6_c*.png"))
    assert len(figs) == 7
    for name in figs:
        assert f"]({name})" in md
        assert (out / name).stat().st_size > 1000
    assert not list(out.glob("sweeps/*/cells"))
    assert report["meta"]["quick"] is True
    stdout = capsys.readouterr().out
    assert stdout.count("claim ") == 7
