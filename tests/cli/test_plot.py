"""``hovercraft-mc plot``: the comparison, general-trajectory and worst-case figure commands."""

import shutil
from pathlib import Path

import pytest

from hovercraft_jax.cli import main
from hovercraft_jax.study.run_folder import RunFolder, load_run

#: a committed worst-case run folder (disturbance search only: its two figures)
COMMITTED = Path(__file__).resolve().parents[2] / "results" / "worstcase" / "nonoise"


def _summary(folder, rows):
    """A sweep run folder holding ``rows`` as its summary.csv."""
    with RunFolder(folder, "sweep").open(command=["hovercraft-mc", "sweep"]) as run:
        run.write_table("summary.csv", rows)
        run.finish()
    return folder


def _row(r, p50, model="constant"):
    return {
        "reference.radius": r,
        "disturbance.model": model,
        "ultimate_p50": p50,
        "ultimate_p90": 2 * p50,
        "ultimate_max": 3 * p50,
    }


def test_plot_compare_writes_the_figure(tmp_path):
    a = _summary(tmp_path / "a", [_row(2.0, 0.2), _row(0.8, 0.1), _row(1.0, 0.5, "sinusoid")])
    b = _summary(tmp_path / "b", [_row(0.8, 0.3), _row(2.0, 0.4)])
    out = tmp_path / "cmp.png"
    argv = ["plot", "compare", str(out), "reference.radius", f"{a}=ideal", f"{b}=experiment", "--log-y"]
    assert main([*argv, "--where", "disturbance.model=constant", "--title", "t"]) == 0
    assert out.stat().st_size > 1000


@pytest.mark.parametrize(
    "argv",
    [
        ["plot", "compare", "OUT.png", "reference.radius", "{a}"],  # no =LABEL
        ["plot", "compare", "OUT.png", "no_such_column", "{a}=a"],
        ["plot", "compare", "OUT.png", "reference.radius", "{missing}=a"],
        ["plot", "worstcase", "{a}"],  # not a worst-case folder
        ["plot", "worstcase", "{missing}"],
        ["plot", "compare", "OUT.png", "reference.radius", "{a}=a", "{folder}=b"],  # not a sweep folder
    ],
)
def test_plot_bad_input_exits_2(tmp_path, capsys, argv):
    a = _summary(tmp_path / "a", [_row(2.0, 0.2)])
    folder = tmp_path / "plain"
    folder.mkdir()
    (folder / "summary.csv").write_text("reference.radius,ultimate_p50\n1.0,0.1\n")  # no meta.json
    argv = [
        s.format(a=a, missing=tmp_path / "missing", folder=folder).replace("OUT.png", str(tmp_path / "o.png"))
        for s in argv
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hovercraft-mc plot: error:")
    assert not (tmp_path / "o.png").exists()


@pytest.mark.slow
def test_plot_general_writes_the_figure_set(tmp_path):
    out = tmp_path / "general"
    assert main(["plot", "general", str(out), "--duration", "2"]) == 0
    names = sorted(str(p.relative_to(out)) for p in out.rglob("*.png"))
    expected = ["general_error.png", "general_inputs.png"]
    expected += [f"tracking/{n}.png" for n in ("fans", "orientation", "path", "position", "velocities")]
    assert names == sorted(expected)


def test_plot_worstcase_redraws_a_committed_folder(tmp_path, capsys):
    folder = tmp_path / "wc"
    shutil.copytree(COMMITTED, folder)
    for p in folder.glob("*.png"):
        p.unlink()
    run = load_run(folder)
    assert run.kind == "worst-case" and run.meta.complete
    assert main(["plot", "worstcase", str(folder)]) == 0
    name = run.study().settings.name
    wrote = capsys.readouterr().out.split()
    assert wrote == ["wrote", str(folder / f"{name}_generations.png"), "wrote", str(folder / f"{name}_traces.png")]
    assert all((folder / f"{name}_{k}.png").stat().st_size > 1000 for k in ("generations", "traces"))
