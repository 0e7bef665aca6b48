# %% [markdown]
# # How bad can it get
#
# A Monte Carlo sweep reports quantiles of *random* vehicles. Theorem 6 bounds the error for
# *every* admissible noise and disturbance, and a user may ask for the risk of an error far
# beyond the p99. Two commands answer: `worst-case` searches the admissible realisation that
# maximises the error, and `tail` estimates the probability of exceeding a level B down to
# 1e-6 and below, where crude Monte Carlo would need millions of vehicles.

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

# %% [markdown]
# ## The worst case
#
# A small study: the 1 m circle at 0.5 m/s with noise and a constant disturbance of level 0.05,
# 10 s runs. Its `[worstcase]` table picks the receding-horizon adversary (`method = "rollout"`):
# at every control sample it tries the corners of the noise box and a few admissible pushes of
# the disturbance, looks a few samples ahead on the true loop, and plays the worst. It plays one
# vehicle whose plant, gains and start are fixed, and is compared with random draws.

# %%
pathlib.Path("bad.toml").write_text("""\
[study]
name = "bad"
seed = 11
vehicles = 64
chunk = 64
duration = 10.0
transient = 5.0

[scenario]
reference.kind = "circle"
reference.radius = 1.0
reference.speed = 0.5
noise.level = 0.05
disturbance.level = 0.05
disturbance.model = "constant"

[worstcase]
method = "rollout"
rollout_horizon = 5
rollout_interior = 2
rollout_directions = 2
random_fixed = 16
""")

# %% language="bash"
# hovercraft-mc worst-case bad.toml --out runs/worstcase

# %% [markdown]
# `worst_found` is the largest window-max ‖e‖ the adversary reached, a lower bound on the
# supremum that Theorem 6 bounds; `mc_p99` and `mc_max` are the cell's random vehicles',
# `fixed_random_max` the largest of 16 random draws on the adversary's vehicle.

# %%
import pandas as pd

pd.read_csv("runs/worstcase/worstcase.csv")[["worst_found", "mc_p99", "mc_max", "fixed_random_max", "ratio_mc_max"]]

# %% [markdown]
# At full size (`results/worstcase`: 10 seeds per method, 768 simulations per run) random draws
# understate the supremum by a factor of 2.3 to 2.7: the receding-horizon adversary, which
# plays every sample, reaches 0.41–0.44 m where the Monte Carlo maximum of 1000 vehicles is
# 0.16–0.19 m. Every reported worst case is stored and replays exactly
# (`hovercraft_jax.analyses.worstcase.rerun_stored(DIR, cell)`).

# %%
from IPython.display import Image

Image("results/worstcase/worstcase_methods.png")

# %% [markdown]
# ## The tail
#
# `tail` runs subset simulation over the standard-normal representation of every random input
# of a vehicle (its noise sequence, disturbance, start and spreads: bit for bit the Monte Carlo's
# vehicles), with independent runs giving the interval. Small sizes here (50 samples per level,
# 2 runs), at B = 0.3 m, above every one of the cell's 64 random vehicles:

# %% language="bash"
# hovercraft-mc tail bad.toml --threshold 0.3 --samples 50 --replicates 2 --coverage-reps 0 --out runs/tail

# %% [markdown]
# `p_hat` is the estimated P(window-max ‖e‖ > B) with its interval from the independent runs.
# None of the cell's 64 random vehicles exceeded 0.3 m, so their crude estimate (`crude.csv`) is 0
# with a Clopper–Pearson upper bound of several per cent; subset simulation puts a number and an
# interval on it from 200 simulations. At full size it goes down to 1e-6:

# %%
pd.read_csv("runs/tail/tail.csv")

# %% [markdown]
# ## What they say about the bound
#
# The Monte Carlo bound b (a p90 of random vehicles) is not the supremum of Theorem 6: the
# adversary finds errors 2–3× larger, and those are events random vehicles essentially never
# produce. In `results/tail` every radius reaches P ≈ 1e-6 with about 14,000 simulations per
# cell, and the deepest levels with a positive estimate lie below the worst found in every
# cell. So quote the quantile for what a random flight does, the worst case for what the
# theorem must cover, and the tail for the risk in between. The committed Theorem 6 report
# joins all three (`check-theorem6 --worst-case DIR --tail DIR`). The committed tail per radius:

# %%
Image("results/tail/tail.png")
