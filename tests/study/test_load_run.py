"""``load_run`` reads every run folder committed under ``results/`` that has a ``meta.json``, as the
kind its files show; ``verify`` refuses a folder of another kind in one line (exit 2)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hovercraft_jax.cli import main
from hovercraft_jax.study import load_run

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "results"
#: the file that only a folder of each kind holds (the test's own table, from the commands' docs)
MARKERS = {
    "theorem6.json": "theorem6",
    "worstcase.csv": "worst-case",
    "tail.csv": "tail",
    "candidates.csv": "tune",
    "replay.json": "replay",
    "calibration.json": "calibrate",
    "trajectory.csv": "simulate",
    "benchmarks.json": "bench",
    "sensitivity.csv": "sensitivity",
    "certify.json": "certify",
    "summary.csv": "sweep",
}
FOLDERS = sorted(p.parent for p in RESULTS.rglob("meta.json"))


def _expected_kind(folder: Path) -> str:
    kinds = {kind for name, kind in MARKERS.items() if (folder / name).is_file()}
    assert len(kinds) == 1, f"{folder}: marker files of {sorted(kinds)}"
    return kinds.pop()


def test_results_hold_run_folders() -> None:
    assert len(FOLDERS) >= 20 and RESULTS / "radius" in FOLDERS and RESULTS / "worstcase" in FOLDERS


@pytest.mark.parametrize("folder", FOLDERS, ids=lambda p: str(p.relative_to(RESULTS)))
def test_load_run_reads_each_committed_folder_as_its_kind(folder: Path) -> None:
    kind = _expected_kind(folder)
    run = load_run(folder)
    assert run.kind == kind and run.meta.kind == kind and run.path == folder
    stored = json.loads((folder / "meta.json").read_text(encoding="utf-8"))
    assert stored.get("kind", kind) == kind  # a folder written before `kind` existed: read from its files
    assert run.meta.complete and run.meta.x64 is stored["x64"]
    assert "meta.json" not in run.files and set(run.meta.figures) <= set(run.files)
    nested = {str(p.parent.relative_to(folder)) for p in folder.rglob("meta.json") if p.parent != folder}
    assert not any(f.split("/")[0] in nested for f in run.files)  # a nested run folder is its own run
    if kind == "sweep":
        assert len(run.table("summary.csv")) == len(run.study().cells())


def test_verify_refuses_a_folder_of_another_kind_in_one_line(capsys) -> None:
    folder = RESULTS / "worstcase"
    assert main(["verify", str(folder), "--cells", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"hovercraft-mc verify: error: {folder}: holds a worst-case run, not a sweep; allowed is the output "
        "folder of a sweep"
    ), err


#: committed folders without a meta.json: the benchmark, measured on the AVX-512 machine its numbers
#: (and README) describe, before run folders existed; regenerating it elsewhere would change them
UNRECORDED = {RESULTS / "bench"}


def test_every_committed_run_folder_has_its_meta_json_but_the_benchmark() -> None:
    marked = {p.parent for name in MARKERS for p in RESULTS.rglob(name)}
    assert {f for f in marked if not (f / "meta.json").is_file()} == UNRECORDED


def test_the_benchmark_folder_without_meta_json_is_refused_in_one_line() -> None:
    with pytest.raises(ValueError) as info:
        load_run(RESULTS / "bench")
    assert str(info.value) == (
        f"{RESULTS / 'bench' / 'meta.json'}: no such file; allowed is the --out folder of a hovercraft-mc command"
    )
