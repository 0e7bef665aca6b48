#!/usr/bin/env bash
# Regenerate every committed output under results/ (full size) with the installed
# package: `bash results/reproduce.sh`.  About 35 minutes on a 2-core machine, the benchmark
# (results/bench/, last, on a quiet machine; needs the `bench` extra for its Numba rows) included.
set -euo pipefail
cd "$(dirname "$0")/.."
run() { echo "+ $*" >&2; "$@"; }
run hovercraft-mc sweep studies/radius.toml --out results/radius --force
run hovercraft-mc sweep studies/noise.toml --out results/noise --force
run hovercraft-mc sweep studies/baseline_radius.toml --out results/baseline_radius --force
run hovercraft-mc sweep studies/baseline_level.toml --out results/baseline_level --force
run hovercraft-mc sweep studies/experiment.toml --out results/experiment --force
run hovercraft-mc sweep studies/experiment_ablation.toml --out results/experiment/ablation --force
run hovercraft-mc plot compare results/experiment/experiment_vs_ideal.png reference.radius \
    results/radius=ideal results/experiment=experiment --log-y \
    --title "Radius study: experiment's conditions vs ideal"
run hovercraft-mc sweep studies/general.toml --out results/general --force
run hovercraft-mc plot general results/general
run hovercraft-mc sweep studies/waypoints.toml --out results/waypoints --force
run hovercraft-mc calibrate studies/logs/eight.csv --mass 0.8 --arm 0.075 --out results/calibrate --force
run hovercraft-mc sweep studies/calibrated.toml --out results/calibrated --force
run hovercraft-mc replay studies/logs/eight.csv --study studies/calibrated.toml --cell 1 --out results/replay --force
run hovercraft-mc worst-case studies/worstcase.toml --out results/worstcase --force
run hovercraft-mc worst-case studies/worstcase_nonoise.toml --out results/worstcase/nonoise --force
run hovercraft-mc worst-case studies/worstcase_nonoise.toml --out results/worstcase/nonoise_box --bound box --force
run hovercraft-mc worst-case studies/worstcase.toml --out results/worstcase/box --bound box --search disturbance \
    --seeds 0 --population 192 --generations 30 --force  # the first release's disturbance-only search, kept as a baseline
run hovercraft-mc tail studies/radius.toml --threshold 0.15 0.155 0.16 0.165 0.17 0.175 0.18 0.185 0.19 0.195 0.2 0.205 0.21 0.215 0.22 0.225 0.23 0.235 0.24 0.245 0.25 0.255 0.26 0.265 0.27 0.275 0.28 0.285 0.29 0.295 0.3 \
    --out results/tail --samples 500 --replicates 4 --crude-vehicles 1000 --coverage-reps 200 --force
run hovercraft-mc tune studies/experiment.toml --out results/tune/experiment --force
run hovercraft-mc tune studies/radius.toml --out results/tune/radius --force
run hovercraft-mc tune studies/tune_pareto.toml --pareto --out results/tune/pareto --force
run hovercraft-mc sensitivity studies/sensitivity.toml --out results/sensitivity --force
run hovercraft-mc sensitivity studies/sensitivity_fan_lag.toml --out results/sensitivity/fan_lag --force
run hovercraft-mc sensitivity studies/sensitivity_grouped.toml --out results/sensitivity/grouped --force
run hovercraft-mc sweep studies/sigma_delta.toml --out results/controllers/radius --force
run hovercraft-mc sweep studies/sigma_delta_fan_lag.toml --out results/controllers/fan_lag --force
run hovercraft-mc tune studies/sigma_delta_tune.toml --out results/controllers/tune --force
mkdir -p results/certify  # the certificate's interval primitives against mpmath.iv on 10^6 boxes (the test extra)
run python -m tests.analyses.certify_enclosure 1000000 2026 > results/certify/interval_enclosure.txt
run hovercraft-mc certify studies/certify.toml --out results/certify/run --force  # the gate: 0.05, then 0.025 and 0.01
for level in 0.05 0.025 0.01; do  # the independent re-checker (mpmath.iv) on 3000 random cells of each exported set
  run python -m tests.analyses.certify_recheck results/certify/run/certificates/cell0-level$level --cells 3000 --seed 0 > results/certify/recheck_$level.txt
done
run hovercraft-mc check-theorem6 --out results/theorem6 --worst-case results/worstcase --tail results/tail --force
mkdir -p results/reports
run hovercraft-mc report results/radius --out results/reports/radius.html --force
run hovercraft-mc report results/theorem6 --out results/reports/theorem6.html --force
run hovercraft-mc report results/tune/experiment --out results/reports/tune_experiment.html --force
for d in results/radius results/noise; do run hovercraft-mc verify "$d"; done
run hovercraft-mc bench --out results/bench --force  # one folder per machine: another machine, another --out
