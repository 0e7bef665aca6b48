"""Adaptive sample sizes (``study.target_ci``): each cell runs rounds of vehicles until the 95 %
order-statistic interval of its p90 of ``ult`` is narrower than W, or MAX vehicles.

One tiny study (short horizon, rounds of 40, MAX = 100, so the last round is partial) whose three
cells differ only in the start spread: the narrow one stops after one round, the middle one after
two, the wide one runs to MAX.  Every run uses chunk shape 40, so one compiled program serves the
whole file."""

import json
import tomllib

import numpy as np
import pytest

from hovercraft_jax.cli import main
from hovercraft_jax.mc.stats import quantile_order_ci
from hovercraft_jax.study import StudyError, parse_study, run_cell_config, run_study

R, MAX, W = 40, 100, 0.058
STUDY = f"""
[study]
name = "adapt"
seed = 5
vehicles = {MAX}
round_vehicles = {R}
chunk = 40
duration = 1.0
transient = 0.5
target_ci = {W}

[scenario]
noise.level = 0.01
run.substeps = 1

[sweep]
"init.offset" = [0.02, 0.4, 0.8]
"""


def _study(**settings):
    data = tomllib.loads(STUDY)
    data["study"].update(settings)
    return parse_study(data, "adapt.toml")


def _expected_n(whole):
    """The stopping rule applied, independently, to the prefixes of one whole run of MAX vehicles:
    the first round end n (40, 80, then MAX) where the interval of the p90 of the non-diverged
    vehicles' ult is finite and narrower than W, else MAX."""
    for n in (R, 2 * R, MAX):
        ult, div = whole["ult"][:n], whole["diverged"][:n]
        lo, hi = quantile_order_ci(ult[~div], 0.9, conf=0.95)
        if np.isfinite(hi - lo) and hi - lo < W:
            return n
    return MAX


@pytest.fixture(scope="module")
def adaptive_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("adaptive") / "a"
    res = run_study(_study(), out)
    return out, res


def test_each_cell_stops_where_the_rule_says_on_the_whole_run(adaptive_run):
    out, res = adaptive_run
    assert res.complete
    study = _study()
    whole = [run_cell_config(study, i, cfg, vehicles=MAX) for i, cfg in enumerate(study.cells())]
    expected = [_expected_n(w) for w in whole]
    assert expected == [R, 2 * R, MAX]  # the parameters force one early stop, one later, one at MAX
    assert [res.rows[i].vehicles for i in range(3)] == expected
    meta = json.loads((out / "meta.json").read_text())
    cells = meta["adaptive"]["cells"]
    assert [cells[str(i)]["vehicles"] for i in range(3)] == expected
    assert cells["0"]["stopped"].startswith("interval width ") and cells["0"]["stopped"].endswith(f" < {W:g}")
    assert cells["2"]["stopped"] == "reached MAX" and cells["2"]["width"] >= W
    # the vehicles a cell used are the first n of its key stream, bit for bit
    z = np.load(out / "samples.npz")
    assert z["cell_vehicles"].dtype == np.int64 and list(z["cell_vehicles"]) == expected
    assert z["ult"].shape == (3, MAX) and z["X0"].shape == (3, MAX, 6)
    for i, n in enumerate(expected):
        assert np.array_equal(z["ult"][i, :n], whole[i]["ult"][:n])
        assert np.array_equal(z["X0"][i, :n], whole[i]["X0"][:n])
        assert np.isnan(z["ult"][i, n:]).all() and not z["diverged"][i, n:].any()  # padding
        assert (z["switches"][i, n:] == 0).all()


def test_rerun_with_another_chunk_and_resume_are_the_same_run(adaptive_run, tmp_path):
    out, _ = adaptive_run
    b = tmp_path / "b"
    run_study(_study(), b, chunk=500)  # rounds do not depend on the chunk (shape min(chunk, R) = 40: no recompile)
    names = ["summary.csv", "samples.npz", "study.toml", *(f"cells/{i:05d}.npz" for i in range(3))]
    for name in names:
        assert (out / name).read_bytes() == (b / name).read_bytes(), name
    calls = {"n": 0}

    def stop():  # polled once per round (one chunk each) and after each cell: stops in cell 1's 2nd round
        calls["n"] += 1
        return calls["n"] >= 4

    c = tmp_path / "c"
    part = run_study(_study(), c, stop=stop)
    assert not part.complete and sorted(part.rows) == [0]  # cell 1 had not stopped: no cell file
    assert not (c / "cells" / "00001.npz").exists()
    done = run_study(_study(), c, resume=True)
    assert done.computed == (1, 2) and done.reused == (0,)
    for name in names:
        assert (out / name).read_bytes() == (c / name).read_bytes(), name
    meta = json.loads((c / "meta.json").read_text())
    assert meta["adaptive"] == json.loads((out / "meta.json").read_text())["adaptive"]  # reused cell 0's reason


def test_target_round_and_max_are_part_of_the_study():
    from hovercraft_jax.study import same_study, to_toml

    text = to_toml(_study())
    assert f"target_ci = {W}" in text and f"round_vehicles = {R}" in text
    assert not same_study(text, _study(target_ci=0.07))
    assert not same_study(text, _study(round_vehicles=20))
    assert not same_study(text, _study(vehicles=120))
    assert same_study(text, _study(chunk=7))
    plain = to_toml(_study(target_ci=0.0, round_vehicles=250))  # off: nothing written (old folders resume)
    assert "target_ci" not in plain and "round_vehicles" not in plain
    with pytest.raises(StudyError, match=r"adapt.toml: study.vehicles = 30: allowed is at least study.round_vehicles"):
        _study(vehicles=30)


def test_cli_bad_target_is_one_line_exit_2(adaptive_run, tmp_path, capsys):
    out, _ = adaptive_run
    f = tmp_path / "s.toml"
    f.write_text(STUDY.replace(f"target_ci = {W}\n", ""))
    for bad in ("0", "-0.1", "nan"):
        with pytest.raises(SystemExit) as exc:  # argparse's one-line error
            main(["sweep", str(f), "--out", str(tmp_path / "x"), "--target-ci", bad])
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip()
        assert "--target-ci" in err and len(err.splitlines()) == 1
    assert main(["sweep", str(f), "--out", str(tmp_path / "x"), "--target-ci", "0.05", "--vehicles", "30"]) == 2
    err = capsys.readouterr().err.strip()
    assert "study.vehicles (from --vehicles) = 30" in err and len(err.splitlines()) == 1
    # --resume compares the target: another W is another study; the same W resumes (nothing to compute)
    args = ["sweep", str(f), "--out", str(out), "--resume", "--x64", "--no-figures", "--target-ci"]
    assert main([*args, "0.07"]) == 2
    assert "holds a different study" in capsys.readouterr().err
    assert main([*args, str(W)]) == 0
    assert "0 cells computed, 3 reused" in capsys.readouterr().out
