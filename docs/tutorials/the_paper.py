# %% [markdown]
# # The paper, claim by claim
#
# The paper's simulations (Sec. 7.1) vary the circle's radius and the level of noise and
# disturbance; its Theorem 6 says what the error should do. This tutorial redraws the noise
# figure at its small size, shows the committed full-size radius and noise figures, and reads
# the Theorem 6 report: how to read a verdict, and what *fragile* means.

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
# ## The noise figure
#
# `studies/noise.toml` sweeps the common level a of noise and disturbance on circles of 1, 2
# and 4 m. Its quick variant runs two levels on the 2 m circle:

# %% language="bash"
# hovercraft-mc sweep studies/noise.toml --quick --out runs/noise

# %%
from IPython.display import Image

Image("runs/noise/noise_ultimate.png")

# %% [markdown]
# The full study (10 levels × 3 radii × 1000 vehicles × 80 s) is committed in `results/noise`.
# The dash-dot lines mark the *breakdown level*: the smallest level at which fewer than 90 % of
# the vehicles converge, decided by a 95 % Clopper–Pearson interval — the definition Theorem 6
# claim 4 uses too. No vehicle diverges (Lemma 1 bounds the velocities), but at a ≥ 0.2 the
# error grows to the size of the circle.

# %%
Image("results/noise/noise_ultimate.png")

# %% [markdown]
# ## The radius figures
#
# The committed radius study (`results/radius`, 11 radii × 1000 vehicles × 80 s): the bound
# rises steeply toward the D-feasibility edge at R = 0.8 m (margin 2.4 %), and creeps up at
# large radii, where the reference force u1r, and with it the lateral authority in (17), falls.

# %%
Image("results/radius/radius_ultimate.png")

# %%
Image("results/radius/radius_bands.png")

# %% [markdown]
# ## The Theorem 6 check
#
# `hovercraft-mc check-theorem6 --out DIR` runs the sub-studies of `studies/theorem6/` and
# decides each claim by a rule fixed in advance. `--quick` decides them sequentially on the
# full run's first vehicles (at most 25 % of its vehicle-runs, under 3 minutes on 2 cores);
# `--dry-run` prices it without running it. Here is its plan:

# %% language="bash"
# hovercraft-mc check-theorem6 --quick --dry-run --out runs/theorem6

# %% [markdown]
# Run it without `--dry-run` to get your own report. The full check is committed in
# `results/theorem6` ([its report](../results/theorem6/theorem6.md)); its JSON holds, per
# claim, the verdict, the rule that decided it, the key numbers and the sensitivity variants:

# %%
import json
import pathlib

report = json.loads(pathlib.Path("results/theorem6/theorem6.json").read_text())
for number, claim in report.get("claims").items():
    fragile = ", ".join(claim["fragile"]) or "robust"
    print(f"{number}. {claim['title']}: {claim['label']}  [{fragile}]")

# %% [markdown]
# ## How to read a verdict
#
# *supported* means the claim's test passed at its stated confidence; *violated* that the data
# contradict it (one lost vehicle on a D-feasible reference would be a counterexample to
# boundedness); *inconclusive* that neither could be decided with the vehicles run; *supported
# within ...* that it holds on a committed domain only. Every verdict states its rule:

# %%
claims = report["claims"]
claim = claims["1"]
evidence = claim["evidence"]
print(claim["claim"])
print("rule:", claim["rule"])
print("evidence:", {name: evidence.get(name) for name in ("lost", "runs", "cp_upper")})

# %% [markdown]
# ## What *fragile* means
#
# Each verdict is recomputed under at least three alternative thresholds. A verdict that one of
# them flips is *fragile*, labelled with that variant: the verdict depends on a choice the
# theorem leaves open ("small enough"), so quote it with the variant. Claim 1 is fragile at
# `bounded_tol = 1e-4`: 21,000 clean runs bound the lost fraction below the pre-registered
# 1e-3, not below 1e-4.

# %%
for variant in claim["sensitivity"]:
    print(f"{variant['variant']:>18}: {variant['verdict']}  ({variant['why']})")

# %% [markdown]
# [Theorem 6 and its verdicts](../explanation/theorem6.md) says what a verdict can and cannot
# claim. The figure of claim 4, the smallness condition: the breakdown level per radius against
# the predicted range.

# %%
Image("results/theorem6/theorem6_c4_smallness.png")
