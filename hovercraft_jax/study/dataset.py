"""A finished sweep as a labelled array: :func:`load_sweep` (``xarray.Dataset``).

Reads the run folder only through :mod:`.store`'s public readers (``study.toml``:
:func:`~.store.load_stored_study` and :func:`~.store.read_study_text`; ``summary.csv``:
:func:`~.store.read_summary`; ``meta.json``: :func:`~.store.read_meta`).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ..mc import SUMMARY_COLUMNS, CellSummary
from . import store

__all__ = ["CELL_DIM", "load_sweep"]

#: the one dimension of a ``sweep_mode = "zip"`` study's dataset (its swept names are coordinates along it)
CELL_DIM = "cell"

#: summary.csv columns holding integers (the others are floats)
_INT_COLUMNS = frozenset(f.name for f in dataclasses.fields(CellSummary) if f.type in (int, "int"))


def load_sweep(out: str | Path) -> xr.Dataset:
    """The finished sweep in folder ``out`` as an ``xarray.Dataset``.

    * ``study.sweep_mode = "grid"``: one dimension per swept name (dotted, e.g.
      ``reference.radius``), in the study's order, its coordinate the swept values in the
      study's order (a string axis such as ``controller`` gives a string coordinate; a
      list-valued one, its ``summary.csv`` text).  ``"zip"``: one dimension ``cell`` (the
      cell index), the swept names as coordinates along it.  No swept name: scalars.
    * Every ``summary.csv`` column (:data:`~hovercraft_jax.mc.SUMMARY_COLUMNS`: ``vehicles``
      int64, the others float64 parsed from the CSV text, NaN where the CSV says ``nan``;
      ultimate bounds [m], settling times [s], switch rate [1/s]) is a data variable over
      those dimensions.
    * ``.attrs``: ``meta.json``'s entries, scalars (str, int, float, bool) as they are and every
      other value (nested dicts, lists, null) as its JSON text, because netCDF attributes must
      be flat (``json.loads(ds.attrs["health"])`` gives the dict back); plus ``study``: the
      text of the folder's ``study.toml``.

    ``ds["ultimate_p90"].sel({"reference.radius": 2.0})`` is that cell's ``summary.csv`` value.
    Raises :class:`~.store.RunFolderError` (one line) when ``out`` is not a run folder, a file
    is missing or malformed, or a cell of the study has no row yet (an unfinished sweep), and
    :class:`~.schema.StudyError` when its ``study.toml`` is invalid.

    The committed radius sweep, one cell:

    ```pycon
    >>> from pathlib import Path
    >>> import hovercraft_jax
    >>> from hovercraft_jax import load_sweep
    >>> ds = load_sweep(Path(hovercraft_jax.__file__).parents[1] / "results" / "radius")
    >>> ds.sizes["reference.radius"], int(ds["vehicles"].sel({"reference.radius": 2.0}))
    (11, 1000)

    ```
    """
    out = Path(out)
    if not out.is_dir():
        raise store.RunFolderError(f"{out}: no such folder; allowed is the output folder of a sweep")
    text = store.read_study_text(out)
    if text is None:
        raise store.RunFolderError(f"{out / store.STUDY_FILE}: no such file; allowed is the output folder of a sweep")
    study = store.load_stored_study(out)
    meta = store.read_meta(out)
    rows = store.read_summary(out, study)
    n_cells = len(study.cell_values())
    missing = [i for i in range(n_cells) if i not in rows]
    if missing:
        raise store.RunFolderError(
            f"{out / store.SUMMARY_FILE}: {n_cells - len(missing)} of {n_cells} cells finished (first missing: "
            f"{study.cell_label(missing[0])}); allowed is a finished sweep (finish it with --resume)"
        )
    n_axes = len(study.axes)
    columns = {c: [rows[i][n_axes + j] for i in range(n_cells)] for j, c in enumerate(SUMMARY_COLUMNS)}
    data = {c: np.asarray(v, dtype=np.int64 if c in _INT_COLUMNS else np.float64) for c, v in columns.items()}
    attrs = {**_flat_attrs(meta), "study": text}
    axes = {name: _coordinate(values) for name, values in study.axes.items()}
    if study.settings.sweep_mode == "zip" and axes:
        coords: dict[str, Any] = {CELL_DIM: np.arange(n_cells), **{k: (CELL_DIM, v) for k, v in axes.items()}}
        variables = {c: (CELL_DIM, v) for c, v in data.items()}
    else:  # grid: cell i is the C-order (last axis fastest) product of the axes, as Study.cell_values
        dims = tuple(axes)
        shape = tuple(len(v) for v in axes.values())
        coords = dict(axes)
        variables = {c: (dims, v.reshape(shape)) for c, v in data.items()}
    return xr.Dataset(variables, coords=coords, attrs=attrs)


def _coordinate(values: list[Any]) -> np.ndarray:
    """An axis' values as a coordinate array: numbers and strings as they are, anything else
    (a list value) as its ``summary.csv`` text."""
    if all(isinstance(v, (bool, int, float, str)) for v in values):
        return np.asarray(values)
    return np.asarray([store.fmt_value(v) for v in values])


def _flat_attrs(meta: dict[str, Any]) -> dict[str, Any]:
    return {k: v if isinstance(v, (bool, int, float, str)) else json.dumps(v) for k, v in meta.items()}
