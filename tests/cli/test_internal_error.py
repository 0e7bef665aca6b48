"""An unexpected exception in a command is one line naming its cause and asking for a report,
exit status 1 (the traceback with HOVERCRAFT_DEBUG=1), and the folder it left is accepted by a
rerun with the option the line names."""

import argparse

import pytest

import hovercraft_jax.cli.tail as tail_command
from hovercraft_jax.cli import DEBUG_VAR, internal_error_line, main

STUDY = """
[study]
name = "t"
vehicles = 4
chunk = 4
duration = 2.0
transient = 1.0
"""


def _crash(*args, **kwargs):
    raise OverflowError("a bug\nsecond line")


@pytest.mark.parametrize("debug", ["", "1"])
def test_a_crash_is_one_line_exit_1_and_force_accepts_the_folder(tmp_path, capsys, monkeypatch, debug):
    monkeypatch.setenv(DEBUG_VAR, debug)
    monkeypatch.setattr(tail_command, "run_tail", _crash)
    study = tmp_path / "s.toml"
    study.write_text(STUDY)
    out = tmp_path / "out"
    args = ["tail", str(study), "--threshold", "0.2", "--coverage-reps", "0", "--out", str(out)]
    assert main(args) == 1
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]
    assert last.startswith("hovercraft-mc tail: internal error: OverflowError: a bug -- please report it"), last
    assert f"{str(out)!r} holds an unfinished run: rerun with --force to replace it" in last, last
    assert ("Traceback" in err) == bool(debug), err
    assert len(err.strip().splitlines()) == 1 or debug
    assert main(args) == 2  # the folder is not empty ...
    capsys.readouterr()
    assert main([*args, "--force"]) == 1  # ... and --force accepts it (the same crash, past the folder checks)
    assert "holds an unfinished run" in capsys.readouterr().err


def test_the_line_offers_resume_where_the_command_has_it(tmp_path):
    (tmp_path / "study.toml").write_text("")
    ns = argparse.Namespace(command="sweep", out=tmp_path, resume=False)
    line = internal_error_line(ns, RuntimeError())
    assert line.endswith("rerun with --resume to continue it or --force to replace it"), line
    assert "internal error: RuntimeError -- please report" in line
    empty = argparse.Namespace(command="simulate", out=tmp_path / "new")
    assert "unfinished" not in internal_error_line(empty, KeyError("x"))
