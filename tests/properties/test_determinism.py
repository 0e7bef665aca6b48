"""Property 6: determinism and batch independence.

A vehicle's run is a function of its own key and parameters only.  Keys come from
:func:`hovercraft_jax.core.keys.vehicle_key` ``(seed, cell, global index)`` with the
``noise`` and ``disturbance`` streams (the disturbance is drawn from its stream with
:func:`~hovercraft_jax.draw_disturbance`), exactly as a study derives them.  Then:

* the same batch run twice gives bit-identical outputs;
* any chunking of the batch into consecutive chunks (sizes from ``CHUNK_SIZES``; each
  distinct size is one compilation, so the menu is small) concatenates to the batch;
* any permutation of the batch permutes the outputs, and a vehicle placed among
  other vehicles ("strangers") gives its own run unchanged;
* each vehicle run alone (a batch of one) gives bit-identically its row of the batch
  (a separate test: a batch of one is the one size XLA compiles without the batch
  dimension, so it is the likeliest to round differently).

All comparisons use ``np.array_equal`` on every field of the
:class:`~hovercraft_jax.StepOutput`.  Noise is non-zero so that a key mix-up shows.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import hypothesis.strategies as st
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, note, settings

from hovercraft_jax import (
    Circle,
    Gains,
    RunSettings,
    Scenario,
    StepOutput,
    VehicleParams,
    draw_disturbance,
    simulate_batch,
)
from hovercraft_jax.core.keys import stream, vehicle_key

from .strategies import unit
from .support import BATCH_HEALTH, FULL_AXES, stack_trees

#: a hypothesis suite: in the whole run (CI), not the edit loop (`-m "not slow"`)
pytestmark = pytest.mark.slow

N = 16
N_SAMPLES = 1000
RUN = RunSettings(duration=40.0)
CHUNK_SIZES = (2, 7)
FIELDS = [f.name for f in dataclasses.fields(StepOutput)]


@dataclass(frozen=True)
class KeyedVehicle:
    """One vehicle of a keyed batch: its reference circle, start, noise amplitude and
    disturbance level; keys from ``vehicle_key(seed, cell, index)``."""

    radius: float
    speed: float
    X0: tuple
    noise: float
    level: float


@st.composite
def keyed_vehicles(draw) -> KeyedVehicle:
    return KeyedVehicle(
        radius=draw(unit(0.8, 3.0)),
        speed=draw(unit(0.1, 0.6)),
        X0=(draw(unit(-3, 3)), draw(unit(-3, 3)), draw(unit(-math.pi, math.pi)), 0.0, 0.0, 0.0),
        noise=draw(unit(0.001, 0.05)),
        level=draw(unit(0.0, 0.1)),
    )


def build(vs: list[KeyedVehicle], indices: list[int], seed: int, cell: int):
    """``(keys, X0, scenario)`` of the vehicles ``indices`` (global indices into ``vs``)."""
    vks = [vehicle_key(seed, cell, i) for i in indices]
    dists = [draw_disturbance(stream(k, "disturbance"), vs[i].level) for k, i in zip(vks, indices, strict=True)]
    sc = Scenario(
        vehicle=stack_trees([VehicleParams()] * len(indices)),
        model=stack_trees([VehicleParams()] * len(indices)),
        gains=stack_trees([Gains()] * len(indices)),
        reference=stack_trees([Circle(vs[i].radius, vs[i].speed) for i in indices]),
        run=RUN,
        noise=np.stack([np.full(6, vs[i].noise) for i in indices]),
        disturbance=jax.tree.map(lambda *a: jnp.stack(a), *dists),
    )
    keys = jnp.stack([stream(k, "noise") for k in vks])
    X0 = np.asarray([vs[i].X0 for i in indices], np.float64)
    return keys, X0, sc


def run_of(vs, indices, seed, cell) -> dict[str, np.ndarray]:
    keys, X0, sc = build(vs, indices, seed, cell)
    out = simulate_batch(keys, X0, sc, n_samples=N_SAMPLES, axes=FULL_AXES)
    return {f: np.asarray(getattr(out, f)) for f in FIELDS}


def assert_rows_equal(got: dict, want: dict, rows_got, rows_want, what: str, ctx: str) -> None:
    for f in FIELDS:
        a, b = got[f][list(rows_got)], want[f][list(rows_want)]
        if not np.array_equal(a, b):
            bad = [int(r) for r, x, y in zip(rows_want, a, b, strict=True) if not np.array_equal(x, y)]
            note(ctx)
            note(f"{what}: field {f} differs for global vehicles {bad}; max |diff| {np.nanmax(np.abs(a - b))}")
            raise AssertionError(f"{what}: {f} not bit-identical for vehicles {bad}")


@st.composite
def chunkings(draw, n: int = N) -> list[int]:
    def completable(r: int) -> bool:  # r is a sum of CHUNK_SIZES
        return r == 0 or any(c <= r and completable(r - c) for c in CHUNK_SIZES)

    sizes, left = [], n
    while left:
        s = draw(st.sampled_from([c for c in CHUNK_SIZES if c <= left and completable(left - c)]))
        sizes.append(s)
        left -= s
    return sizes


@settings(max_examples=10, suppress_health_check=BATCH_HEALTH)
@given(
    vs=st.lists(keyed_vehicles(), min_size=N, max_size=N),
    seed=st.integers(0, 2**31 - 1),
    cell=st.integers(0, 1000),
    sizes=chunkings(),
    perm=st.permutations(range(N)),
)
def test_same_keys_same_bits_in_any_batch(vs, seed, cell, sizes, perm):
    ctx = f"vehicles={vs!r}, seed={seed}, cell={cell}, chunk sizes={sizes}, permutation={perm}"
    everyone = list(range(N))
    full = run_of(vs, everyone, seed, cell)
    assert_rows_equal(run_of(vs, everyone, seed, cell), full, everyone, everyone, "repeated run", ctx)
    assert np.isfinite(full["X"]).all()
    start = 0
    for s in sizes:
        idx = list(range(start, start + s))
        assert_rows_equal(run_of(vs, idx, seed, cell), full, range(s), idx, f"chunk {idx[0]}..{idx[-1]}", ctx)
        start += s
    perm = list(perm)
    assert_rows_equal(run_of(vs, perm, seed, cell), full, range(N), perm, "permuted batch", ctx)


@settings(max_examples=5, suppress_health_check=BATCH_HEALTH)
@given(
    vs=st.lists(keyed_vehicles(), min_size=2 * N, max_size=2 * N),
    seed=st.integers(0, 2**31 - 1),
    slot=st.integers(0, N - 1),
)
def test_a_vehicle_among_strangers_runs_unchanged(vs, seed, slot):
    """Vehicle 0 in a batch with vehicles 1..N-1, and again at ``slot`` among N..2N-2."""
    ctx = f"vehicles={vs!r}, seed={seed}, slot={slot}"
    first = run_of(vs, list(range(N)), seed, 0)
    others = list(range(N, 2 * N - 1))
    idx = others[:slot] + [0] + others[slot:]
    second = run_of(vs, idx, seed, 0)
    assert_rows_equal(second, first, [slot], [0], "vehicle 0 among strangers", ctx)


@settings(max_examples=10, suppress_health_check=BATCH_HEALTH)
@given(template=keyed_vehicles(), seed=st.integers(0, 2**31 - 1), cell=st.integers(0, 1000), who=st.integers(0, N - 1))
def test_a_vehicle_alone_runs_as_in_the_batch(template, seed, cell, who):
    """Vehicle ``who`` run alone (batch of one) == its row of the batch of N.  The batch is
    the drawn ``template`` with starts spread round it (few drawn numbers: fast shrinking)."""
    vs = [
        dataclasses.replace(
            template,
            X0=(
                template.X0[0] + 0.2 * math.cos(i),
                template.X0[1] + 0.2 * math.sin(i),
                template.X0[2] + 0.3 * i,
                0.0,
                0.0,
                0.0,
            ),
        )
        for i in range(N)
    ]
    ctx = f"vehicles={vs!r}, seed={seed}, cell={cell}, alone: vehicle {who}"
    full = run_of(vs, list(range(N)), seed, cell)
    assert_rows_equal(run_of(vs, [who], seed, cell), full, [0], [who], f"vehicle {who} alone", ctx)
