import json
import re
import tomllib

import numpy as np
import pytest

from hovercraft_jax.cli import main
from hovercraft_jax.mc import SUMMARY_COLUMNS, settling_times, summarise_cell
from hovercraft_jax.study import CellSummary, parse_study, run_study, same_study, to_toml
from hovercraft_jax.study.store import read_summary, summary_csv

UTC_SECOND = re.compile(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ")  # ISO 8601, UTC, to the second


def _meta(out):
    return json.loads((out / "meta.json").read_text())


STUDY = """
[study]
name = "t"
seed = 3
vehicles = 300
chunk = 300
duration = 6.0
transient = 3.0

[scenario]
noise.level = 0.02
disturbance.level = 0.02
run.substeps = 1  # one RK4 step per period: a shorter compilation (no number here depends on it)

[sweep]
"reference.radius" = [1.0, 2.0]
"""


def _study(**settings):
    data = tomllib.loads(STUDY)
    data["study"].update(settings)
    return parse_study(data, "t.toml")


@pytest.mark.slow
def test_summary_is_bit_identical_for_chunk_sizes(tmp_path):
    a = run_study(_study(chunk=300), tmp_path / "a")
    b = run_study(_study(chunk=128), tmp_path / "b")
    assert a.complete and b.complete
    assert (tmp_path / "a" / "summary.csv").read_bytes() == (tmp_path / "b" / "summary.csv").read_bytes()
    za, zb = np.load(tmp_path / "a" / "samples.npz"), np.load(tmp_path / "b" / "samples.npz")
    for k in za.files:
        assert np.array_equal(za[k], zb[k], equal_nan=True), k
    meta = json.loads((tmp_path / "a" / "meta.json").read_text())
    assert meta["compilations"] <= 1  # one compiled function serves both cells (0 if cached)
    assert meta["complete"] and meta["cells_done"] == 2


def test_resume_after_stop_gives_identical_files(tmp_path):
    ref = run_study(_study(), tmp_path / "ref")
    calls = {"n": 0}

    def stop_after_first_cell():
        calls["n"] += 1
        return calls["n"] >= 5  # polled after each of 3 chunks and after each cell: stop inside cell 1

    # chunk 128: 3 chunks per cell (the last padded), and the chunk function of the test above
    part = run_study(_study(chunk=128), tmp_path / "r", stop=stop_after_first_cell)
    assert not part.complete and not part.finished
    assert len((tmp_path / "r" / "summary.csv").read_text().splitlines()) == 2  # header + cell 0
    meta = _meta(tmp_path / "r")  # the interrupted run's folder says so
    assert meta["kind"] == "sweep" and meta["complete"] is False and meta["cells_complete"] is False
    assert meta["command"] == [] and UTC_SECOND.fullmatch(meta["started"]) and meta["finished"] is None
    assert meta["cells_done"] == 1 and meta["outputs"] == ["study.toml", "summary.csv"]
    done = run_study(_study(chunk=128), tmp_path / "r", resume=True, command=["resume"])
    assert done.complete and done.finished and done.reused == (0,) and done.computed == (1,)
    assert (tmp_path / "r" / "summary.csv").read_bytes() == (tmp_path / "ref" / "summary.csv").read_bytes()
    meta = _meta(tmp_path / "r")
    assert meta["complete"] is True and meta["command"] == ["resume"] and meta["cells_reused"] == [0]
    assert UTC_SECOND.fullmatch(meta["finished"]) and meta["started"] <= meta["finished"]
    # a fresh run into the folder removes the earlier results first (stopped after its first chunk)
    fresh = run_study(_study(chunk=128), tmp_path / "r", stop=lambda: True)
    assert not fresh.complete and not (tmp_path / "r" / "samples.npz").exists()
    assert not list((tmp_path / "r").glob("cells/*.npz"))
    assert (tmp_path / "r" / "summary.csv").read_text().count("\n") == 1  # the header alone
    assert _meta(tmp_path / "r")["complete"] is False
    del ref


def test_cli_sweep_two_cells_writes_exact_columns(tmp_path):
    study = tmp_path / "s.toml"
    # 128 vehicles in one chunk of 128: the chunk function the tests above compiled
    study.write_text(STUDY.replace("vehicles = 300", "vehicles = 128").replace("chunk = 300", "chunk = 128"))
    out = tmp_path / "out"
    assert main(["sweep", str(study), "--out", str(out)]) == 0
    header = (out / "summary.csv").read_text().splitlines()[0].split(",")
    assert header == ["reference.radius", *SUMMARY_COLUMNS]
    assert list(SUMMARY_COLUMNS) == [
        "vehicles",
        "diverged_frac",
        "converged_frac",
        "converged_ci_low",
        "converged_ci_high",
        "ultimate_mean",
        "ultimate_p50",
        "ultimate_p50_ci_low",
        "ultimate_p50_ci_high",
        "ultimate_p90",
        "ultimate_p90_ci_low",
        "ultimate_p90_ci_high",
        "ultimate_p99",
        "ultimate_max",
        "exceed_eps99",
        "settling_p50",
        "settling_p90",
        "switch_rate",
        "d_margin",
    ]
    rows = (out / "summary.csv").read_text().splitlines()[1:]
    assert len(rows) == 2
    for name in ("samples.npz", "study.toml", "meta.json", "t_ultimate.png"):
        assert (out / name).exists(), name
    meta = _meta(out)
    assert meta["kind"] == "sweep" and meta["command"] == ["hovercraft-mc", "sweep", str(study), "--out", str(out)]
    assert meta["complete"] is True and meta["figures"] == ["t_ultimate.png"]
    assert UTC_SECOND.fullmatch(meta["started"]) and UTC_SECOND.fullmatch(meta["finished"])
    z = np.load(out / "samples.npz")
    assert z["ult"].shape == (2, 128) and z["vehicle.m"].shape == (2, 128) and z["X0"].shape == (2, 128, 6)
    # non-empty output folder without --resume/--force: exit 2
    assert main(["sweep", str(study), "--out", str(out)]) == 2
    # --resume with another chunk size is the same study (the chunk changes no number; tests run in float64)
    before = (out / "summary.csv").read_bytes()
    assert main(["sweep", str(study), "--out", str(out), "--resume", "--chunk", "32", "--x64"]) == 0
    assert (out / "summary.csv").read_bytes() == before
    # ... but another seed is not
    assert main(["sweep", str(study), "--out", str(out), "--resume", "--seed", "4", "--x64"]) == 2


def test_same_study_ignores_only_the_chunk():
    a = _study(chunk=300)
    assert same_study(to_toml(a), _study(chunk=7))
    assert not same_study(to_toml(a), _study(seed=4))
    assert not same_study(to_toml(a), _study(vehicles=299))


def test_summary_csv_round_trip(tmp_path):
    study = _study()
    row = CellSummary.from_mapping({c: (3 if c == "vehicles" else 0.1 + k) for k, c in enumerate(SUMMARY_COLUMNS)})
    assert row.d_margin == 0.1 + SUMMARY_COLUMNS.index("d_margin") and row.values()[0] == 3
    (tmp_path / "summary.csv").write_text(summary_csv(study, {1: row}))
    assert read_summary(tmp_path, study) == {1: ["2.0", "3", *(repr(0.1 + k) for k in range(1, len(SUMMARY_COLUMNS)))]}


def test_summary_statistics_from_synthetic_metrics():
    n = 200
    ult = np.linspace(0.01, 0.2, n)
    thr = np.geomspace(1e-3, 20.0, 88)
    last = np.where(thr[None, :] < 3 * ult[:, None], 5.0, -1.0)  # exceeded until t = 5 s below 3 ult
    res = {"ult": ult, "last_exceed": last, "diverged": np.zeros(n, bool), "switches": np.ones((n, 2), int) * 10}
    row = summarise_cell(res, thresholds=thr, duration=80.0, transient=40.0, d_margin=0.2, converge_bound=0.5)
    assert row.vehicles == n and row.diverged_frac == 0.0
    assert row.ultimate_max == pytest.approx(0.2)
    assert row.ultimate_p50 == pytest.approx(np.median(ult))
    assert row.exceed_eps99 == pytest.approx(1 - 0.01 ** (1 / n))  # order-statistics guarantee
    assert row.switch_rate == pytest.approx(20 / 40.0)
    assert row.settling_p50 == 5.0  # 1.5 ult < 3 ult: still exceeded at 5 s
    # a diverged vehicle is counted, never averaged in
    res["diverged"] = np.arange(n) == 0
    res["ult"] = ult.copy()
    res["ult"][0] = 1e9
    row = summarise_cell(res, thresholds=thr, duration=80.0, transient=40.0, d_margin=0.2, converge_bound=0.5)
    assert row.diverged_frac == pytest.approx(1 / n) and row.ultimate_max == pytest.approx(0.2)
    assert row.exceed_eps99 == pytest.approx(1 - 0.01 ** (1 / (n - 1)))


def test_settling_time_reads_largest_threshold_below_target():
    thr = np.asarray([0.1, 0.2, 0.4, 0.8])
    res = {"ult": np.asarray([0.1, 0.3]), "last_exceed": np.asarray([[9.0, 4.0, 1.0, -1.0], [9.0, 8.0, 7.0, 2.0]])}
    # 1.5 * 0.1 = 0.15 -> threshold 0.1 -> 9 s; 1.5 * 0.3 = 0.45 -> threshold 0.4 -> 7 s
    np.testing.assert_array_equal(settling_times(res, thr), [9.0, 7.0])
