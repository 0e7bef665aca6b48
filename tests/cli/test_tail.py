"""``hovercraft-mc tail``: bad input is one line on stderr, exit status 2, nothing written."""

import pytest

from hovercraft_jax.cli import main

STUDY = """
[study]
name = "t"
vehicles = 4
chunk = 4
duration = 2.0
transient = 1.0
[scenario]
reference.kind = "circle"
disturbance.model = "{model}"
disturbance.level = 0.05
"""


@pytest.mark.parametrize(
    ("model", "extra", "needle"),
    [
        ("constant", ["--threshold", "60"], "study.cap"),
        ("constant", ["--threshold", "-1"], "--threshold"),
        ("constant", ["--threshold", "0.2", "--samples", "15"], "--samples"),
        ("constant", ["--threshold", "0.2", "--cells", "3"], "--cells"),
        ("constant", ["--threshold", "0.2", "--max-levels", "0"], "--max-levels"),
        ("piecewise", ["--threshold", "0.2"], "disturbance.model = 'piecewise'"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, model, extra, needle):
    study = tmp_path / "s.toml"
    study.write_text(STUDY.format(model=model))
    out = tmp_path / "out"
    try:
        rc = main(["tail", str(study), "--out", str(out), *extra])
    except SystemExit as stop:  # argparse's own checks
        rc = stop.code
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err, err
    assert not out.exists()


def test_non_empty_output_folder_is_refused(tmp_path, capsys):
    study = tmp_path / "s.toml"
    study.write_text(STUDY.format(model="constant"))
    out = tmp_path / "out"
    out.mkdir()
    (out / "x").write_text("keep")
    assert main(["tail", str(study), "--out", str(out), "--threshold", "0.2"]) == 2
    assert "not empty" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["x"]
