"""A Monte Carlo cell (MODEL.md §7): one point of a sweep, everything its vehicles share.

:class:`Cell`: the nominal vehicle and gains, the reference, run settings, the metric window
and the spreads of the draws (:class:`DrawSpec`); the fields a spread draws
(:data:`VEHICLE_FIELDS`, :data:`GAIN_FIELDS`) and the default threshold grids of the
last-exceedance times.  How a cell's vehicles are drawn from it is :mod:`.draws`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import jax
import numpy as np

from ..core.params import Gains, RunSettings, VehicleParams
from ..core.plant import Actuator

__all__ = ["DrawSpec", "Cell", "VEHICLE_FIELDS", "GAIN_FIELDS", "DEFAULT_THRESHOLDS", "DEFAULT_ANGLE_THRESHOLDS"]

VEHICLE_FIELDS = ("m", "J", "l", "b_lin", "b_rot", "F_fwd", "F_rev")
#: gains that are drawn with a spread (theta_max is a structural limit, kept fixed)
GAIN_FIELDS = ("lam", "k", "lam_theta", "eps", "eps_theta")

#: error thresholds [m] for the last-exceedance times (log grid, ratio ~1.12)
DEFAULT_THRESHOLDS = tuple(float(x) for x in np.geomspace(1e-3, 20.0, 88))
#: orientation-error thresholds [rad]
DEFAULT_ANGLE_THRESHOLDS = tuple(float(x) for x in np.geomspace(1e-3, 3.0, 36))


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class DrawSpec:
    """How one cell's vehicles are drawn (all relative spreads are fractions).

    noise (6,): amplitude of nu per component; dist_level (3,): disturbance level;
    dist_hold [s], f_min/f_max [Hz]: disturbance model options; init_offset [m]: start
    uniform in a disk about p_r(0); init_heading [rad]: heading within +-this of
    theta_r(0); init_velocity [m/s]: per-component uniform spread about p_r'(0);
    gains (5,): relative spreads of :data:`GAIN_FIELDS`; vehicle (7,): of
    :data:`VEHICLE_FIELDS`; rev_ratio: relative spread of F_rev/F_fwd on top;
    fan_tau: relative spread of the fan time constant; fan_gain: per-fan thrust
    magnitude error (each fan's force scaled by 1 + fan_gain u, u uniform in [-1, 1]);
    dist_offset (3,): the pinned disturbance added to every vehicle's (None: none);
    law_gains: relative spreads of a plugin law's gains, in its ``gains_type`` field order
    (None: a built-in law, whose gains ``gains`` spreads).
    """

    noise: Any
    dist_level: Any
    dist_hold: Any = 2.0
    f_min: Any = 0.05
    f_max: Any = 0.5
    init_offset: Any = 0.5
    init_heading: Any = 0.5
    init_velocity: Any = 0.0
    gains: Any = (0.0,) * 5
    vehicle: Any = (0.0,) * 7
    rev_ratio: Any = 0.0
    fan_tau: Any = 0.0
    fan_gain: Any = 0.0
    dist_offset: Any = None
    law_gains: Any = None
    dist_model: str = field(default="constant", metadata={"static": True})
    gains_log: bool = field(default=False, metadata={"static": True})


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Cell:
    """Everything shared by the vehicles of one cell (all numbers traced).

    transient [s]: start of the metric window (its end is the run's duration);
    cap [m]: an error beyond it counts as divergence; thresholds [m] and
    angle_thresholds [rad]: grids of the last-exceedance times; actuator: nominal
    fan non-idealities (``None``: ideal fans); plant: the true plant's nominal vehicle, about
    which the plants are drawn (``None``: ``vehicle``).  ``vehicle`` is always the
    controller's model (and the vehicle of the reference's start state).
    """

    vehicle: VehicleParams
    gains: Gains
    reference: Any
    run: RunSettings
    draws: DrawSpec
    transient: Any = 40.0
    cap: Any = 50.0
    thresholds: Any = DEFAULT_THRESHOLDS
    angle_thresholds: Any = DEFAULT_ANGLE_THRESHOLDS
    actuator: Actuator | None = None
    plant: VehicleParams | None = None
