"""``plant.*``: the true plant's nominal values apart from the controller's model ``vehicle.*``;
the drawn plants spread about the plant, the controller keeps the model."""

import math

import jax
import jax.numpy as jnp
import numpy as np

from hovercraft_jax.core.keys import vehicle_key
from hovercraft_jax.mc import cell_scenario
from hovercraft_jax.study import build_cell, parse_study
from hovercraft_jax.study.build import plant_of

SETTINGS = {"vehicles": 2, "duration": 0.4, "transient": 0.2}


def _cell(scenario):
    study = parse_study({"study": SETTINGS, "scenario": scenario}, "p.toml")
    cfg = study.cells()[0]
    return cfg, build_cell(cfg, study.settings), study


def test_plant_keys_default_to_the_model_and_set_only_what_they_name():
    cfg, cell, _ = _cell({"vehicle.m": 0.8})
    assert plant_of(cfg) is None and cell.plant is None  # no plant table: the plant is the model
    cfg, cell, _ = _cell({"vehicle.m": 0.8, "vehicle.J": 0.01, "plant.m": 1.2, "plant.F_rev": 0.3})
    assert cell.vehicle.m == 0.8 and cell.vehicle.F_rev == 0.4  # the model is untouched
    assert (cell.plant.m, cell.plant.J, cell.plant.F_rev, cell.plant.l) == (1.2, 0.01, 0.3, 0.075)


def test_plant_spreads_centre_on_the_plant_and_the_controller_keeps_the_model():
    s, n = 0.3, 2000
    _, cell, _ = _cell({"vehicle.m": 0.8, "plant.m": 1.2, "spread.m": s})
    keys = jax.vmap(lambda i: vehicle_key(0, 0, i))(jnp.arange(n))
    sc = jax.jit(cell_scenario)(keys, cell)[0]  # one compiled draw (eager vmap dispatches op by op)
    m = np.asarray(sc.vehicle.m, float)
    # m = 1.2 (1 + s u), u ~ U[-1, 1]: sd of the mean = 1.2 s / sqrt(3 n); bound 5 sd (fixed before the run)
    assert abs(m.mean() - 1.2) < 5 * 1.2 * s / math.sqrt(3 * n)
    assert m.min() >= 1.2 * (1 - s) * (1 - 1e-6) and m.max() <= 1.2 * (1 + s) * (1 + 1e-6)
    assert m.max() > 1.2 * (1 + 0.98 * s) and m.min() < 1.2 * (1 - 0.98 * s)  # the whole band is used
    assert float(sc.model.m) == np.float32(0.8)  # the controller's model: the nominal vehicle.m
