"""The vehicle axis sharded over 2 forced host devices, with XLA:CPU's 512-bit vectors (the
CLI's default on AVX-512 CPUs), gives bit-identical results to one device with XLA's default
width; a sweep compiles once for all its cells and chunks."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

CHILD = r"""
import json, sys
import numpy as np
import jax

from hovercraft_jax.perf.bench import bench_cell
from hovercraft_jax.mc import run_cell, trace_count

out = sys.argv[1]
cell = bench_cell(3.0)
t0 = trace_count()
arrays = {}
for c, vehicles in enumerate([100, 37]):  # padded last chunks, odd sizes, one chunk shape
    res = run_cell(cell, seed=5, cell_index=c, vehicles=vehicles, chunk=32, trace_every=5)
    arrays.update({f"{c}:{k}": v for k, v in res.items()})
# a later round of cell 0: vehicles 40 .. 76 on their own (the way adaptive sweeps extend a cell)
res = run_cell(cell, seed=5, cell_index=0, vehicles=37, chunk=32, trace_every=5, start=40)
arrays.update({f"round:{k}": v for k, v in res.items()})
compiled = trace_count() - t0
# the design rows of a sensitivity analysis: rows 0 .. 9 vehicles 0 .. 9 on their own, then
# vehicles 0 .. 26 with random input columns from vehicles 100 .. 126; and the given-inputs path
from hovercraft_jax.mc import INPUT_COLUMNS, key_inputs, run_inputs, run_mixed
from hovercraft_jax.core import vehicle_key
mask = np.random.default_rng(0).random((37, INPUT_COLUMNS)) < 0.5
mask[:10] = False
a = np.r_[np.arange(10), np.arange(27)]
b = np.r_[np.arange(10), np.arange(100, 127)]
res = run_mixed(cell, seed=5, cell_index=0, a=a, b=b, from_b=mask, chunk=16)
arrays.update({f"mixed:{k}": v for k, v in res.items()})
n_samples = cell.run.n_samples()
keys = jax.vmap(lambda i: vehicle_key(5, 1, i))(jax.numpy.arange(10))
inputs = jax.tree.map(np.asarray, jax.jit(jax.vmap(lambda k: key_inputs(k, n_samples, jax.numpy.float32)))(keys))
res = run_inputs(cell, inputs, n_samples=n_samples, chunk=4)
arrays.update({f"inputs:{k}": v for k, v in res.items()})
np.savez(out, **arrays)
print(json.dumps({"devices": jax.device_count(), "compilations": compiled}))
"""


def _start(tmp_path, n_devices, name, extra_flags=""):
    env = dict(os.environ)
    env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={n_devices} {extra_flags}".strip()
    env.pop("HOVERCRAFT_CPU_DEVICES", None)
    path = tmp_path / f"{name}.npz"
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    return proc, path


def _result(proc, path):
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err[-3000:]
    info = json.loads(out.strip().splitlines()[-1])
    with np.load(path) as z:
        return info, {k: z[k] for k in z.files}


@pytest.mark.slow
def test_two_devices_bit_identical_to_one(tmp_path):
    # the two children are independent processes: they run at the same time
    # (one child per process: both the device count and the vector width are read when JAX starts)
    one_proc = _start(tmp_path, 1, "one")
    two_proc = _start(tmp_path, 2, "two", "--xla_cpu_prefer_vector_width=512")
    try:
        one_info, one = _result(*one_proc)
        two_info, two = _result(*two_proc)
    finally:
        for p, _ in (one_proc, two_proc):
            if p.poll() is None:
                p.kill()
                p.communicate()
    assert one_info["devices"] == 1 and two_info["devices"] == 2
    # both cells and all their chunks (the last ones padded) reuse one compiled function
    assert one_info["compilations"] == 1 and two_info["compilations"] == 1
    assert one.keys() == two.keys()
    for k in one:
        assert one[k].dtype == two[k].dtype and np.array_equal(one[k], two[k], equal_nan=True), k
    assert one["0:ult"].shape == (100,) and one["1:ult"].shape == (37,)
    # the design rows of vehicles on their own are the sweep's vehicles, and so are the given inputs
    for k in [k for k in one if k.startswith("inputs:")]:
        name = k.split(":", 1)[1]
        assert np.array_equal(one[k], one[f"1:{name}"][:10], equal_nan=True), k
        assert np.array_equal(one[f"mixed:{name}"][:10], one[f"0:{name}"][:10], equal_nan=True), k
    assert len(np.unique(one["mixed:ult"])) == 37
    # vehicles 40 .. 76 run as a round starting at 40 equal the same vehicles of the whole cell
    for k in [k for k in one if k.startswith("round:")]:
        whole = one["0:" + k.split(":", 1)[1]][40:77]
        assert np.array_equal(one[k], whole, equal_nan=True) and np.array_equal(two[k], whole, equal_nan=True), k
