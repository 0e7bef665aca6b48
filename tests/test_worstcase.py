"""Worst-case search (issue #7): admissibility of every proposal, and the search finds
the known worst constant push of a noise-free scenario."""

import tomllib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax.analyses.worstcase import search as wc
from hovercraft_jax.core.disturbances import disturbance_fn
from hovercraft_jax.study.build import build_cell
from hovercraft_jax.study.parse import parse_study

STUDY = """
[study]
name = "wc"
seed = 5
vehicles = 8
duration = {duration}
transient = {transient}

[scenario]
reference.kind = "circle"
reference.radius = 1.0
reference.speed = 0.5
noise.level = {noise}
disturbance.level = 0.05
disturbance.weights = [1.0, 1.0, 0.6]
init.offset = 0.0
init.heading = 0.0
"""


def _problem(duration=4.0, transient=2.0, noise=0.0):
    st = parse_study(tomllib.loads(STUDY.format(duration=duration, transient=transient, noise=noise)), "wc.toml")
    cell = build_cell(st.cells()[0], st.settings)
    return wc.make_problem(cell, seed=st.settings.seed, cell_index=0), st


def _dense_deltas(space, z, level, duration, Ts=0.04, sub=7):
    dist = space.decode(jnp.asarray(z), level)
    ts = jnp.arange(int(round(duration / Ts)) + 1, dtype=jnp.float64) * Ts
    frac = jnp.linspace(0.0, 1.0, sub)

    def member(d):
        return jax.vmap(lambda t0: jax.vmap(lambda f: disturbance_fn(d, t0)(t0 + f * Ts))(frac))(ts)

    return np.asarray(jax.vmap(member)(dist))  # (P, samples, sub, 3)


def test_search_never_proposes_beyond_the_bound():
    pb, _ = _problem(duration=3.0, transient=1.0, noise=0.01)
    level = np.asarray(pb.level)
    for bound in ("box", "disk"):
        space = wc.SearchSpace(pieces=5, sinusoids=2, span=3.0, f_min=0.0, f_max=2.0, bound=bound)
        seen = []
        if bound == "disk":  # run the search itself (one compile); "box": its proposals' distribution

            def score(z):
                return wc.evaluate(pb, space.decode(jnp.asarray(z), pb.level))[0]

            init = wc.constant_params(space, np.random.default_rng(0).uniform(-1, 1, (12, 3)))
            wc.cem(
                score,
                space.dim,
                population=12,
                generations=3,
                sigma0=3.0,
                seed=1,
                init_population=init,
                callback=lambda g, z, s: seen.append(np.array(z)),
            )
            assert len(seen) == 4
        z_all = np.concatenate(seen + [np.random.default_rng(2).normal(0, 10, (40, space.dim))])
        d = _dense_deltas(space, z_all, level, 3.0)
        assert np.all(np.abs(d) <= level * (1 + 1e-12) + 1e-15), bound
        if bound == "disk":
            assert np.all(np.hypot(d[..., 0], d[..., 1]) <= level[0] * (1 + 1e-12))
        assert np.max(np.abs(d[..., 0])) > 0.9 * level[0]  # the bound is reached, not just respected


def test_search_finds_the_worst_constant_push():
    # noise-free, exact start on the reference: the worst constant disturbance of full
    # planar magnitude is found by a fine scan over its direction (and the yaw sign)
    pb, _ = _problem(duration=10.0, transient=5.0, noise=0.0)
    space = wc.SearchSpace(pieces=4, sinusoids=1, span=10.0, f_min=0.0, f_max=0.5, bound="disk")
    known, unit = wc.scan_constant(pb, space, n_dir=32)  # 96 pushes, one batch
    assert known > 0.0 and np.hypot(unit[0], unit[1]) == pytest.approx(1.0)

    def score(z):
        return wc.evaluate(pb, space.decode(jnp.asarray(z), pb.level))[0]

    res = wc.cem(score, space.dim, population=96, generations=8, sigma0=1.0, seed=3)  # not seeded
    assert res.best_score >= 0.9 * known
    assert res.history[-1]["best"] == res.best_score
    assert all(a["best"] <= b["best"] for a, b in zip(res.history, res.history[1:]))
