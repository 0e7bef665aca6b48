"""``hovercraft-mc bench --quick``: the report's structure (not its speed)."""

import importlib.util
import json
import math

import hovercraft_jax.analyses.bench as bench
from hovercraft_jax.cli import main


def test_bench_quick_json_structure(tmp_path, capsys):
    assert main(["bench", "--quick", "--json", "--out", str(tmp_path)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report) >= {"machine", "results"}
    m = report["machine"]
    for key in ("cpu_count", "backend", "devices", "device_count", "jax"):
        assert key in m, key
    assert m["cpu_count"] >= 1 and m["device_count"] == len(m["devices"]) >= 1
    rows = report["results"]
    assert {r["impl"] for r in rows} == {"jax-f32", "jax-f64", "numpy", "numba-f32", "numba-f64"}
    for r in rows:
        for key in ("impl", "vehicles", "horizon_s", "steps_per_s", "compile_s", "peak_rss_mb"):
            assert key in r, key
        assert r["steps_per_s"] > 0 and r["peak_rss_mb"] > 0 and r["compile_s"] >= 0
        assert r["vehicles"] >= 1 and r["horizon_s"] > 0
        if r["impl"] != "numpy":
            assert r["compilations"] <= 1  # one compiled chunk function per child (0 if cached)
            assert r["dtype"] == ("float64" if r["impl"].endswith("f64") else "float32")
        if r["impl"].startswith("numba"):
            assert r["threads"] >= 1 and r["samples_timed"] == round(r["horizon_s"] / 0.04)
    # the files hold the same report and the table
    assert json.loads((tmp_path / "benchmarks.json").read_text())["results"] == rows
    md = (tmp_path / "benchmarks.md").read_text()
    assert "hovercraft-mc bench --quick" in md and "| jax-f32 |" in md and "| numpy |" in md


def test_bench_writes_nothing_without_out(tmp_path, capsys, monkeypatch):
    machine = {
        "cpu_count": 1,
        "platform": "p",
        "jax": "j",
        "backend": "cpu",
        "device_count": 1,
        "devices": ["d"],
        "numpy": "n",
        "load_average": 0,
    }
    monkeypatch.setattr(bench, "run_benchmark", lambda **kw: {"machine": machine, "results": [], "wall_s": 0.0})
    monkeypatch.setattr(bench, "markdown_table", lambda report: "table\n")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "results").mkdir()
    assert main(["bench"]) == 0
    assert "table" in capsys.readouterr().out
    assert list(tmp_path.rglob("*")) == [tmp_path / "results"]


def test_bench_without_numba_reports_skipped_rows(monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "numba" else real(name, *a))
    numba_rows = [c for c in bench.configurations(bench.QUICK, 1) if c["impl"].startswith("numba")]
    monkeypatch.setattr(bench, "configurations", lambda spec, devices: numba_rows)
    report = bench.run_benchmark(quick=True, devices=1)
    rows = report["results"]
    assert [r["impl"] for r in rows] == [c["impl"] for c in numba_rows] and len(rows) == 2
    assert all("numba is not installed" in r["skipped"] and math.isnan(r["steps_per_s"]) for r in rows)
    assert "| numba-f32 |" in bench.markdown_table(report)  # the table still renders
