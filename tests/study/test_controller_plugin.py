"""Plugin control laws in studies: ``controller = "module:attr"`` resolved next to the study file,
the paper's law re-implemented as a plugin giving the built-in law's files byte for byte, a plugin's
own gains as study keys, and bad plugins refused with one line (exit 2) before any Monte Carlo work."""

import ast
import json
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hovercraft_jax.analyses.theorem6 import load_sub_studies
from hovercraft_jax.cli import main
from hovercraft_jax.core.keys import vehicle_key
from hovercraft_jax.core.threefry import fold_in
from hovercraft_jax.mc.draws import LAW_GAINS_STREAM, draw_vehicles
from hovercraft_jax.study.build import build_cell, check_references
from hovercraft_jax.study.laws import require_paper_law, require_smoothed
from hovercraft_jax.study.parse import input_files, load_study, to_toml
from hovercraft_jax.study.schema import StudyError
from hovercraft_jax.study.sweep import run_study

CONTROLLERS = Path(__file__).resolve().parents[2] / "studies" / "controllers"

STUDY = """
[study]
name = "plugin"
seed = 11
vehicles = 4
chunk = 4
duration = 2.0
transient = 1.0

[scenario]
reference.kind = "circle"
reference.radius = 1.5
noise.level = 0.05
disturbance.level = 0.05
spread.gains = 0.1
controller = "{controller}"
{extra}
"""

#: the three bad plugins: module text, and a fragment the one-line refusal must hold
BAD = {
    "not_jittable": (
        "if s1 > 0:  # Python control flow on a traced value\n            cmd = jnp.ones(2)",
        "not jittable",
    ),
    "command_two": ("cmd = 2.0 * jnp.ones(2)", "gives command cs = 2.0"),
    "wrong_shape": ("cmd = jnp.zeros(3)", "wrong shape: commands have shape (3,)"),
}
BAD_LAW = """
from dataclasses import dataclass
from typing import ClassVar

import jax.numpy as jnp

from hovercraft_jax.core.params import Gains


@dataclass(frozen=True)
class Law:
    discrete: ClassVar[bool] = True
    gains_type: ClassVar[type] = Gains

    def init_memory(self, dtype):
        return ()

    def control(self, measurement, reference, gains, model, memory):
        s1 = measurement.pose[0] - reference.p[0]
        cmd = jnp.zeros(2)
        {body}
        return cmd, memory, {{}}


law = Law()
"""


def _study(folder: Path, controller: str, extra: str = "", name: str = "study.toml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / "controllers").exists():
        (folder / "controllers").symlink_to(CONTROLLERS)
    path = folder / name
    path.write_text(STUDY.format(controller=controller, extra=extra))
    return path


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory):
    """``hovercraft-mc sweep`` on a study of each bad plugin in a fresh process (default float32),
    started at once; keyed by the plugin's name: (process, output folder)."""
    d = tmp_path_factory.mktemp("bad")
    procs = {}
    for name, (body, _) in BAD.items():
        (d / f"{name}.py").write_text(BAD_LAW.format(body=body))
        study = _study(d, f"{name}:law", name=f"{name}.toml")
        out = d / f"out_{name}"
        argv = [sys.executable, "-m", "hovercraft_jax.cli", "sweep", str(study), "--out", str(out)]
        procs[name] = (subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True), out)
    yield procs
    for proc, _ in procs.values():
        if proc.poll() is None:
            proc.kill()
        proc.communicate()


@pytest.mark.slow
@pytest.mark.parametrize("name", list(BAD))
def test_a_bad_plugin_exits_2_with_one_line_before_any_monte_carlo(bad_runs, name):
    proc, out = bad_runs[name]
    _, err = proc.communicate(timeout=180)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert proc.returncode == 2, err
    assert len(lines) == 1, err
    assert f"controller = '{name}:law'" in lines[0] and BAD[name][1] in lines[0], lines[0]
    assert not (out / "cells").exists() and not (out / "summary.csv").exists()  # no Monte Carlo work


def test_the_paper_law_as_a_plugin_gives_the_built_in_files_byte_for_byte(tmp_path):
    """Re-implemented from public helpers (nothing from core.controller), the paper's law gives the
    sweep's summary.csv and samples.npz of ``controller = "paper"``, byte for byte."""
    tree = ast.parse((CONTROLLERS / "paper_law.py").read_text())
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert "hovercraft_jax.core.controller" not in imported and "hovercraft_jax.core.control_law" not in imported
    files = {}
    for controller in ("paper", "controllers.paper_law:law"):
        folder = tmp_path / controller.split(".")[-1].replace(":", "_")
        study = load_study(_study(folder, controller))
        check_references(study)
        run_study(study, folder / "out")
        files[controller] = [(folder / "out" / f).read_bytes() for f in ("summary.csv", "samples.npz")]
    assert files["paper"][0] == files["controllers.paper_law:law"][0]
    assert files["paper"][1] == files["controllers.paper_law:law"][1]


def test_a_plugins_module_file_is_an_input_and_its_spec_is_portable(tmp_path):
    path = _study(tmp_path, "controllers.sigma_delta:law")
    study = load_study(path)
    found = input_files(study)["controllers.sigma_delta:law"]
    assert found.resolve() == (CONTROLLERS / "sigma_delta.py").resolve()
    assert f'"controller" = "controllers.sigma_delta:law@{path.resolve()}"' in to_toml(study)


def test_a_plugins_own_gains_are_study_keys_checked_by_its_validator(tmp_path):
    spec = "controllers.sigma_delta:law"
    study = load_study(_study(tmp_path, spec, "controller_gains.width1 = 0.2\ncontroller_spread.lam = 0.3"))
    cell = build_cell(study.cells()[0], study.settings)
    assert float(cell.gains.width1) == 0.2 and float(cell.gains.lam) == 1.0  # set, and the default
    # lam: its own spread; the other five gains: spread.gains = 0.1 (the field order of its gains)
    assert np.allclose(cell.draws.law_gains, [0.3, 0.1, 0.1, 0.1, 0.1, 0.1])
    keys = jax.vmap(lambda i: vehicle_key(11, 0, i))(jnp.arange(64))
    _, gains, _, _ = draw_vehicles(keys, cell)
    lam, width1 = np.asarray(gains.lam), np.asarray(gains.width1)
    assert np.all(np.abs(lam - 1.0) <= 0.3 * (1 + 1e-12)) and np.ptp(lam) > 0.3  # uniform in [0.7, 1.3]
    assert np.all(np.abs(width1 - 0.2) <= 0.02 * (1 + 1e-12)) and np.ptp(width1) > 0.02
    # their own stream: uniform(fold_in(vehicle key, LAW_GAINS_STREAM), (6,)), lam the first
    own = jax.jit(jax.vmap(lambda k: jax.random.uniform(fold_in(k, LAW_GAINS_STREAM), (6,), jnp.float64)))(keys)
    assert np.allclose(lam, 1.0 + 0.3 * (2 * np.asarray(own[:, 0]) - 1), rtol=1e-12)
    with pytest.raises(StudyError, match=r"controller_gains\.widht1 = 0\.2: unknown gain .*did you mean"):
        build_cell(load_study(_study(tmp_path, spec, "controller_gains.widht1 = 0.2")).cells()[0], study.settings)
    with pytest.raises(StudyError, match=r"controller_gains.*width1 = -1\.0: allowed is"):
        build_cell(load_study(_study(tmp_path, spec, "controller_gains.width1 = -1.0")).cells()[0], study.settings)
    with pytest.raises(StudyError, match="allowed only with a plugin controller"):
        build_cell(load_study(_study(tmp_path, "paper", "controller_gains.lam = 2.0")).cells()[0], study.settings)


def test_check_theorem6_refuses_a_study_of_another_law(tmp_path):
    study = load_study(_study(tmp_path, "controllers.sigma_delta:law"))
    with pytest.raises(StudyError, match=r"controller = 'controllers.sigma_delta:law': allowed is 'paper'"):
        require_paper_law(study, "check-theorem6")
    require_paper_law(load_study(_study(tmp_path, "paper")), "check-theorem6")  # the paper's law passes
    with pytest.raises(StudyError, match=r"controller = 'controllers.sigma_delta:law'.*allowed is 'paper'"):
        load_sub_studies(
            studies_dir=_study(tmp_path, "controllers.sigma_delta:law", name="sd.toml").parent, names=["sd"]
        )


def test_the_gradient_method_needs_a_smoothed_variant_of_the_law(tmp_path):
    with pytest.raises(StudyError, match=r"'controllers.sigma_delta:law': gives no smoothed variant.*grad_cem needs"):
        require_smoothed(load_study(_study(tmp_path, "controllers.sigma_delta:law")), "grad_cem")
    require_smoothed(load_study(_study(tmp_path, "paper")), "grad_cem")  # the paper's law has one


@pytest.mark.parametrize(
    ("options", "expected"),
    [
        (["--method", "rollout"], "allowed is 'paper' (the rollout adversary plays the paper law's sign pairs)"),
        (["--seeds", "1"], "gives no smoothed variant (smooth_control); the method comparison's grad_cem needs one"),
    ],
)
def test_worst_case_methods_needing_the_paper_law_refuse_a_plugin_before_any_work(tmp_path, capsys, options, expected):
    study = _study(tmp_path, "controllers.sigma_delta:law")
    assert main(["worst-case", str(study), "--out", str(tmp_path / "wc"), *options]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err, err
    assert not (tmp_path / "wc").exists()


LATE_LAW = """
from dataclasses import dataclass

import jax.numpy as jnp

from hovercraft_jax.core.control_law import PaperLaw


@dataclass(frozen=True)
class Late(PaperLaw):
    name: str = "late"

    def control(self, measurement, reference, gains, model, memory):
        cmd, memory, signals = super().control(measurement, reference, gains, model, memory)
        # off its declared set only for a drawn gain above the nominal one, which the validation
        # run (nominal gains) never sees
        return jnp.where(gains.lam > 1.0, 0.5, cmd), memory, signals


law = Late()
"""


def test_commands_off_the_set_in_the_monte_carlo_are_counted_in_the_health_record(tmp_path, capsys):
    (tmp_path / "late.py").write_text(LATE_LAW)
    study = load_study(_study(tmp_path, "late:law"))
    check_references(study)  # the validation run passes: nominal gains
    run_study(study, tmp_path / "out")
    lam = np.load(tmp_path / "out" / "samples.npz")["gains.lam"]
    meta = json.loads((tmp_path / "out" / "meta.json").read_text())
    expected = (lam > 1.0).sum(axis=1)  # every sample of those vehicles is off the set
    assert 0 < expected.sum() < lam.size
    assert [meta["health"][str(i)].get("bad_commands", 0) for i in range(len(lam))] == expected.tolist()
