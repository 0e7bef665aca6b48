"""The breakdown definition shared by claim 4 and the sweep figures: each level decided by a
two-sided Clopper–Pearson interval of its converged fraction against 90 %."""

import pytest

from hovercraft_jax.mc.breakdown import BREAK_CONVERGED, breakdown_level, level_state


def test_level_state_closed_forms_at_all_and_none_converged():
    # all n converged: the lower end is (0.025)^(1/n); >= 0.9 from n = 36 on (0.025^(1/35) = 0.8999)
    assert level_state(36, 36) == "intact" and level_state(35, 35) == "undecided"
    assert 0.025 ** (1 / 36) >= BREAK_CONVERGED > 0.025 ** (1 / 35)
    # none converged: the upper end is 1 - 0.025^(1/n) < 0.9 for every n >= 2
    assert level_state(0, 2) == "broken" and level_state(0, 1) == "undecided"
    assert level_state(0, 0) == "undecided"


def test_level_state_at_the_threshold_is_undecided():
    assert level_state(900, 1000) == "undecided"
    assert level_state(990, 1000) == "intact" and level_state(800, 1000) == "broken"
    assert level_state(600, 1000, prob=0.5) == "intact"


def test_breakdown_level_in_any_order():
    b = breakdown_level([0.4, 0.1, 0.2, 0.05], [100, 1000, 1000, 1000], [1000] * 4)
    assert b.a_star == 0.4 and b.last_intact == 0.2 and b.states == ("broken", "intact", "intact", "intact")
    # an undecided level ends the run of intact levels below a*
    b = breakdown_level([0.05, 0.1, 0.2, 0.4], [1000, 900, 1000, 0], [1000] * 4)
    assert b.a_star == 0.4 and b.last_intact == 0.05
    none = breakdown_level([0.05, 0.1], [1000, 1000], [1000, 1000])
    assert none.a_star is None and none.last_intact == pytest.approx(0.1)
