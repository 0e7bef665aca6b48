"""hovercraft_jax.load_sweep: a run folder (written through RunFolder and the store's writers,
nothing simulated) as an xarray.Dataset: swept names as dimensions (grid) or coordinates along ``cell``
(zip), every summary.csv column a data variable equal to its CSV text, meta.json in the attrs."""

import csv
import json
import math
import tomllib

import numpy as np
import pytest
import xarray as xr

import hovercraft_jax
from hovercraft_jax.mc import SUMMARY_COLUMNS, CellSummary
from hovercraft_jax.study import RunFolder, RunFolderError, StudyError, load_sweep, parse_study, store

STUDY = """
[study]
name = "t"
seed = 3
vehicles = 16
duration = 2.0
transient = 1.0
sweep_mode = "{mode}"

[scenario]
noise.level = 0.02

[sweep]
"""

META = {"x64": True, "seed": 3, "wall_s": 1.5, "figures": None, "outputs": ["summary.csv"], "health": {"0": {"a": 1}}}


def _row(i):
    """Cell i's row: every value depends on i and on the column (vehicles an int, one NaN)."""
    values = {c: (10 + i if c == "vehicles" else i + k / 100) for k, c in enumerate(SUMMARY_COLUMNS)}
    values["ultimate_p90_ci_high"] = float("nan")
    return CellSummary.from_mapping(values)


def _folder(tmp_path, mode, axes, rows=None):
    doc = tomllib.loads(STUDY.format(mode=mode))
    doc["sweep"] = axes
    study = parse_study(doc, "t.toml")
    out = tmp_path / mode
    n = len(study.cell_values())
    with RunFolder(out, "sweep").open(command=["test"], **META) as run:
        run.write_study(study)
        store.write_summary(run, study, {i: _row(i) for i in (range(n) if rows is None else rows)})
    return out, study


def _csv_rows(out):
    with open(out / "summary.csv", newline="") as f:
        return list(csv.DictReader(f))


def _same(a, b):
    return (math.isnan(a) and math.isnan(b)) or a == b


def test_grid_sweep_is_a_dataset_over_the_swept_names(tmp_path):
    axes = {
        "reference.radius": [4.0, 2.0, 1.0],
        "controller": ["paper", "nearest"],
    }  # decreasing: the study order, not sorted
    out, study = _folder(tmp_path, "grid", axes)
    ds = hovercraft_jax.load_sweep(out)
    assert isinstance(ds, xr.Dataset)
    assert tuple(ds.dims) == ("reference.radius", "controller") and dict(ds.sizes) == {
        "reference.radius": 3,
        "controller": 2,
    }
    assert ds["reference.radius"].values.tolist() == [4.0, 2.0, 1.0]
    assert ds["controller"].values.tolist() == ["paper", "nearest"] and ds["controller"].dtype.kind == "U"
    assert set(ds.data_vars) == set(SUMMARY_COLUMNS) and ds["vehicles"].dtype == np.int64
    rows = _csv_rows(out)
    assert len(rows) == 6
    for row in rows:
        cell = ds.sel({"reference.radius": float(row["reference.radius"]), "controller": row["controller"]})
        for c in SUMMARY_COLUMNS:
            got = cell[c].item()
            assert _same(got, int(row[c]) if c == "vehicles" else float(row[c])), (row, c)
    # cell i of the study is the row-major product of its axes
    for i, v in enumerate(study.cell_values()):
        assert ds["ultimate_p50"].sel(v).item() == _row(i).ultimate_p50
    # meta.json: scalars as they are, the rest as JSON text; the study's text
    assert ds.attrs["x64"] is True and ds.attrs["seed"] == 3 and ds.attrs["wall_s"] == 1.5
    assert json.loads(ds.attrs["health"]) == META["health"] and json.loads(ds.attrs["figures"]) is None
    assert json.loads(ds.attrs["outputs"]) == ["summary.csv"]
    assert ds.attrs["study"] == (out / "study.toml").read_text()
    assert all(isinstance(v, (bool, int, float, str)) for v in ds.attrs.values())  # flat
    # ... so it writes as netCDF (here netCDF3 through SciPy) and reads back
    ds.to_netcdf(tmp_path / "s.nc", engine="scipy")
    back = xr.load_dataset(tmp_path / "s.nc", engine="scipy")
    assert json.loads(back.attrs["health"]) == META["health"] and back.attrs["study"] == ds.attrs["study"]
    np.testing.assert_array_equal(back["ultimate_p50"].values, ds["ultimate_p50"].values)
    assert back["controller"].values.tolist() == ["paper", "nearest"]


def test_zip_sweep_is_a_dataset_over_cells(tmp_path):
    out, study = _folder(tmp_path, "zip", {"reference.radius": [1.0, 2.0], "gains.k": [0.3, 0.6]})
    ds = load_sweep(out)
    assert tuple(ds.dims) == ("cell",) and ds.sizes["cell"] == 2
    assert ds["gains.k"].dims == ("cell",) and ds["gains.k"].values.tolist() == [0.3, 0.6]
    assert ds["reference.radius"].values.tolist() == [1.0, 2.0]
    for i, row in enumerate(_csv_rows(out)):
        assert ds["ultimate_p90"].sel(cell=i).item() == float(row["ultimate_p90"]) == _row(i).ultimate_p90
        assert ds["vehicles"].sel(cell=i).item() == int(row["vehicles"])
    one = ds.swap_dims(cell="gains.k").sel({"gains.k": 0.6})
    assert one["d_margin"].item() == _row(1).d_margin


def test_missing_or_unfinished_folders_are_one_line_errors(tmp_path):
    with pytest.raises(RunFolderError, match="no such folder"):
        load_sweep(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(RunFolderError, match="study.toml: no such file"):
        load_sweep(tmp_path / "empty")
    out, _ = _folder(tmp_path, "grid", {"reference.radius": [1.0, 2.0]}, rows=[0])
    with pytest.raises(RunFolderError, match="1 of 2 cells finished") as err:
        load_sweep(out)
    assert "\n" not in str(err.value) and "reference.radius = 2.0" in str(err.value)
    (out / "meta.json").unlink()
    with pytest.raises(RunFolderError, match="meta.json: no such file"):
        load_sweep(out)
    (out / "study.toml").write_text("[study]\nvehicles = -1\n")
    with pytest.raises(StudyError):
        load_sweep(out)
