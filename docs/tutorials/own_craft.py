# %% [markdown]
# # Your own craft
#
# From flight logs to "these gains, this bound, and the log is typical of the model": calibrate
# the craft's parameters from a log, write a study that reads them and flies your own path,
# sweep it, tune the gains for it, and replay the log against the calibrated model.
#
# `studies/logs/eight.csv` stands in for a camera log: `studies/logs/make_example_log.py` flew a
# craft whose J, b_lin, b_rot, F_fwd, F_rev lie 15 % off the defaults on the figure-eight for
# 60 s, with a camera of noise 0.01 m / 0.02 rad and a constant disturbance, and logged the
# measured pose and the fan commands at every control sample. Any log with the columns
# `t,x,y,theta,cs,cp` (heading in radians) will do.

# %% tags=["remove_cell"]
# The build runs each tutorial in a fresh scratch folder that sees the repository's studies/
# and results/, so the commands read as they would from the repository root. (Imports stand
# where a reader meets them:)
# ruff: noqa: E402
import os
import pathlib
import sys
import tempfile

_root = pathlib.Path.cwd().resolve().parents[1]
_work = pathlib.Path(tempfile.mkdtemp(prefix="hovercraft-tutorial-", dir=os.environ.get("HOVERCRAFT_DOCS_SCRATCH")))
for _name in ("studies", "results"):
    (_work / _name).symlink_to(_root / _name)
os.chdir(_work)
os.environ["PATH"] = str(pathlib.Path(sys.executable).parent) + os.pathsep + os.environ["PATH"]

# %%
print("".join(pathlib.Path("studies/logs/eight.csv").read_text().splitlines(keepends=True)[:4]))

# %% [markdown]
# ## 1. Calibrate
#
# Weigh the craft and measure the fan lever arm; `calibrate` fits the rest by least squares of
# the simulated against the logged pose through the project's plant (multiple shooting,
# Levenberg–Marquardt, Gauss–Newton standard errors; [the model, §6.7](../model.md)).
# A parameter the log does not excite, or cannot tell from another, is named and held. Add
# `--fit-lag` to fit a fan lag and command delay as well.

# %% language="bash"
# hovercraft-mc calibrate studies/logs/eight.csv --mass 0.8 --arm 0.075 --out runs/mycraft

# %% [markdown]
# `runs/mycraft/vehicle.toml` holds the fitted values, their standard errors, the camera noise
# in a study's units, the disturbance fitted on the log and the fit's quality verdict:

# %%
print(pathlib.Path("runs/mycraft/vehicle.toml").read_text())

# %% [markdown]
# ## 2. A study of your craft on your path
#
# `vehicle.file` reads the fit as the nominal vehicle; `spread.from_stderr = 2` draws each
# vehicle's parameters within ±2 standard errors; `noise.level = "file"` takes the calibrated
# camera noise and `disturbance.vector = "file:eight"` the disturbance fitted on `eight.csv`.
# The path is our own: a figure-eight 5 m × 2.4 m (a Lissajous curve `x = 2.5 sin(wx t)`,
# `y = 1.2 sin(wy t)`, `wx : wy = 1 : 2`), flown at a mean speed of 0.3 and 0.4 m/s; waypoints,
# samples from a CSV file or a Python function work the same way
# ([trajectories](../how-to/trajectories.md)). The `[tune]` table is read by `tune` below.

# %%
pathlib.Path("mycraft.toml").write_text("""\
[study]
name = "mycraft"
seed = 1
vehicles = 64
chunk = 64
duration = 30.0
transient = 15.0

[scenario]
vehicle.file = "runs/mycraft/vehicle.toml"
spread.from_stderr = 2.0
noise.level = "file"
disturbance.vector = "file:eight"
run.velocity = "fd"
reference.kind = "lissajous"
reference.ax = 2.5
reference.ay = 1.2
init.offset = 0.1
init.heading = 0.1

[sweep]
reference.speed = [0.3, 0.4]

[tune]
budget = 8
vehicles = 32
validation_vehicles = 64
""")

# %% [markdown]
# ## 3. Sweep it
#
# Small sizes here (64 vehicles, 30 s); raise `vehicles` and `duration` for a real answer.
# `d_margin` is each cell's D-feasibility margin for this craft (positive: Theorem 6 applies).

# %% language="bash"
# hovercraft-mc sweep mycraft.toml --out runs/mycraft-sweep

# %%
import hovercraft_jax

ds = hovercraft_jax.load_sweep("runs/mycraft-sweep")
ds[["ultimate_p90", "ultimate_p90_ci_low", "ultimate_p90_ci_high", "converged_frac", "d_margin"]].to_dataframe()

# %% [markdown]
# ## 4. Tune the gains
#
# `tune` searches the gains (CMA-ES over log-gains, every candidate on the same vehicles) that
# minimise the worst cell's p90 bound subject to 99 % converged in every cell, then validates
# the default and the tuned gains on fresh vehicles. `runs/mycraft-tune/tuned.toml` is the study
# with the tuned gains: `hovercraft-mc sweep runs/mycraft-tune/tuned.toml` runs it.

# %% language="bash"
# hovercraft-mc tune mycraft.toml --out runs/mycraft-tune

# %%
print(pathlib.Path("runs/mycraft-tune/validation.csv").read_text())

# %% [markdown]
# ## 5. Replay the log
#
# Is the logged flight typical of the calibrated model? `replay` starts many simulated vehicles
# of a study cell at the log's first state and compares the log's error and switching with
# theirs, under each assumption the log cannot tell apart (here `--vary velocity`: the state's
# velocities or finite differences of the camera pose; by default also the fan lag and the
# disturbance). The log flew the default figure-eight, so it is replayed against a study of that
# path with the same calibrated craft:

# %%
pathlib.Path("eight.toml").write_text("""\
[study]
name = "eight"
seed = 3
vehicles = 32
chunk = 32
duration = 60.0
transient = 30.0

[scenario]
vehicle.file = "runs/mycraft/vehicle.toml"
noise.level = "file"
disturbance.vector = "file:eight"
run.velocity = "fd"
reference.kind = "lissajous"
""")

# %% language="bash"
# hovercraft-mc replay studies/logs/eight.csv --study eight.toml --vary velocity --out runs/replay

# %% [markdown]
# The log's error (black) against the simulated 5–95 % and 25–75 % bands of the study's own
# variant: typical when its mean error and switching rate lie within the simulated runs'
# [5, 95] percentiles and at least half its samples inside the band.

# %%
from IPython.display import Image

Image("runs/replay/replay_error.png")
