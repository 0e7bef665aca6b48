"""The Theorem 6 report's section on the bound's supremum and tail (the random maximum beside the
adversarial worst found and the tail probabilities), on hand-written worst-case and tail tables:
which tail point answers "P(> random max)", the ratios, and the closing sentence's condition
(every deepest tail level below the worst found)."""

from __future__ import annotations

import pytest

from hovercraft_jax.analyses.theorem6.supremum import load_supremum, supremum_markdown
from hovercraft_jax.cli import main
from hovercraft_jax.study.parse import parse_study, to_toml
from hovercraft_jax.study.run_folder import RunFolder

STUDY = {
    "study": {"name": "wc", "vehicles": 10, "duration": 8.0, "transient": 4.0},
    "scenario": {"reference": {"kind": "circle"}, "init": {"offset": 0.5}},
    "sweep": {"reference.radius": [1.0, 2.0]},
}
WC = (
    "cell,reference.radius,worst_found,mc_vehicles,mc_p99,mc_max,bias_best,random_worst,cem_worst,grad_cem_worst\n"
    "0,1.0,0.30,1000,0.15,0.20,0.25,0.22,0.30,0.29\n"
    "1,2.0,0.50,1000,0.12,0.16,0.40,0.30,0.45,0.50\n"
)
#: a comparison with the rollout adversary: per method its budget, wall time and bests at equal budgets
WC_EQUAL = (
    "cell,reference.radius,worst_found,mc_vehicles,mc_p99,mc_max,bias_best,equal_sims,equal_wall_s,"
    + ",".join(
        f"{m}_{c}" for m in ("cem", "rollout") for c in ("worst", "budget", "wall_s", "at_equal_sims", "at_equal_wall")
    )
    + "\n0,1.0,0.40,1000,0.15,0.20,0.25,700,2.5,0.30,768,2.5,0.29,0.30,0.40,700,9.0,0.40,nan\n"
)


def _tail(deep_r2: float) -> str:
    rows = ["reference.radius,threshold,p_hat,ci_low,ci_high,cov,simulations,levels"]
    for r, pts in (
        (1.0, [(0.18, 1e-2), (0.21, 1e-3), (0.24, 1e-6), (0.27, 0.0)]),
        (2.0, [(0.15, 1e-2), (0.17, 1e-4), (deep_r2, 1e-7)]),
    ):
        rows += [f"{r},{b},{p},{p / 2},{2 * p if p else 1e-9},0.5,1000,3" for b, p in pts]
    return "\n".join(rows) + "\n"


@pytest.fixture
def folders(tmp_path):
    """A worst-case and a tail run folder as their commands leave them (meta.json of their kind)."""
    wc, tail = tmp_path / "wc", tmp_path / "tail"
    with RunFolder(wc, "worst-case").open(command=["worst-case"]) as run:
        run.write_study(parse_study(STUDY, "wc.toml"))
        run.write_text("worstcase.csv", WC)
        run.finish()
    with RunFolder(tail, "tail").open(command=["tail"]) as run:
        run.write_text("tail.csv", _tail(0.2))
        run.finish()
    assert (wc / "study.toml").read_text() == to_toml(parse_study(STUDY, "wc.toml"))
    return wc, tail


def test_section_picks_the_tail_point_above_the_random_max_and_states_the_ratios(folders) -> None:
    wc, tail = folders
    sup = load_supremum(wc, tail)
    c1, c2 = sup.cells
    assert c1.escape == 1.5 and c2.escape == 2.5  # init.offset + R
    assert c1.tail_above(c1.mc_max).threshold == 0.21  # smallest threshold >= 0.20
    assert c2.tail_above(c2.mc_max).threshold == 0.17  # >= 0.16
    assert c1.deepest().threshold == 0.24 and c2.deepest().threshold == 0.2
    text = "\n".join(supremum_markdown(sup))
    assert "| reference.radius = 2 | 0.16 (0.12) of 1000 | 0.4 | **0.5**" in text
    assert "| 3.12 | 0.20 |" in text  # 0.5 / 0.16 and 0.5 / 2.5
    assert "at most 0.20 of the escape level" in text  # max(0.3/1.5, 0.5/2.5)
    assert "P(> random max) is 0.0001 to 0.001" in text
    assert "below the worst found in every cell" in text


def test_the_closing_sentence_needs_every_deepest_level_below_the_worst_found(folders) -> None:
    wc, tail = folders
    (tail / "tail.csv").write_text(_tail(0.6))  # a random vehicle estimated beyond the worst found 0.5
    text = "\n".join(supremum_markdown(load_supremum(wc, tail)))
    assert "0.6 m (P = 1e-07)" in text
    assert "below the worst found" not in text


def test_without_a_tail_folder_the_section_says_so(folders) -> None:
    wc, _ = folders
    text = "\n".join(supremum_markdown(load_supremum(wc)))
    assert "no tail run was given" in text and "| — | — |" in text


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--tail", "."], "--tail = .: allowed only with --worst-case DIR"),
        (["--worst-case", "."], "--worst-case = .: allowed is a run folder with worstcase.csv"),
    ],
)
def test_check_theorem6_refuses_section_folders_in_one_line(tmp_path, monkeypatch, capsys, args, message) -> None:
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    assert main(["check-theorem6", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_the_section_reports_each_method_at_equal_simulations_and_equal_wall_time(folders) -> None:
    wc, _ = folders
    study = {**STUDY, "sweep": {"reference.radius": [1.0]}}
    with RunFolder(wc, "worst-case").open(command=["worst-case"], clear=["worstcase.csv", "study.toml"]) as run:
        run.write_study(parse_study(study, "wc.toml"))
        run.write_text("worstcase.csv", WC_EQUAL)
        run.finish()
    (c,) = load_supremum(wc).cells
    assert c.methods == {"cem": 0.30, "rollout": 0.40} and (c.equal_sims, c.equal_wall_s) == (700.0, 2.5)
    assert c.at_sims == {"cem": 0.29, "rollout": 0.40} and c.budget == {"cem": 768.0, "rollout": 700.0}
    text = "\n".join(supremum_markdown(load_supremum(wc)))
    assert "**0.4** (cross-entropy 0.3; receding-horizon rollout 0.4)" in text
    assert "| reference.radius = 1 | cross-entropy | 768 | 2.5 | 0.3 | 0.29 (at 700) | 0.3 (at 2.5 s) |" in text
    # the rollout's run takes 9 s: at the cross-entropy's 2.5 s it has no window value yet
    assert "| reference.radius = 1 | receding-horizon rollout | 700 | 9 | 0.4 | 0.4 (at 700) | — (at 2.5 s) |" in text
