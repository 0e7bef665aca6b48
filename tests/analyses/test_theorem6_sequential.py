"""The sequential plan of ``check-theorem6 --quick`` keeps its stated error probability under
repeated looks: simulated on a known distribution, with the plan's looks and spending."""

import numpy as np

from hovercraft_jax.analyses.theorem6 import DEFAULT, QUICK_PLAN
from hovercraft_jax.mc.stats import clopper_pearson_upper, quantile_order_ci

REPS = 4000


def _miss_rate(x, q, truth, confs, ns):
    """Fraction of the rows of ``x`` whose order-statistic interval of the first n values misses
    ``truth`` at some look (NaN ends never miss)."""
    miss = np.zeros(x.shape[0], bool)
    for n, conf in zip(ns, confs, strict=True):
        lo, hi = quantile_order_ci(x[:, :n], q, conf=conf, axis=1)
        miss |= (lo > truth) | (hi < truth)
    return float(miss.mean())


def test_quantile_intervals_keep_their_level_over_the_looks():
    """Exponential(1), p90 = ln 10; a full cell of 1000 vehicles looked at 100, 150, 200, 250.
    With the plan's spending the chance that some look's interval misses the p90 is at most
    0.05 (Bonferroni); the same looks each at 95 % miss more often."""
    rng = np.random.default_rng(20261217)
    x = rng.exponential(1.0, size=(REPS, 250))
    truth = np.log(10.0)
    ns = [QUICK_PLAN.vehicles(j, 1000) for j in range(len(QUICK_PLAN.fractions))]
    spent = [DEFAULT.spent(s).conf for s in QUICK_PLAN.spend]
    miss = _miss_rate(x, 0.9, truth, spent, ns)
    naive = _miss_rate(x, 0.9, truth, [DEFAULT.conf] * len(ns), ns)
    se = np.sqrt(0.05 * 0.95 / REPS)
    assert miss <= 0.05 + 3 * se, miss
    assert naive > miss and naive > 0.05, (naive, miss)


def test_zero_failure_decision_keeps_its_level_over_the_looks():
    """Claim 1 declares 'supported' at the first look with no failure and a spent one-sided
    Clopper–Pearson bound <= tol.  With the true failure rate at tol, that wrong decision must
    happen with probability <= 1 - cp_conf over all looks together."""
    tol, full = 1e-3, 21000
    ns = [QUICK_PLAN.vehicles(j, 1000) * 21 for j in range(len(QUICK_PLAN.fractions))]
    confs = [DEFAULT.spent(s).cp_conf for s in QUICK_PLAN.spend]
    # P(decide at look j) <= P(0 failures in n_j runs) when the bound passes; sum over the looks
    p_wrong = sum((1 - tol) ** n for n, c in zip(ns, confs, strict=True) if clopper_pearson_upper(0, n, c) <= tol)
    assert p_wrong <= 1 - DEFAULT.cp_conf
    # ... and by simulation of the failure counts (cumulative, one stream per replication)
    rng = np.random.default_rng(7)
    fails = rng.random((REPS, ns[-1])) < tol
    wrong = 0
    for r in fails:
        for n, c in zip(ns, confs, strict=True):
            if not r[:n].any() and clopper_pearson_upper(0, n, c) <= tol:
                wrong += 1
                break
    assert wrong / REPS <= 1 - DEFAULT.cp_conf + 3 * np.sqrt(0.01 * 0.99 / REPS)
    assert full > ns[-1]
