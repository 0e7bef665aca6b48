"""Cells as tasks on a Dask cluster (:mod:`hovercraft_jax.study.cluster`): the blocks of a cell merge
into the arrays of one run of it, and a sweep on a local cluster of worker processes writes the
bytes of an in-process sweep, also when a worker is killed under a task, when the client stops and
resumes, and with adaptive rounds and paired cells.  The expectation throughout is the in-process
run (``run_study`` without an executor), computed here in the test process.

The tests that start worker processes share one local cluster (2 workers, blocks of
:data:`BLOCK` vehicles, smaller than every cell and round) and are marked ``slow``."""

import dataclasses
import hashlib
import json
import os
import signal
import tomllib

import jax
import numpy as np
import pytest

from hovercraft_jax.study import parse_study, run_cell_config, run_study
from hovercraft_jax.study.cluster import (
    ClusterError,
    ClusterOptions,
    DaskExecutor,
    blocks_of,
    merge_blocks,
    package_versions,
    prepare_inputs,
    run_block,
    tasks_of,
    version_mismatch,
    worker_setup,
)
from hovercraft_jax.study.run_cost import on_workers, work_estimate

#: 8 cells, adaptive rounds of 48 up to 96 vehicles (two cells stop after one round, the others
#: run two), paired on disturbance.hold (which the constant
#: disturbance never reads: paired cells are the same vehicles); the horizon and chunk of
#: test_adaptive.py / test_paired.py (one compiled program)
STUDY = """
[study]
name = "cl"
seed = 5
vehicles = 96
chunk = 16
duration = 1.0
transient = 0.5
target_ci = 0.05
round_vehicles = 48
paired = ["disturbance.hold"]

[scenario]
noise.level = 0.01
disturbance.level = 0.01
run.substeps = 1

[sweep]
"disturbance.hold" = [1.0, 2.0]
"init.offset" = [0.1, 0.3, 0.5, 0.7]
"""


#: the most vehicles per task on the tests' cluster
BLOCK = 16


def _study(**settings):
    data = tomllib.loads(STUDY)
    data["study"].update(settings)
    return parse_study(data, "cl.toml")


def _digest(folder, name):
    return hashlib.sha256((folder / name).read_bytes()).hexdigest()


def _same_files(a, b, names=("summary.csv", "samples.npz")):
    return {n: _digest(a, n) == _digest(b, n) for n in names}


def test_blocks_cover_the_vehicles_once_in_order_with_one_request_size():
    got = blocks_of(3, 16, 37, block=10, chunk=16)
    assert [(b.start, b.vehicles) for b in got] == [(16, 10), (26, 10), (36, 10), (46, 7)]
    assert {b.request for b in got} == {10} and {b.chunk for b in got} == {10} and {b.cell for b in got} == {3}
    # a block larger than the chunk runs whole chunks; one smaller than a chunk still runs one
    assert [(b.vehicles, b.request, b.chunk) for b in blocks_of(0, 0, 50, block=64, chunk=16)] == [(50, 50, 16)]
    assert [(b.vehicles, b.request) for b in blocks_of(0, 0, 5, block=8, chunk=16)] == [(5, 8)]


def test_merged_blocks_are_the_arrays_of_one_run():
    study = _study(target_ci=0.0, vehicles=40)
    cfg = study.cells()[2]
    whole = run_cell_config(study, 2, cfg, vehicles=40)
    setup = worker_setup(study, {})
    parts = [(b, run_block(setup, b)) for b in reversed(blocks_of(2, 0, 40, block=16, chunk=16))]
    merged = merge_blocks(parts)
    assert sorted(merged) == sorted(whole)
    for k in whole:
        assert merged[k].dtype == whole[k].dtype and np.array_equal(merged[k], whole[k], equal_nan=True), k


def test_prepare_inputs_accepts_the_same_file_writes_a_missing_one_and_refuses_another(tmp_path):
    data = b"[vehicle]\nm = 1.0\n"
    sha = hashlib.sha256(data).hexdigest()
    here = tmp_path / "here.toml"
    here.write_bytes(data)
    missing = tmp_path / "sub" / "gone.toml"
    inputs = {"here.toml": {"path": str(here), "sha256": sha}, "gone.toml": {"path": str(missing), "sha256": sha}}
    assert prepare_inputs(inputs, {"here.toml": data, "gone.toml": data}) == ["gone.toml"]
    assert missing.read_bytes() == data
    here.write_bytes(b"[vehicle]\nm = 2.0\n")  # a worker whose file differs: refused, never overwritten
    with pytest.raises(ClusterError, match=r"here\.toml: differs on worker .*SHA-256 is not meta\.json's"):
        prepare_inputs(inputs, {"here.toml": data, "gone.toml": data})
    assert here.read_bytes() == b"[vehicle]\nm = 2.0\n"
    missing.unlink()
    with pytest.raises(ClusterError, match="shipped no intact copy of 'gone.toml'"):
        prepare_inputs({"gone.toml": inputs["gone.toml"]}, {"gone.toml": b"tampered"})


def test_version_mismatch_names_the_first_difference():
    mine = package_versions()
    assert set(mine) == {"hovercraft-jax", "jax", "jaxlib", "numpy", "python"}
    assert version_mismatch(mine, dict(mine), "w") is None
    line = version_mismatch(mine, {**mine, "jax": "0.0.1"}, "tcp://h:1")
    assert line == (
        f"worker tcp://h:1: jax 0.0.1 but the client has {mine['jax']}; allowed is a worker with the client's "
        "versions (install the same environment on every worker)"
    )


def test_task_counts_and_the_estimate_on_workers():
    study = _study(target_ci=0.0, vehicles=40)
    assert tasks_of(study, 16) == 8 * 3 and tasks_of(study, 64) == 8
    assert tasks_of(_study(), 16) == 8 * (3 + 3)  # adaptive: at the most, two rounds of 48
    est = dataclasses.replace(work_estimate("test"), monte_carlo_s=120.0, compile_s=4.0, setup_s=2.0)
    devices = len(jax.devices())
    on = on_workers(est, workers=6, worker_devices=2, tasks=300, task_s=0.05, start_s=3.0)
    assert on.monte_carlo_s == pytest.approx(120.0 * devices / 12)
    assert on.wall_s == pytest.approx(2.0 + 3.0 + 4.0 + 120.0 * devices / 12 + 300 / 6 * 0.05)


def test_cluster_options_need_exactly_one_place():
    with pytest.raises(ValueError, match="exactly one"):
        ClusterOptions()
    with pytest.raises(ValueError, match="exactly one"):
        ClusterOptions(scheduler="tcp://h:1", workers=2)


# ----------------------------------------------------------------------------- on a local cluster


@pytest.fixture(scope="module")
def cluster():
    pytest.importorskip("distributed")  # the cluster extra
    with DaskExecutor(ClusterOptions(workers=2, block=BLOCK)) as ex:
        yield ex


@pytest.mark.slow
def test_adaptive_paired_sweep_on_two_workers_writes_the_in_process_bytes(cluster, tmp_path):
    ref = run_study(_study(), tmp_path / "ref")
    got = run_study(_study(), tmp_path / "cl", executor=cluster)
    assert ref.finished and got.finished
    assert _same_files(
        tmp_path / "ref", tmp_path / "cl", ("summary.csv", "samples.npz", "paired.csv")
    ) == dict.fromkeys(("summary.csv", "samples.npz", "paired.csv"), True)
    a, b = (json.loads((tmp_path / d / "meta.json").read_text()) for d in ("ref", "cl"))
    assert a["adaptive"] == b["adaptive"] and "cluster" not in a
    used = {c["vehicles"] for c in b["adaptive"]["cells"].values()}
    assert used == {48, 96}  # the cells stopped at different rounds
    rec = b["cluster"]
    assert rec["scheduler"] == "local" and rec["workers"] == 2 and rec["block"] == BLOCK
    assert rec["tasks"] == sum(n // BLOCK for n in (c["vehicles"] for c in b["adaptive"]["cells"].values()))


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    """A study without adaptive rounds (8 cells x 64 vehicles, 4 blocks each) and its in-process run."""
    study = _study(target_ci=0.0, vehicles=64, chunk=32, duration=2.0, transient=1.0)
    out = tmp_path_factory.mktemp("plain") / "ref"
    assert run_study(study, out).finished
    return study, out


@pytest.mark.slow
def test_a_worker_killed_under_a_task_is_rerun_and_the_bytes_are_the_same(cluster, plain, tmp_path):
    study, ref = plain
    killed = []

    def kill_a_busy_worker(progress):
        if killed:
            return
        busy = [a for a, keys in cluster.client.processing().items() if keys]
        pid = cluster.worker_pids()[busy[0]]
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)

    got = run_study(study, tmp_path / "cl", executor=cluster, progress=kill_a_busy_worker)
    assert got.finished and len(killed) == 1
    assert _same_files(ref, tmp_path / "cl") == {"summary.csv": True, "samples.npz": True}
    rec = json.loads((tmp_path / "cl" / "meta.json").read_text())["cluster"]
    assert rec["tasks"] == 8 * 64 // BLOCK and rec["tasks_rerun"] >= 1 and rec["task_starts"] >= rec["tasks"] + 1


@pytest.mark.slow
def test_stopped_client_resumes_on_the_cluster_without_recomputing_a_finished_cell(cluster, plain, tmp_path):
    study, ref = plain

    def stop():
        return len(list((tmp_path / "cl" / "cells").glob("*.npz"))) >= 3

    part = run_study(study, tmp_path / "cl", executor=cluster, stop=stop)
    assert not part.complete
    kept = sorted(part.rows)
    assert len(kept) >= 3
    done = run_study(study, tmp_path / "cl", executor=cluster, resume=True)
    assert done.finished and done.reused == tuple(kept) and not set(done.computed) & set(kept)
    assert sorted(done.computed) == sorted(set(range(8)) - set(kept))
    assert _same_files(ref, tmp_path / "cl") == {"summary.csv": True, "samples.npz": True}


@pytest.mark.slow
def test_a_task_that_raises_stops_with_one_line_naming_its_cell(cluster, tmp_path):
    study = _study(target_ci=0.0, vehicles=16)
    bad = dataclasses.replace(worker_setup(study, {}), versions={**package_versions(), "numpy": "0.1"})
    with pytest.raises(ClusterError) as exc:
        list(cluster.run_cells(bad, [4], chunk=16))
    line = str(exc.value)
    assert line.startswith("cell 4 (16 vehicles from 0): ClusterError: worker ") and "\n" not in line
    assert f"numpy {np.__version__} but the client has 0.1" in line
    f = tmp_path / "v.toml"
    f.write_text("x = 1\n")
    wrong = worker_setup(study, {"v.toml": {"path": str(f), "sha256": "0" * 64}})
    with pytest.raises(ClusterError, match=r"^cell 0 \(16 vehicles from \d+\): ClusterError: .*v\.toml: differs"):
        cluster.run_blocks(wrong, [(0, 0, 16)], chunk=16)
