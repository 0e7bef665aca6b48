"""``hovercraft-mc simulate``: the trajectory CSV (each value the shortest text of its own dtype,
float32 or float64, through the run folder's one CSV writer), meta.json, the figures and
one-line argument errors."""

import csv
import subprocess
import sys

import numpy as np
import pytest

from hovercraft_jax.analyses.trajectory import COLUMNS, trajectory_rows
from hovercraft_jax.cli import main
from hovercraft_jax.study.run_folder import csv_text, load_run

HEADER = "t,x,y,theta,vx,vy,omega,x_ref,y_ref,theta_d,Fs,Fp"

#: the fresh-process cases (argv, before ``--out``): bad arguments, one line on stderr, exit 2
BAD_ARGV = [
    ["simulate", "--radius", "-1"],
    ["simulate", "--speed", "0"],
    ["simulate", "--noise", "nan"],
    ["simulate", "--start", "1,2"],
]
NOT_A_MULTIPLE = ["simulate", "--duration", "10.01"]


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    """The fresh processes of the tests below, started at once (each is a whole interpreter and
    its imports; they run side by side), keyed by their argv; each test reads its own."""
    d = tmp_path_factory.mktemp("fresh")
    procs = {}
    for k, argv in enumerate([*BAD_ARGV, NOT_A_MULTIPLE]):
        out = d / f"bad{k}"
        proc = subprocess.Popen(
            [sys.executable, "-m", "hovercraft_jax.cli", *argv, "--out", str(out)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        procs[tuple(argv)] = (proc, out)
    yield procs
    for proc, _ in procs.values():
        if proc.poll() is None:
            proc.kill()
        proc.communicate()


def _finished(fresh, argv):
    proc, out = fresh[tuple(argv)]
    _, err = proc.communicate(timeout=120)
    return proc.returncode, err, out


def test_simulate_writes_exact_header_and_figures(tmp_path):
    out = tmp_path / "demo"
    # 0.4 s: the length of the other runs here (one compiled run serves them all)
    argv = ["simulate", "--duration", "0.4", "--noise", "0.01", "--disturbance", "0.01", "--out", str(out)]
    assert main(argv) == 0
    run = load_run(out)
    assert run.kind == "simulate" and run.meta.complete and run.meta.command == ("hovercraft-mc", *argv)
    circle = run.meta.fields["circle"]
    assert (circle["radius"], circle["duration"], circle["noise"], circle["start"]) == (2.0, 0.4, 0.01, [0.0, 0.0, 0.0])
    assert run.meta.fields["outputs"] == ["trajectory.csv"] and "inputs" not in run.meta.fields
    assert run.meta.figures == ("path.png", "position.png", "velocities.png", "orientation.png", "fans.png")
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0] == HEADER
    assert len(lines) == 1 + 10  # one row per control sample: 0.4 s / 0.04 s
    rows = list(csv.DictReader(lines))
    assert float(rows[0]["x"]) == 0.0 and float(rows[1]["t"]) == pytest.approx(0.04)
    for name in ("path", "position", "velocities", "orientation", "fans"):
        assert (out / f"{name}.png").stat().st_size > 1000


def test_simulate_start_option(tmp_path):
    out = tmp_path / "s"
    assert main(["simulate", "--duration", "0.4", "--start", "1,2,0.5", "--no-figures", "--out", str(out)]) == 0
    row = next(csv.DictReader((out / "trajectory.csv").read_text().splitlines()))
    assert (float(row["x"]), float(row["y"]), float(row["theta"])) == (1.0, 2.0, 0.5)


@pytest.mark.parametrize("argv", [*BAD_ARGV, NOT_A_MULTIPLE])
def test_bad_arguments_exit_2_with_one_line_in_process(tmp_path, capsys, argv):
    """The edit loop's check of the fresh-process tests below: the same arguments, the same answer."""
    out = tmp_path / "o"
    try:
        code = main([*argv, "--out", str(out)])
    except SystemExit as exc:  # argparse's own errors exit, the command's return
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


@pytest.mark.slow
@pytest.mark.parametrize("argv", BAD_ARGV)
def test_bad_arguments_exit_2_with_one_line(fresh, argv):
    returncode, err, out = _finished(fresh, argv)
    assert returncode == 2
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err
    assert not out.exists()


@pytest.mark.slow
def test_duration_not_a_multiple_of_ts_exits_2_with_one_line(fresh):
    returncode, err, out = _finished(fresh, NOT_A_MULTIPLE)
    assert returncode == 2, err
    assert err.strip().splitlines() == [
        "hovercraft-mc simulate: error: --duration = 10.01: allowed is a positive multiple of run.Ts = 0.04 s"
    ]
    assert not out.exists()


def test_simulate_warns_like_sweep_when_not_d_feasible(tmp_path, capsys):
    args = ["simulate", "--duration", "0.4", "--no-figures", "--speed", "0.5"]
    assert main([*args, "--radius", "0.5", "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    assert "warning: --radius 0.5 --speed 0.5: the reference is not D-feasible (margin -0.2500 <= 0)" in err
    assert main([*args, "--radius", "2", "--out", str(tmp_path / "b")]) == 0
    assert "warning" not in capsys.readouterr().err


def test_trajectory_csv_writes_the_shortest_text_of_each_value(tmp_path):
    out = tmp_path / "s"
    assert main(["simulate", "--duration", "0.4", "--no-figures", "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "trajectory.csv").read_text().splitlines()))
    assert [r["t"] for r in rows[:4]] == ["0.0", "0.04", "0.08", "0.12"]  # not 0.0399999991
    assert rows[0]["Fs"] in ("0.4", "-0.4", "0.0")


#: values whose shortest text differs between float32 and float64, or whose text changes form
#: (exponent, sign, zero, non-finite)
EDGES = [0.0, -0.0, 0.04, 0.1, 1 / 3, -2.5e-5, 1e-4, 1e16, 123456789.125, 1e-300, np.inf, -np.inf, np.nan]


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_the_one_csv_writer_writes_each_value_as_its_own_dtype_s_shortest_text(dtype):
    # what simulate wrote before the run folder's writer: str() of each NumPy scalar, joined by commas
    values = np.concatenate(
        [np.asarray(EDGES), np.random.default_rng(3).standard_normal(200) * 10.0 ** np.arange(-6, 4).repeat(20)]
    )
    cols = {c: (values * (k + 1)).astype(dtype) for k, c in enumerate(COLUMNS)}
    want = (
        ",".join(COLUMNS)
        + "\n"
        + "".join(",".join(str(v) for v in row) + "\n" for row in zip(*(cols[c] for c in COLUMNS), strict=True))
    )
    assert csv_text(COLUMNS, trajectory_rows(cols)) == want
    # and each text reads back to its value in its dtype (float32: "0.04", not "0.03999999910593033")
    back = np.asarray([[float(x) for x in line.split(",")] for line in want.splitlines()[1:]], dtype)
    np.testing.assert_array_equal(back, np.column_stack([cols[c] for c in COLUMNS]))
    assert str(dtype(0.04)) == "0.04"
