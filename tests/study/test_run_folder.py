"""Damaged or shared run folders: cell checksums (``--resume`` recomputes a damaged cell,
``verify`` reports it), no traceback for any content of a run folder, the advisory lock,
``--resume`` with another ``--chunk``, and the figure stage as a resumable step.

One tiny complete run (2 cells x 64 vehicles x 2 s) serves every test; the folders are
copies of it, and every recomputation reuses its compiled chunk function.
"""

import json
import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

import hovercraft_jax.figures.sweep as fs
from hovercraft_jax.cli import main
from hovercraft_jax.study import store

STUDY = """\
[study]
name = "rf"
seed = 11
vehicles = 64
chunk = 32
duration = 2.0
transient = 1.0

[scenario]
noise.level = 0.02
disturbance.level = 0.02
run.substeps = 1  # one RK4 step per period: a shorter compilation (no check here depends on it)

[sweep]
"reference.radius" = [1.5, 3.0]
"""


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    d = tmp_path_factory.mktemp("rf")
    (d / "study.toml").write_text(STUDY)
    out = d / "ref"
    assert main(["sweep", str(d / "study.toml"), "--out", str(out), "--x64"]) == 0
    return out


def _copy(ref, tmp_path, name="o"):
    out = tmp_path / name
    shutil.copytree(ref, out)
    return out


def _resume(ref, out, *extra):
    return main(["sweep", str(ref.parent / "study.toml"), "--out", str(out), "--x64", "--resume", *extra])


def _same_files(a, b, names=("summary.csv", "samples.npz", "cells/00000.npz", "cells/00001.npz")):
    for n in names:
        assert (a / n).read_bytes() == (b / n).read_bytes(), n


def test_index_records_every_cell_and_meta_every_output(ref):
    index = json.loads((ref / "cells" / "index.json").read_text())
    assert sorted(index) == ["00000.npz", "00001.npz"]
    assert all(v["bytes"] == (ref / "cells" / k).stat().st_size for k, v in index.items())
    meta = json.loads((ref / "meta.json").read_text())
    assert meta["complete"] and meta["cells_complete"] and meta["figures"] == ["rf_ultimate.png"]
    assert meta["outputs"] == ["study.toml", "summary.csv", "samples.npz"]  # in the order written
    assert meta["kind"] == "sweep" and meta["command"] == [
        "hovercraft-mc",
        "sweep",
        str(ref.parent / "study.toml"),
        "--out",
        str(ref),
        "--x64",
    ]


@pytest.mark.parametrize(
    "damage, word",
    [
        (lambda p: p.write_bytes(p.read_bytes()[:100]), "truncated (100 of"),
        (lambda p: p.write_bytes(p.read_bytes()[:-1] + b"x"), "altered (SHA-256 differs"),
        (lambda p: p.unlink(), "missing (recorded in cells/index.json)"),
    ],
    ids=["truncated", "altered", "missing"],
)
def test_damaged_cell_is_reported_by_verify_and_recomputed_identically_by_resume(ref, tmp_path, capsys, damage, word):
    out = _copy(ref, tmp_path)
    damage(out / "cells" / "00001.npz")
    assert main(["verify", str(out), "--cells", "1"]) == 1  # cell 0 re-runs fine, cell 1 is damaged
    text = capsys.readouterr().out
    assert f"DAMAGED cells/00001.npz: {word}" in text and "1 damaged cell file(s)" in text, text
    assert _resume(ref, out) == 0
    cap = capsys.readouterr()
    notes = [line for line in cap.err.splitlines() if "00001.npz" in line]
    assert len(notes) == 1 and word in notes[0] and "recomputing cell 1" in notes[0], cap.err
    assert "1 cells computed, 1 reused" in cap.out, cap.out
    _same_files(ref, out)
    assert main(["verify", str(out), "--all"]) == 0


def _garbage(path):
    path.write_bytes(b"\x00\xff garbage {[" * 7)


def _folder(path):
    path.unlink()
    path.mkdir()
    (path / "x").write_text("x")


DAMAGE = {
    "meta-garbage": ("meta.json", _garbage),
    "meta-folder": ("meta.json", _folder),
    "meta-list": ("meta.json", lambda p: p.write_text("[1, 2]")),
    "study-garbage": ("study.toml", _garbage),
    "study-folder": ("study.toml", _folder),
    "summary-garbage": ("summary.csv", _garbage),
    "summary-folder": ("summary.csv", _folder),
    "index-garbage": ("cells/index.json", _garbage),
    "index-folder": ("cells/index.json", _folder),
    "index-wrong-types": ("cells/index.json", lambda p: p.write_text('{"00000.npz": {"sha256": 1}}')),
    "cell-garbage": ("cells/00000.npz", _garbage),
    "cell-folder": ("cells/00000.npz", _folder),
    "cell-empty": ("cells/00000.npz", lambda p: p.write_bytes(b"")),
    "cells-is-file": ("cells", lambda p: (shutil.rmtree(p), p.write_text("x"))),
    "samples-garbage": ("samples.npz", _garbage),
}


@pytest.mark.parametrize("case", list(DAMAGE))
def test_no_traceback_for_any_content_of_a_run_folder(ref, tmp_path, capsys, case):
    name, damage = DAMAGE[case]
    out = _copy(ref, tmp_path)
    damage(out / name)
    for argv in (["verify", str(out), "--cells", "1"], None):
        code = main(argv) if argv else _resume(ref, out)
        cap = capsys.readouterr()
        assert code in (0, 1, 2), (case, code)
        errors = [line for line in cap.err.splitlines() if "error" in line]
        assert len(errors) <= 1 and "Traceback" not in cap.err, cap.err
        if code == 2:
            assert len(cap.err.strip().splitlines()) == 1, cap.err


@pytest.mark.slow
def test_second_writer_is_refused_until_the_first_dies(ref, tmp_path, capsys):
    out = _copy(ref, tmp_path)
    holder = (
        "import fcntl, os, sys, time\n"
        f"fd = os.open({str(out / '.lock')!r}, os.O_RDWR | os.O_CREAT)\n"
        "fcntl.flock(fd, fcntl.LOCK_EX)\n"
        "os.write(fd, str(os.getpid()).encode())\n"
        "print('locked', flush=True)\n"
        "time.sleep(60)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", holder], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "locked"
        before = sorted(os.listdir(out))
        assert _resume(ref, out) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and f"{out} is in use by process {p.pid}" in err, err
        assert sorted(os.listdir(out)) == before
    finally:
        p.kill()  # SIGKILL: the OS releases the lock
        p.wait()
    time.sleep(0.05)
    assert _resume(ref, out) == 0
    assert "0 cells computed, 2 reused" in capsys.readouterr().out


def test_lock_is_reentrant_in_one_process_and_records_the_pid(tmp_path):
    with store.FolderLock(tmp_path / "d"), store.FolderLock(tmp_path / "d"):
        assert (tmp_path / "d" / ".lock").read_text().strip() == str(os.getpid())
    assert os.listdir(tmp_path / "d") == []  # released and removed


@pytest.mark.slow
def test_resume_with_another_chunk_gives_identical_files(ref, tmp_path, capsys):
    out = _copy(ref, tmp_path)
    (out / "cells" / "00001.npz").unlink()
    assert _resume(ref, out, "--chunk", "4") == 0
    assert "1 cells computed, 1 reused" in capsys.readouterr().out
    _same_files(ref, out)


def test_resume_redraws_a_missing_figure_and_counts_cells_honestly(ref, tmp_path, capsys):
    out = _copy(ref, tmp_path)
    (out / "rf_ultimate.png").unlink()
    assert _resume(ref, out) == 0
    text = capsys.readouterr().out
    assert "0 cells computed, 2 reused" in text and "redrew rf_ultimate.png" in text, text
    assert (out / "rf_ultimate.png").is_file()
    assert _resume(ref, out) == 0  # nothing missing: nothing redrawn
    text = capsys.readouterr().out
    assert "0 cells computed, 2 reused" in text and "drew" not in text, text


def test_interrupted_figure_stage_is_not_complete_and_resume_redraws(ref, tmp_path, capsys, monkeypatch):
    out = _copy(ref, tmp_path)
    (out / "rf_ultimate.png").unlink()
    real = fs.study_figures

    def interrupted(data, folder):
        raise KeyboardInterrupt  # Ctrl-C while drawing

    monkeypatch.setattr(fs, "study_figures", interrupted)
    assert _resume(ref, out) == 130
    meta = json.loads((out / "meta.json").read_text())
    assert meta["complete"] is False and meta["cells_complete"] is True and meta["figures"] is None
    assert meta["kind"] == "sweep" and meta["finished"] is None and meta["command"][-1] == "--resume"
    monkeypatch.setattr(fs, "study_figures", real)
    assert _resume(ref, out) == 0
    assert "drew 1 figure(s)" in capsys.readouterr().out
    meta = json.loads((out / "meta.json").read_text())
    assert meta["complete"] is True and meta["figures"] == ["rf_ultimate.png"]
    assert meta["finished"] >= meta["started"]
    with np.load(out / "samples.npz") as a, np.load(ref / "samples.npz") as b:
        assert all(np.array_equal(a[k], b[k]) for k in b.files)


def test_refused_resume_names_each_key_that_differs_with_both_values(ref, tmp_path, capsys):
    out = _copy(ref, tmp_path)
    assert _resume(ref, out, "--seed", "7") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert f"{out / 'study.toml'}: seed = 11, the run asks seed = 7: the folder holds a different study" in err, err
    assert _resume(ref, out, "--seed", "7", "--vehicles", "65") == 2
    err = capsys.readouterr().err
    assert "seed = 11, the run asks seed = 7; vehicles = 64, the run asks vehicles = 65" in err, err
    _same_files(ref, out)  # nothing touched
