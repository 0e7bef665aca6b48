"""``hovercraft-mc bench --quick``: the report's structure (not its speed), the configurations and
the children's environments."""

import importlib.util
import json
import math

import pytest

import hovercraft_jax.cli.bench as cli_bench
import hovercraft_jax.perf.bench as bench
import hovercraft_jax.perf.report as report_md
from hovercraft_jax.cli import main
from hovercraft_jax.perf.roofline import roofline_rows
from hovercraft_jax.study.run_folder import load_run
from hovercraft_jax.util.xla_flags import DEVICE_FLAG, VECTOR_FLAG


@pytest.mark.slow  # a child process per row (each compiles): about a minute
def test_bench_quick_json_structure(tmp_path, capsys, monkeypatch):
    # the children share a persistent compilation cache (the roofline child counts the chunk
    # program the jax-f32 child compiled: one compilation less); the parent's JAX is set up already
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(tmp_path / "jax-cache"))
    out = tmp_path / "bench"
    assert main(["bench", "--quick", "--json", "--out", str(out)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report) >= {"machine", "results"}
    m = report["machine"]
    for key in ("cpu_count", "backend", "devices", "device_count", "jax"):
        assert key in m, key
    assert m["cpu_count"] >= 1 and m["device_count"] == len(m["devices"]) >= 1
    rows = report["results"]
    assert {r["impl"] for r in rows} == {"jax-f32", "numpy", "numba-f32"} == set(bench.QUICK["impls"])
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
    # the run folder holds the same report and the table
    run = load_run(out)
    assert run.kind == "bench" and run.meta.complete and run.files == ("benchmarks.json", "benchmarks.md")
    assert run.json("benchmarks.json")["results"] == rows
    md = run.text("benchmarks.md")
    assert "hovercraft-mc bench --quick" in md and "| jax-f32 |" in md and "| numpy |" in md
    # the roofline: per-step counts of the compiled chunk, the peaks, the fractions of the f32 rows
    roof = report["roofline"]
    assert roof["vehicles"] == 256 and roof["devices"] == m["device_count"]
    for key in ("flops", "transcendentals", "bytes"):
        assert math.isfinite(roof["per_step"][key]) and roof["per_step"][key] > 0, key
        assert roof["per_step"][key] >= roof["as_reported_per_step"][key], key
    # XLA counts each loop body once: the loops at their trip counts are several times more, even in
    # this 50-sample run whose per-vehicle draws (outside the loops, counted alike) weigh 1/50 per step
    for key in ("flops", "bytes"):
        assert roof["per_step"][key] > 2 * roof["as_reported_per_step"][key], key
    assert roof["hlo_ops_per_step"]["flops"] == pytest.approx(roof["per_step"]["flops"], rel=1e-9)
    for p in roof["peaks"].values():
        for key in ("one_device", "process", "per_core"):
            assert math.isfinite(p[key]) and p[key] > 0, key
    fr = roofline_rows(report)
    assert [x.row["vehicles"] for x in fr] == [256]
    for x in fr:
        for f in (x.wall.fraction, x.cpu.fraction, x.wall_cache.fraction, x.cpu_cache.fraction):
            assert all(math.isfinite(x) and x > 0 for x in (f.flops, f.transcendentals, f.bytes))
    assert (
        "### Roofline" in md
        and "| FMA chain x*a+b [FLOP/s], 4 KiB per device |" in md
        and md.count("| jax-f32 | ") == 2
    )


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
    monkeypatch.setattr(cli_bench, "run_benchmark", lambda **kw: {"machine": machine, "results": [], "wall_s": 0.0})
    monkeypatch.setattr(report_md, "markdown_table", lambda report: "table\n")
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
    report = bench.run_benchmark(quick=True, devices=1, roofline=False)
    rows = report["results"]
    assert [r["impl"] for r in rows] == [c["impl"] for c in numba_rows] == ["numba-f32"]
    assert all("numba is not installed" in r["skipped"] and math.isnan(r["steps_per_s"]) for r in rows)
    assert "| numba-f32 |" in report_md.markdown_table(report)  # the table still renders


def test_rows_with_xla_default_vectors_only_where_the_run_asks_for_512(monkeypatch):
    monkeypatch.setenv("XLA_FLAGS", f"{VECTOR_FLAG}=512")
    narrow = [c for c in bench.configurations(bench.FULL, 2) if c.get("vector_width")]
    assert [(c["impl"], c["vehicles"], c["vector_width"], c["devices"]) for c in narrow] == [
        ("jax-f32", 8192, 256, 2),
        ("jax-f32", 65536, 256, 2),
    ]
    assert not any(c.get("vector_width") for c in bench.configurations(bench.QUICK, 2))
    monkeypatch.setenv("XLA_FLAGS", f"{DEVICE_FLAG}=2")
    assert not any(c.get("vector_width") for c in bench.configurations(bench.FULL, 2))
    assert report_md.vector_label({"impl": "jax-f32", "vector_width": 256}) == "256"
    assert report_md.vector_label({"impl": "jax-f64", "vector_width": None}) == "default"
    assert report_md.vector_label({"impl": "numba-f32"}) == "-"


def test_child_env_puts_the_rows_device_count_and_vector_width_in_place_of_the_runs():
    run = {"XLA_FLAGS": f"--xla_dump_to=/d {VECTOR_FLAG}=512 {DEVICE_FLAG}=8", "OTHER": "1"}
    env = bench.child_env({"impl": "jax-f32", "devices": 2, "vector_width": 256}, run)
    assert env["XLA_FLAGS"] == f"--xla_dump_to=/d {DEVICE_FLAG}=2 {VECTOR_FLAG}=256" and env["OTHER"] == "1"
    env = bench.child_env({"impl": "jax-f32", "devices": 1}, run)
    assert env["XLA_FLAGS"] == f"--xla_dump_to=/d {VECTOR_FLAG}=512 {DEVICE_FLAG}=1"
    assert bench.child_env({"impl": "numba-f32"}, run) == run and run["XLA_FLAGS"].endswith("=8")
