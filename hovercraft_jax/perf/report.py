"""The benchmark's report as Markdown, and its run folder.

A report is what :func:`~.bench.run_benchmark` returns and ``benchmarks.json`` holds.
:func:`report_markdown` is the text ``hovercraft-mc bench`` prints: the machine line
(:func:`machine_markdown`), the rates with their ratios to the NumPy oracle and the Numba loop
(:func:`markdown_table`) and, when the report has one, the roofline (:func:`roofline_markdown`:
per-step counts, this machine's peaks, the fraction of each reached).  :func:`bench_markdown` is
``benchmarks.md``: a title, the command, that text.  Every one of them is a function of the report
alone, so ``benchmarks.md`` can be rendered again from ``benchmarks.json``.

:func:`save_bench` writes both files into a bench run folder (:class:`~..study.run_folder.RunFolder`
of kind ``bench``): one folder per run, so one machine per folder.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..study.run_folder import RunFolder
from .roofline import BOUND_THRESHOLD, roofline_rows

__all__ = [
    "BENCH_FILES",
    "vector_label",
    "markdown_table",
    "roofline_markdown",
    "machine_markdown",
    "report_markdown",
    "bench_markdown",
    "save_bench",
]

#: the files of a bench run folder besides meta.json (an earlier run's are removed when it opens)
BENCH_FILES = ("benchmarks.json", "benchmarks.md")


def _fmt_rate(x: float) -> str:
    return f"{x / 1e6:.3f} M"


def vector_label(row: Mapping[str, Any]) -> str:
    """The XLA vector-width cell of a row: the bits asked for, "default" (XLA's: 256 on x86),
    "-" for a row that is not JAX."""
    if not row["impl"].startswith("jax"):
        return "-"
    return str(row["vector_width"]) if row.get("vector_width") else "default"


def markdown_table(report: Mapping[str, Any]) -> str:
    """The results as a Markdown table, with the ratios to the NumPy oracle and to the
    float32 Numba loop of the same size and horizon (wall and CPU time)."""
    rows = report["results"]

    def by_size(impl: str, key: str) -> dict[tuple[int, float], float]:
        return {(r["vehicles"], r["horizon_s"]): r[key] for r in rows if r["impl"] == impl}

    numpy_rate, numpy_cpu = by_size("numpy", "steps_per_s"), by_size("numpy", "cpu_us_per_step")
    numba_rate, numba_cpu = by_size("numba-f32", "steps_per_s"), by_size("numba-f32", "cpu_us_per_step")
    lines = [
        "| impl | devices | XLA vectors [bits] | vehicles | horizon [s] | samples timed | steps/s (wall) | "
        "× NumPy (wall) | × numba-f32 (wall) | CPU µs/step | × NumPy (CPU) | × numba-f32 (CPU) | "
        "compile [s] wall / CPU | compilations | peak RSS [MB] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    nan = float("nan")
    for r in rows:
        n = (r["vehicles"], r["horizon_s"])
        ratio = r["steps_per_s"] / numpy_rate[n] if n in numpy_rate else nan
        cratio = numpy_cpu[n] / r["cpu_us_per_step"] if n in numpy_cpu else nan
        nratio = r["steps_per_s"] / numba_rate[n] if n in numba_rate else nan
        ncratio = numba_cpu[n] / r["cpu_us_per_step"] if n in numba_cpu else nan
        lines.append(
            f"| {r['impl']} | {r.get('devices', r.get('threads', '-'))} | {vector_label(r)} | {r['vehicles']} | "
            f"{r['horizon_s']:g} | "
            f"{r['samples_timed']} | {_fmt_rate(r['steps_per_s'])} | {ratio:.2f} | {nratio:.2f} | "
            f"{r['cpu_us_per_step']:.3f} | {cratio:.2f} | {ncratio:.2f} | "
            f"{r['compile_s']:.2f} / {r.get('compile_cpu_s', nan):.2f} | "
            f"{r.get('compilations', '-')} | {r['peak_rss_mb']:.0f} |"
        )
    return "\n".join(lines) + "\n"


def _si(x: float) -> str:
    for k, p in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if abs(x) >= k:
            return f"{x / k:.3g} {p}"
    return f"{x:.3g} "


def roofline_markdown(report: Mapping[str, Any]) -> str:
    """The roofline section of a benchmark report (its ``roofline`` entry and float32 rows)."""
    roof = report["roofline"]
    ps, rep, ops, share = roof["per_step"], roof["as_reported_per_step"], roof["hlo_ops_per_step"], roof["scan_share"]
    peaks = roof["peaks"]
    sh = (lambda f: f"{100 * share[f]:.1f} %") if share else (lambda f: "-")
    lines = [
        f"### Roofline (N = {roof['vehicles']}, chunk {roof['chunk']}, {roof['devices']} device(s), "
        f"{roof['horizon_s']:g} s = {roof['samples']} samples)",
        "",
        "Per vehicle-control-step, counted from the compiled chunk program (one device's program, "
        f"{roof['vehicles_per_device']} vehicles x {roof['samples']} samples). Used below: XLA's cost analysis "
        "with every while loop (the scan over the samples, threefry's rolled loops) counted at its trip count; "
        "`cost_analysis()` as returned counts each loop body once. The HLO op count (each elementwise op of "
        "the optimised HLO x how often its computation runs) is the cross-check and the break-down (no bytes).",
        "",
        "| per step | XLA cost_analysis, loops x trip count (used below) | XLA cost_analysis as returned "
        "(while bodies once) | HLO op count | in the scan body |",
        "|---|---|---|---|---|",
        f"| FLOPs | {ps['flops']:.1f} | {rep['flops']:.2f} | {ops['flops']:.1f} | {sh('flops')} |",
        f"| transcendentals | {ps['transcendentals']:.2f} | {rep['transcendentals']:.3f} | "
        f"{ops['transcendentals']:.2f} | {sh('transcendentals')} |",
        f"| bytes accessed | {ps['bytes']:.0f} | {rep['bytes']:.1f} | - | {sh('bytes')} |",
        "",
        "HLO op count per step: "
        + ", ".join(
            f"{k} {ops[k]:.1f}" for k in ("float_arith", "int_bitwise", "compare_select", "convert") if k in ops
        )
        + "; "
        + ", ".join(f"{k} {v:.2f}" for k, v in ops["by_opcode"].items()),
        "",
        f"| peak (float32) | one device | its cores busy | per core (per CPU-second) | "
        f"process ({roof['devices']} devices) | its cores busy |",
        "|---|---|---|---|---|---|",
    ]
    for name, label in (
        ("fma", "FMA chain x*a+b [FLOP/s]"),
        ("sin", "jnp.sin [calls/s]"),
        ("memory", "a*y+b, main memory [bytes/s]"),
        ("memory_cache", "a*y+b, L3 [bytes/s]"),
    ):
        p = peaks[name]
        size = p["array_bytes"]
        size_s = f"{size / 2**20:g} MiB" if size >= 2**20 else f"{size / 2**10:g} KiB"
        lines.append(
            f"| {label}, {size_s} per device | {_si(p['one_device'])} | {p['one_device_cores']:.2f} | "
            f"{_si(p['per_core'])} | {_si(p['process'])} | {p['process_cores']:.2f} |"
        )
    lines += [
        "",
        "| impl | devices | XLA vectors [bits] | vehicles | steps/s (wall) | FLOP/s (of peak) | "
        "transcendentals/s (of peak) | bytes/s (of main memory / of L3 peak) | bound: main memory / L3 peak | "
        "per CPU-second: FLOPs / "
        "transc. / bytes (memory, L3) of the per-core peaks | bound (CPU): main memory / L3 |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for x in roofline_rows(report):
        r, a, f, c = x.row, x.wall.achieved, x.wall.fraction, x.cpu.fraction
        lines.append(
            f"| {r['impl']} | {r['devices']} | {vector_label(r)} | {r['vehicles']} | {_si(r['steps_per_s'])} | "
            f"{_si(a.flops)} ({100 * f.flops:.1f} %) | {_si(a.transcendentals)} ({100 * f.transcendentals:.1f} %) | "
            f"{_si(a.bytes)} ({100 * f.bytes:.1f} % / {100 * x.wall_cache.fraction.bytes:.1f} %) | "
            f"{x.wall.bound} / {x.wall_cache.bound} | {100 * c.flops:.1f} % / {100 * c.transcendentals:.1f} % / "
            f"{100 * c.bytes:.1f} %, {100 * x.cpu_cache.fraction.bytes:.1f} % | {x.cpu.bound} / {x.cpu_cache.bound} |"
        )
    lines += [
        "",
        f"Bound: the resource with the largest fraction of its peak if that is at least {BOUND_THRESHOLD:g}, "
        "else `overhead`; with the bytes against main-memory bandwidth, then against L3 bandwidth (the engine's "
        "per-device arrays, about 2-3 MB, live in L3). FLOPs in XLA's convention (every non-transcendental "
        "elementwise operation of any dtype, threefry's integer operations included; a multiply-add = 2); the "
        "FMA peak is counted the same way. Bytes: operands + results of each kernel (fusion), not the traffic "
        "inside it. Cores busy: process CPU time / wall time during the peak's run (below 1: other jobs held "
        "the cores); per core = the one-device rate per CPU-second.",
    ]
    return "\n".join(lines) + "\n"


def machine_markdown(report: Mapping[str, Any]) -> str:
    """The machine line of a report: CPUs, platform, JAX backend and devices, NumPy, the load
    average at the last JAX child, the run's ``XLA_FLAGS`` and the run's total wall time [s]."""
    m = report["machine"]
    return (
        f"Machine: {m['cpu_count']} CPUs ({m['platform']}), JAX {m['jax']} backend `{m['backend']}` with "
        f"{m['device_count']} device(s) {', '.join(m['devices'])}; NumPy {m['numpy']}; load average at the "
        f"last JAX child {m['load_average']}; XLA_FLAGS of the run `{m.get('parent_xla_flags', '')}` "
        f"(each JAX child sets its own device count, the 256-bit rows their vector width); "
        f"total {report['wall_s']:.0f} s.\n"
    )


def report_markdown(report: Mapping[str, Any]) -> str:
    """What ``hovercraft-mc bench`` prints: the machine line, the rates table, the roofline (if any)."""
    text = f"{machine_markdown(report)}\n{markdown_table(report)}"
    if report.get("roofline"):
        text += "\n" + roofline_markdown(report)
    return text


def bench_markdown(report: Mapping[str, Any]) -> str:
    """The text of ``benchmarks.md``: a title, the command that made ``report``, :func:`report_markdown`."""
    return f"# Benchmarks\n\nGenerated by `{report['command']}`.\n\n{report_markdown(report)}"


def save_bench(run: RunFolder, report: Mapping[str, Any]) -> tuple[Path, Path]:
    """Write ``report`` into the open bench run folder ``run``: ``benchmarks.json`` (the report,
    indented JSON) and ``benchmarks.md`` (:func:`bench_markdown`); returns their paths."""
    return run.write_json(BENCH_FILES[0], report), run.write_text(BENCH_FILES[1], bench_markdown(report))
