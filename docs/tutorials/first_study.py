# %% [markdown]
# # Your first study
#
# A *study* is a TOML file that names a reference trajectory, a vehicle, noise, a disturbance
# and the axes to sweep; `hovercraft-mc sweep` flies every cell of it with many vehicles at
# once and writes what it found into one run folder. This tutorial runs the paper's radius
# study at its small size, looks at its figure, and reads its summary from Python.
#
# From a fresh clone the first figure is five commands away:
#
# ```
# git clone <this repository> hovercraft-jax && cd hovercraft-jax   # 1, 2
# python -m pip install -e ".[test]"                                  # 3
# hovercraft-mc sweep studies/radius.toml --quick --out runs/radius   # 4
# open runs/radius/radius_ultimate.png                                # 5 (xdg-open on Linux)
# ```
#
# Every cell of this page was run when the documentation was built, from the repository root,
# exactly as shown.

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
# ## The study file
#
# `studies/radius.toml` is the paper's radius study (Figs. 9–10): a circle flown at 0.5 m/s,
# uniform measurement noise and a constant disturbance of level 0.05 on every component, and 11
# radii from the D-feasibility edge (0.8 m) outwards. Its `[quick]` table makes the small
# variant that `--quick` runs: 64 vehicles per radius for 20 s instead of 1000 for 80 s.

# %%
print(pathlib.Path("studies/radius.toml").read_text())

# %% [markdown]
# ## Run it
#
# `sweep` validates every key first (a bad one is one line and exit status 2, before anything
# runs), then prints a progress bar per chunk on stderr and a one-line summary.

# %% language="bash"
# hovercraft-mc sweep studies/radius.toml --quick --out runs/radius

# %% [markdown]
# The run folder holds the summary table, the per-vehicle samples, the resolved study, the
# provenance and the figures ([Output files](../reference/outputs.md)):

# %%
sorted(p.name for p in pathlib.Path("runs/radius").iterdir())

# %% [markdown]
# ## Its summary in xarray
#
# `hovercraft_jax.load_sweep` reads a finished sweep as an `xarray.Dataset`: each swept name is
# a dimension, each `summary.csv` column a variable, and the study and `meta.json` are in
# `.attrs`. `ultimate_p90` is the 90th percentile over the vehicles of each vehicle's *ultimate
# bound*, its largest tracking error ‖e‖ after the transient; `ultimate_p90_ci_low` and
# `_high` are its 95 % distribution-free interval ([the statistics](../explanation/statistics.md)).

# %%
import hovercraft_jax

ds = hovercraft_jax.load_sweep("runs/radius")
ds[["ultimate_p50", "ultimate_p90", "ultimate_p90_ci_low", "ultimate_p90_ci_high", "converged_frac", "d_margin"]]

# %% [markdown]
# Select and compute as with any xarray data, e.g. the radius with the largest p90 bound:

# %%
worst = ds["ultimate_p90"].idxmax("reference.radius")
print(f"largest p90 bound {float(ds['ultimate_p90'].max()):.3f} m at R = {float(worst):g} m")

# %% [markdown]
# ## Its figure
#
# The bound rises steeply toward the D-feasibility edge (R = 0.8 m), as the paper says; the
# shaded band is the p90's interval. At 64 vehicles and 20 s the intervals are wide: the full
# study (`hovercraft-mc sweep studies/radius.toml --out runs/radius-full`, about a minute on 2
# cores) narrows them, and its committed figures are in
# [the next tutorial](the_paper.py).

# %%
from IPython.display import Image

Image("runs/radius/radius_ultimate.png")
