"""Write ``studies/logs/eight.csv``: the example flight log of the calibrated-vehicle study.

A stand-in for a real camera log (``python studies/logs/make_example_log.py``, float64): a
craft whose J, b_lin, b_rot, F_fwd, F_rev lie 15 % off MODEL.md's defaults flies the
default figure-eight for 60 s under the paper's law, its controller knowing the craft (the
model is the plant, as in a study whose vehicle.file is the calibration), with a constant
disturbance and a camera that sees the pose with uniform noise (0.01 m, 0.01 m, 0.02 rad)
and finite-difference velocities.  The log holds what such a craft's tracker records: the
*measured* pose (the one the controller used) and the fan commands.

Logs of a craft with fan lag (``--tau S``, the simulator's first-order lag) or a one-sample
command delay (``--delay 1``), another seed or duration go to ``--out PATH``, e.g.
``python studies/logs/make_example_log.py --tau 0.1 --out /tmp/lagged.csv``: the same
flight with those fans.  Without options the script writes ``eight.csv`` as committed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

from hovercraft_jax.core import Lissajous, RunSettings, VehicleParams, flat_reference, noise_sequence  # noqa: E402
from hovercraft_jax.core.keys import stream, vehicle_key  # noqa: E402
from hovercraft_jax.core.plant import Actuator  # noqa: E402
from hovercraft_jax.core.simulate import single_run  # noqa: E402
from hovercraft_jax.study.flightlog import commands_of_forces, write_log  # noqa: E402

#: the craft that flew (its m and l are what the user weighs and measures: the defaults)
TRUE = VehicleParams(J=0.0104, b_lin=0.51, b_rot=0.0052, F_fwd=0.46, F_rev=0.34)
SEED = 11
#: camera noise amplitudes (uniform) on x, y [m], theta [rad]; velocities from differences
CAMERA = (0.01, 0.01, 0.02, 0.0, 0.0, 0.0)
#: disturbance level: planar norm [m/s^2] (x, y), yaw [rad/s^2]
LEVEL = (0.02, 0.02, 0.05)
#: the committed log
EIGHT = Path(__file__).with_name("eight.csv")


def example_log(
    path: str | Path, *, seed: int = SEED, duration: float = 60.0, tau: float = 0.0, delay: int = 0
) -> None:
    """Write the log of :data:`TRUE` flying the figure-eight for ``duration`` [s] (a multiple
    of the 0.04 s period) with the camera :data:`CAMERA`, the disturbance :data:`LEVEL` drawn
    from ``seed``; ``tau`` [s] > 0: the fans follow their commands through the simulator's
    first-order lag; ``delay`` (0 or 1) [samples]: each command acts one period late.  The
    logged commands are the ones the controller issued (with a delay, the last row, whose
    command never acted, is left out).  Run it in float64 (this module turns x64 on)."""
    if tau < 0 or delay not in (0, 1):
        raise ValueError(f"tau = {tau!r}, delay = {delay!r}: allowed is tau >= 0 [s] and delay 0 or 1")
    ref = Lissajous()
    model = TRUE
    r0 = flat_reference(ref, jnp.zeros(()), model)
    X0 = jnp.stack([r0.p[0], r0.p[1], r0.theta_r, r0.dp[0], r0.dp[1], r0.dtheta_r])
    run = RunSettings(duration=duration, velocity="fd")
    actuator = None if (tau == 0 and delay == 0) else Actuator(tau=tau, lag=tau > 0, delay=delay)
    cols = single_run(
        reference=ref,
        X0=X0,
        seed=seed,
        vehicle=TRUE,
        model=model,
        noise=list(CAMERA),
        disturbance=list(LEVEL),
        run=run,
        actuator=actuator,
    )
    # the pose the camera gave the controller: the true pose plus the run's own noise draw
    u = np.asarray(noise_sequence(stream(vehicle_key(seed, 0, 0), "noise"), run.n_samples(), jnp.float64))
    pose = np.stack([cols["x"], cols["y"], cols["theta"]], axis=1) + u[:, :3] * np.asarray(CAMERA[:3])
    # the run records the forces applied; under a delay row k+1 applies row k's command
    commands = commands_of_forces(cols["Fs"], cols["Fp"])
    n = len(commands) - delay
    write_log(path, cols["t"][:n], pose[:n], commands[delay:])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--tau", type=float, default=0.0, help="fan time constant [s] (default 0: ideal fans)")
    p.add_argument("--delay", type=int, default=0, help="command delay [samples], 0 or 1 (default 0)")
    p.add_argument("--seed", type=int, default=SEED, help=f"seed of the noise and disturbance (default {SEED})")
    p.add_argument("--duration", type=float, default=60.0, help="flight time [s] (default 60)")
    p.add_argument("--out", type=Path, default=EIGHT, help="the log to write (default: eight.csv beside this script)")
    args = p.parse_args()
    example_log(args.out, seed=args.seed, duration=args.duration, tau=args.tau, delay=args.delay)


if __name__ == "__main__":
    main()
