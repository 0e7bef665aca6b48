"""Validation parity: ``--quick`` without ``[quick]`` and a band figure without traces are
errors (never silent substitutions), and the study check and ``RunSettings`` share one
duration rule."""

import subprocess
import sys
import tomllib

import numpy as np
import pytest

from hovercraft_jax.core import RunSettings
from hovercraft_jax.mc import DEFAULT_THRESHOLDS, SUMMARY_COLUMNS, CellSummary, summarise_cell
from hovercraft_jax.study import StudyError, parse_study
from hovercraft_jax.study.store import fmt_value, summary_csv

BASE = """
[study]
name = "v"
vehicles = 4
duration = {duration}
transient = 0.01
trace_dt = {trace_dt}

[sweep]
"reference.radius" = [1.0, 2.0]
"""


def _doc(duration=0.8, trace_dt=0.0, extra=""):
    return tomllib.loads(BASE.format(duration=duration, trace_dt=trace_dt) + extra)


def _error(doc, **kw):
    with pytest.raises(StudyError) as exc:
        parse_study(doc, "v.toml", **kw)
    text = str(exc.value)
    assert "\n" not in text and text.startswith("v.toml: ")
    return text


def test_quick_without_a_quick_table_is_an_error():
    assert "no [quick] table" in _error(_doc(), quick=True)
    assert parse_study(_doc(extra="[quick]\nvehicles = 2\n"), "v.toml", quick=True).settings.vehicles == 2
    parse_study(_doc(), "v.toml")  # without --quick the table is optional


def test_bands_need_error_traces():
    assert _error(_doc(extra="[figures]\nbands = [1]\n")).startswith(
        "v.toml: figures.bands = [1]: allowed is [] when study.trace_dt = 0.0"
    )
    assert parse_study(_doc(trace_dt=0.04, extra="[figures]\nbands = [1]\n"), "v.toml").figures.bands == [1]
    quick = "[figures]\nbands = [1]\n[quick]\ntrace_dt = 0.0\n"
    assert "quick.trace_dt = 0.0" in _error(_doc(trace_dt=0.04, extra=quick))  # [quick] is checked too


@pytest.mark.parametrize("duration", [0.8, 10.0, 10.01, 0.02, 80.0000001, 79.99])
def test_study_and_run_settings_accept_the_same_durations(duration):
    try:
        RunSettings(duration=duration)
        api_ok = True
    except ValueError:
        api_ok = False
    try:
        parse_study(_doc(duration=duration), "v.toml")
        study_ok = True
    except StudyError as exc:
        assert "study.duration = " in str(exc) and "allowed is a positive multiple of run.Ts = 0.04" in str(exc)
        study_ok = False
    assert api_ok == study_ok


@pytest.mark.slow
def test_sweep_quick_without_quick_table_exits_2_and_writes_nothing(tmp_path):
    study = tmp_path / "v.toml"
    study.write_text(BASE.format(duration=0.8, trace_dt=0.0))
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "hovercraft_jax.cli", "sweep", str(study), "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "no [quick] table" in proc.stderr
    assert not out.exists()


def _cell(values):
    return CellSummary.from_mapping(dict(zip(SUMMARY_COLUMNS, values, strict=True)))


def test_swept_values_are_written_as_the_parsed_text():
    doc = _doc(extra="")
    doc["sweep"] = {"reference.radius": [1.4, 2.0], "gains.k": [0.3]}
    study = parse_study(doc, "v.toml")
    row = _cell([4] + [0.5] * (len(SUMMARY_COLUMNS) - 1))
    lines = summary_csv(study, {0: row, 1: row}).splitlines()
    assert [line.split(",")[:2] for line in lines[1:]] == [["1.4", "0.3"], ["2.0", "0.3"]]


def test_float32_metrics_are_written_in_their_shortest_float32_text():
    n = 5
    res = {
        "ult": np.full(n, 0.25, np.float32) + np.float32(0.0001),
        "last_exceed": np.full((n, len(DEFAULT_THRESHOLDS)), np.float32(1.4)),
        "switches": np.zeros((n, 2), np.float32),
        "diverged": np.zeros(n, bool),
    }
    row = summarise_cell(
        res,
        thresholds=DEFAULT_THRESHOLDS,
        duration=2.0,
        transient=1.0,
        d_margin=float(np.float32(0.3)),
        converge_bound=0.5,
    )
    text = dict(zip(SUMMARY_COLUMNS, (fmt_value(v) for v in row.values()), strict=True))
    assert (text["settling_p50"], text["ultimate_max"], text["d_margin"]) == ("1.4", "0.2501", "0.3")
