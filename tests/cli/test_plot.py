"""``hovercraft-mc plot``: the comparison, general-trajectory and worst-case figure commands."""

import csv

import pytest

from hovercraft_jax.cli import main


def _summary(folder, rows):
    folder.mkdir()
    with open(folder / "summary.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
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
    ],
)
def test_plot_bad_input_exits_2(tmp_path, capsys, argv):
    a = _summary(tmp_path / "a", [_row(2.0, 0.2)])
    argv = [s.format(a=a, missing=tmp_path / "missing").replace("OUT.png", str(tmp_path / "o.png")) for s in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hovercraft-mc plot: error:")
    assert not (tmp_path / "o.png").exists()


def test_plot_general_writes_the_figure_set(tmp_path):
    out = tmp_path / "general"
    assert main(["plot", "general", str(out), "--duration", "2"]) == 0
    names = sorted(str(p.relative_to(out)) for p in out.rglob("*.png"))
    expected = ["general_error.png", "general_inputs.png"]
    expected += [f"tracking/{n}.png" for n in ("fans", "orientation", "path", "position", "velocities")]
    assert names == sorted(expected)
