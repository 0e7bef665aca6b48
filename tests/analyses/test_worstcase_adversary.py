"""The receding-horizon adversary of the worst-case search: its candidate sets, the admissibility
check, a short run that is admissible, replays exactly through the ordinary closed loop (the
``held`` model), agrees with the independent NumPy oracle and beats random admissible
realisations; its options; and, in a fresh float32 process, the committed results folder's stored
realisations re-checked and replayed."""

import json
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax.analyses import worstcase as wc
from hovercraft_jax.analyses.worstcase.adversary import (
    AdversarySettings,
    admissibility_errors,
    adversary,
    disturbance_units,
    noise_candidates,
)
from hovercraft_jax.analyses.worstcase.options import worstcase_options
from hovercraft_jax.analyses.worstcase.rerun import oracle_value
from hovercraft_jax.core.disturbances import held_disturbance
from hovercraft_jax.study.build import build_cell
from hovercraft_jax.study.parse import parse_study
from hovercraft_jax.study.schema import StudyError

REPO = Path(__file__).resolve().parents[2]
COMMITTED = REPO / "results" / "worstcase"

STUDY = """
[study]
name = "adv"
seed = 5
vehicles = 8
duration = {duration}
transient = {transient}

[scenario]
reference.kind = "circle"
reference.radius = 1.0
reference.speed = 0.5
noise.level = 0.02
disturbance.level = 0.05
init.offset = 0.2
init.heading = 0.2
run.substeps = 1
"""
SMALL = AdversarySettings(horizon=3, interior=2, directions=2)


def _problem(duration=2.0, transient=1.0):
    st = parse_study(tomllib.loads(STUDY.format(duration=duration, transient=transient)), "adv.toml")
    cell = build_cell(st.cells()[0], st.settings)
    return wc.make_worstcase_problem(cell, seed=st.settings.seed, cell_index=0)


def test_candidates_are_the_box_corners_zero_and_interior_points_and_full_pushes():
    u = np.asarray(noise_candidates(jax.random.key(0), 5, jnp.float64))
    assert u.shape == (70, 6) and np.abs(u).max() == 1.0
    assert len({tuple(r) for r in u[:64]}) == 64 and np.all(np.abs(u[:64]) == 1.0)  # every corner once
    assert np.all(u[64] == 0.0) and np.all(np.abs(u[65:]) < 1.0)
    d = np.asarray(disturbance_units(jnp.asarray([3.0, 4.0]), 4, "disk", jnp.float64, 0.25))
    assert d.shape == (10, 3)
    r = np.hypot(d[:, 0], d[:, 1])
    assert np.all(r <= 1.0) and np.all(r > 1.0 - 1e-14)  # full norm, just inside the disk
    np.testing.assert_allclose(d[0, :2], [0.6, 0.8], rtol=1e-14)  # outward along the error
    np.testing.assert_allclose(np.arctan2(d[1:5, 1], d[1:5, 0]) % (2 * np.pi), (np.arange(4) + 0.25) * np.pi / 2)
    assert d[:5, 2].tolist() == [1.0] * 5 and d[5:, 2].tolist() == [-1.0] * 5
    box = np.asarray(disturbance_units(jnp.asarray([1.0, 0.5]), 4, "box", jnp.float64, 0.5))
    assert np.all(np.abs(box[:, :2]).max(axis=1) == 1.0)  # out to the box's edge


def test_admissibility_is_checked_sample_by_sample_in_the_stored_precision():
    level = np.asarray([0.05, 0.05, 0.1])
    u = np.zeros((4, 6), np.float32)
    d = np.zeros((4, 3), np.float32)
    assert admissibility_errors(u, d, level, "disk") == []
    over = np.nextafter(np.float32(1.0), np.float32(2.0))  # one float32 ulp above 1
    bad_u = u.copy()
    bad_u[2, 5] = over
    assert "noise: |u_i| > 1 at 1 samples (first 2)" in admissibility_errors(bad_u, d, level, "disk")
    edge = d.copy()
    edge[1, :2] = np.float32(0.05) * np.asarray([0.6, 0.8], np.float32) * np.float32(1 + 2e-7)
    assert any("outside the disk" in e for e in admissibility_errors(u, edge, level, "disk"))
    assert admissibility_errors(u, edge, level, "box") == []  # inside the box
    yaw = d.copy()
    yaw[3, 2] = -0.1000001
    assert any("delta_theta" in e for e in admissibility_errors(u, yaw, level, "box"))


def test_a_short_adversary_run_is_admissible_replays_exactly_and_beats_random_realisations():
    pb = _problem()
    r = adversary(pb, SMALL, seed=3)
    n = pb.cell.run.n_samples()
    assert r.noise_unit.shape == (n, 6) and r.held.shape == (n, 3)
    assert admissibility_errors(r.noise_unit, r.held, np.asarray(pb.level), "disk") == []
    dist = jax.tree.map(lambda a: a[None], held_disturbance(pb.level, r.held))
    tr = wc.trace_of(pb, dist, r.noise_unit)
    np.testing.assert_array_equal(tr.e, r.e)  # the replay is the run the adversary advanced
    assert r.worst == tr.e[tr.t >= 1.0].max()
    assert oracle_value(pb, r.held, r.noise_unit) == pytest.approx(r.worst, rel=1e-9)  # independent loop
    # 32 random admissible realisations of the same kind (uniform noise, pushes of full norm)
    rng = np.random.default_rng(0)
    ang = rng.uniform(0, 2 * np.pi, (32, n))
    lv = np.asarray(pb.level)
    rand = np.stack([lv[0] * np.cos(ang), lv[1] * np.sin(ang), lv[2] * rng.uniform(-1, 1, (32, n))], -1) * (1 - 1e-9)
    ult, _ = wc.evaluate_candidates(pb, held_disturbance(pb.level, rand), rng.uniform(-1, 1, (32, n, 6)))
    assert r.worst > ult.max() > 0
    again = adversary(pb, SMALL, seed=3)
    np.testing.assert_array_equal(again.noise_unit, r.noise_unit)  # the seed fixes the run
    assert r.sims == SMALL.simulations(n) == 67 + 4 * 6 * 3 + 1


def test_rollout_options_are_validated_and_give_the_adversarys_settings():
    opts = worstcase_options("s.toml", {"rollout_horizon": 7, "rollout_continuation": "held"})
    assert opts.adversary() == AdversarySettings(horizon=7, continuation="held")
    assert opts.methods == wc.METHODS and "rollout" in wc.METHODS and opts.method == "cem"
    for table, msg in (
        ({"rollout_continuation": "greedy"}, "worstcase.rollout_continuation = 'greedy': allowed is one of"),
        ({"rollout_horizon": 0}, "worstcase.rollout_horizon = 0: allowed is"),
        ({"methods": ["rollout", "annealing"]}, "worstcase.methods = ['rollout', 'annealing']: allowed is"),
        ({"method": "grad_cem"}, "worstcase.method = 'grad_cem': allowed is one of 'cem', 'rollout'"),
        ({"rollout_horizn": 3}, "did you mean"),
    ):
        with pytest.raises(StudyError, match=re.escape(msg)):
            worstcase_options("s.toml", table)


#: run in a fresh float32 process (the committed folder's precision): a bad ``--method``, then every
#: stored per-sample realisation of the committed folder checked for admissibility and replayed (one
#: replay per cell; the oracle's agreement is the short run's test above, at 1e-9)
FRESH = """
import json, sys
from hovercraft_jax.analyses.worstcase.adversary import admissibility_errors
from hovercraft_jax.analyses.worstcase.rerun import rerun_stored
from hovercraft_jax.analyses.worstcase.run import npz_name, read_worstcase_rows, worstcase_run
from hovercraft_jax.cli import main

def check(folder):
    out = {}
    run = worstcase_run(folder)
    for row in read_worstcase_rows(folder):
        c = int(row["cell"])
        a = run.arrays(npz_name(c))
        errs = []
        for pre in ["", *sorted({k[: -len("held")] for k in a if k.endswith(".held")})]:
            if pre + "held" in a:
                errs += admissibility_errors(a[pre + "noise_unit"], a[pre + "held"], a["level"], str(a["bound"]))
        v, _ = rerun_stored(folder, c)
        out[c] = {"replay": v, "reported": float(row["worst_found"]), "errors": errs,
                  "dtype": str(a["noise_unit"].dtype), "rollout": float(a["rollout.worst"]),
                  "search": float(row["worst_search"])}
    return out

try:
    bad = main(["worst-case", "study.toml", "--out", sys.argv[2], "--method", "x"])  # refused as parsed
except SystemExit as exc:
    bad = exc.code
print(json.dumps({"bad": bad, "committed": check(sys.argv[1])}))
"""


@pytest.mark.slow
def test_the_committed_worst_cases_are_admissible_and_replay_to_their_reported_values(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    cmd = [sys.executable, "-c", FRESH, str(COMMITTED), str(tmp_path / "out")]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert got["bad"] == 2 and "argument --method: invalid choice: 'x'" in proc.stderr
    assert len(got["committed"]) == 3
    for c in got["committed"].values():
        assert c["dtype"] == "float32" and c["errors"] == []
        assert c["replay"] == c["reported"]  # the reported value is the replay's, exactly, in float32
        assert c["replay"] == c["rollout"] == c["search"]  # the worst is the adversary's, as it advanced it
