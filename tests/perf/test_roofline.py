"""The roofline's counting (XLA's cost with loops at their trip counts, the HLO op count) on
programs whose work is known in closed form, and its fraction-of-peak arithmetic."""

import math

import jax
import jax.numpy as jnp
import pytest

from hovercraft_jax.perf.hlo_cost import Cost, hlo_op_counts, loop_cost, op_summary, step_counts
from hovercraft_jax.perf.roofline import BOUND_THRESHOLD, roofline_fractions, roofline_rows

N, K, T, M = 64, 3, 7, 5  # elements, multiply-adds per element, outer and inner trip counts


def _fma_scan(x):
    """T outer iterations, each M inner iterations of K multiply-adds on N elements."""

    def inner(c, _):
        for _k in range(K):
            c = c * jnp.float32(1.0001) + jnp.float32(0.5)
        return c, None

    def outer(c, _):
        return jax.lax.scan(inner, c, None, length=M)[0], None

    return jax.lax.scan(outer, x, None, length=T)[0]


def _compiled(fn, n=N):
    return jax.jit(fn).lower(jnp.ones(n, jnp.float32)).compile()


def test_loop_cost_counts_every_trip_of_nested_scans():
    compiled = _compiled(_fma_scan)
    # closed form: each inner trip 2KN flops + 1 (its counter), its condition M + 1 compares;
    # each outer trip the inner loop + 1 (its counter), its condition T + 1 compares
    inner = M * (2 * K * N + 1) + (M + 1)
    want = T * (inner + 1) + (T + 1)
    got = loop_cost(compiled.as_text())
    assert got.flops == want
    assert got.transcendentals == 0
    # XLA's own number counts each loop body once: one inner trip, one outer trip
    once = compiled.cost_analysis()["flops"]
    assert once == (2 * K * N + 1) + 1 + 1 + 1
    # the HLO op count agrees and says what the flops are
    ops = op_summary(hlo_op_counts(compiled.as_text()))
    assert ops.flops == want
    assert ops.by_opcode["multiply"] == ops.by_opcode["add"] == T * M * K * N  # float32 only
    assert ops.float_arith == 2 * T * M * K * N
    assert ops.int_bitwise == T * M + T  # the loop counters
    assert ops.compare_select == T * (M + 1) + (T + 1)  # the loop conditions


def test_transcendentals_of_a_sin_cos_scan():
    def fn(x):
        return jax.lax.scan(lambda c, _: (jnp.sin(c) * jnp.cos(c), None), x, None, length=T)[0]

    compiled = _compiled(fn)
    got = loop_cost(compiled.as_text())
    assert got.transcendentals == 2 * N * T
    assert got.flops == T * (N + 1) + (T + 1)  # the product, the counter, the condition
    ops = op_summary(hlo_op_counts(compiled.as_text()))
    assert ops.by_opcode["sine"] == ops.by_opcode["cosine"] == N * T
    assert ops.transcendentals == 2 * N * T


def test_bytes_of_a_streaming_scan():
    n = 4096  # y <- a y + b in a loop: each trip reads and writes the n float32 elements once

    def fn(x):
        return jax.lax.fori_loop(0, T, lambda _, y: y * jnp.float32(0.999) + jnp.float32(0.001), x)

    got = loop_cost(_compiled(fn, n).as_text())
    # + one copy of the argument into the loop's buffer (the loop works in place and the argument
    # is not donated), + the loop counter's and condition's scalars (at most 100 bytes a trip)
    assert 8 * n * (T + 1) <= got.bytes <= 8 * n * (T + 1) + 100 * T
    assert got.flops == T * (2 * n + 1) + (T + 1)


def test_step_counts_divide_by_vehicles_and_samples():
    compiled = _compiled(_fma_scan)
    c = step_counts(compiled, vehicles=N, samples=T)
    total = T * (M * (2 * K * N + 1) + (M + 1) + 1) + (T + 1)
    assert c.per_step.flops == pytest.approx(total / (N * T), rel=1e-12)
    # everything but the outer loop's condition is inside the scan over the T samples
    assert c.scan_share.flops == pytest.approx(1 - (T + 1) / total, rel=1e-12)
    assert c.hlo_ops_per_step.by_opcode["multiply"] == pytest.approx(M * K, rel=1e-12)


def test_loop_cost_refuses_a_loop_of_unknown_length():
    def fn(x):
        return jax.lax.while_loop(lambda c: c[0] < 100.0, lambda c: c * 2.0, x)

    with pytest.raises(ValueError, match="no known trip count"):
        loop_cost(_compiled(fn).as_text())


def test_fraction_of_peak_arithmetic_and_bound():
    per_step = Cost(flops=100.0, transcendentals=2.0, bytes=400.0)
    f = roofline_fractions(per_step, 1e6, Cost(1e9, 1e7, 1e10))
    assert f.achieved == Cost(1e8, 2e6, 4e8)
    assert f.fraction.flops == pytest.approx(0.1) and f.fraction.transcendentals == pytest.approx(0.2)
    assert f.fraction.bytes == pytest.approx(0.04)
    assert f.bound == "overhead"  # nothing near its peak
    assert roofline_fractions(per_step, 1e6, Cost(1.5e8, 1e7, 1e10)).bound == "compute"
    assert roofline_fractions(per_step, 1e6, Cost(1e9, 2.5e6, 1e10)).bound == "transcendental"
    assert roofline_fractions(per_step, 1e6, Cost(1e9, 1e7, 4e8)).bound == "memory"
    # the threshold itself counts as bound
    edge = roofline_fractions(per_step, 1e6, Cost(1e8 / BOUND_THRESHOLD, 1e7, 1e10))
    assert edge.fraction.flops == pytest.approx(BOUND_THRESHOLD) and edge.bound == "compute"


def test_roofline_rows_pick_the_matching_peak():
    peak = {"one_device": 1e9, "process": 2e9, "per_core": 1.25e9}
    roof = {
        "per_step": {"flops": 1000.0, "transcendentals": 10.0, "bytes": 1000.0},
        "peaks": {"fma": peak, "sin": peak, "memory": peak, "memory_cache": {k: 4 * v for k, v in peak.items()}},
        "devices": 2,
        "horizon_s": 20.0,
    }
    rows = [
        {
            "impl": "jax-f32",
            "devices": 2,
            "vehicles": 8192,
            "horizon_s": 20.0,
            "steps_per_s": 1e6,
            "cpu_us_per_step": 2.0,
        },
        {
            "impl": "jax-f32",
            "devices": 1,
            "vehicles": 8192,
            "horizon_s": 20.0,
            "steps_per_s": 1e6,
            "cpu_us_per_step": 1.0,
        },
        {
            "impl": "jax-f32",
            "devices": 2,
            "vehicles": 8192,
            "horizon_s": 80.0,
            "steps_per_s": 1e6,
            "cpu_us_per_step": 1.0,
        },
        {
            "impl": "jax-f64",
            "devices": 2,
            "vehicles": 8192,
            "horizon_s": 20.0,
            "steps_per_s": 1e6,
            "cpu_us_per_step": 1.0,
        },
    ]
    out = roofline_rows({"roofline": roof, "results": rows})
    assert [x.row["devices"] for x in out] == [2, 1]
    w2, c2, w1 = out[0].wall, out[0].cpu, out[1].wall
    assert w2.fraction.flops == pytest.approx(1e9 / 2e9)  # 1000 FLOPs x 1e6 steps/s vs the process peak
    assert w1.fraction.flops == pytest.approx(1e9 / 1e9)  # a one-device row vs the one-device peak
    assert c2.fraction.flops == pytest.approx(1000 / 2e-6 / 1.25e9)  # per CPU-second vs per core
    assert out[0].wall_cache.fraction.bytes == pytest.approx(w2.fraction.bytes / 4)  # against the L3 peak
    assert out[0].wall_cache.fraction.flops == w2.fraction.flops
    assert all(math.isfinite(x) for x in (w2.fraction.bytes, c2.fraction.transcendentals))
