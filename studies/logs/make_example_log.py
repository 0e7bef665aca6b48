"""Write ``studies/logs/eight.csv``: the example flight log of the calibrated-vehicle study.

A stand-in for a real camera log (``python studies/logs/make_example_log.py``, float64): a
craft whose J, b_lin, b_rot, F_fwd, F_rev lie 15 % off MODEL.md's defaults flies the
default figure-eight for 60 s under the paper's law, its controller knowing the craft (the
model is the plant, as in a study whose vehicle.file is the calibration), with a constant
disturbance and a camera that sees the pose with uniform noise (0.01 m, 0.01 m, 0.02 rad)
and finite-difference velocities.  The log holds what such a craft's tracker records: the
*measured* pose (the one the controller used) and the fan commands.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

from hovercraft_jax.core import Lissajous, RunSettings, VehicleParams, flat_reference, noise_sequence  # noqa: E402
from hovercraft_jax.core.keys import stream, vehicle_key  # noqa: E402
from hovercraft_jax.core.simulate import single_run  # noqa: E402
from hovercraft_jax.study.flightlog import commands_of_forces, write_log  # noqa: E402

#: the craft that flew (its m and l are what the user weighs and measures: the defaults)
TRUE = VehicleParams(J=0.0104, b_lin=0.51, b_rot=0.0052, F_fwd=0.46, F_rev=0.34)
SEED = 11
#: camera noise amplitudes (uniform) on x, y [m], theta [rad]; velocities from differences
CAMERA = (0.01, 0.01, 0.02, 0.0, 0.0, 0.0)
#: disturbance level: planar norm [m/s^2] (x, y), yaw [rad/s^2]
LEVEL = (0.02, 0.02, 0.05)


def main() -> None:
    ref = Lissajous()
    model = TRUE
    r0 = flat_reference(ref, jnp.zeros(()), model)
    X0 = jnp.stack([r0.p[0], r0.p[1], r0.theta_r, r0.dp[0], r0.dp[1], r0.dtheta_r])
    run = RunSettings(duration=60.0, velocity="fd")
    cols = single_run(
        reference=ref, X0=X0, seed=SEED, vehicle=TRUE, model=model, noise=list(CAMERA), disturbance=list(LEVEL), run=run
    )
    # the pose the camera gave the controller: the true pose plus the run's own noise draw
    u = np.asarray(noise_sequence(stream(vehicle_key(SEED, 0, 0), "noise"), run.n_samples(), jnp.float64))
    pose = np.stack([cols["x"], cols["y"], cols["theta"]], axis=1) + u[:, :3] * np.asarray(CAMERA[:3])
    out = Path(__file__).with_name("eight.csv")
    write_log(out, cols["t"], pose, commands_of_forces(cols["Fs"], cols["Fp"]))


if __name__ == "__main__":
    main()
