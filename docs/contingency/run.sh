#!/usr/bin/env bash
# Every run behind docs/contingency.md, in order. Run from the project root with navkit
# installed (every extra: the crowds need navkit[crowd]); about two hours on a 2-core
# machine; NAVKIT_SKIP_TUNING=1 skips step 1 (about 70 minutes: 45 for the sweep, 25 for the
# comparisons on tuning seeds). Results other than the timing files are identical on every
# run.
#
# Seeds. Tuning and every choice: seeds below 1000 only (Case II 300-699, the crowds 0-59).
# Report: the new report seeds 2000-2299, run once, after every choice was made: all 300
# on Case II and its other readings, the first 100 (2000-2099) on the reactive crowds.
set -euo pipefail
C=docs/contingency
PRESETS="conventional enhanced enhanced_safe conventional_mppi enhanced_mppi"
ORACLES="$C/enhanced_oracle.toml $C/enhanced_safe_oracle.toml $C/enhanced_contingency_oracle.toml"

# 1. Tuning, on tuning seeds only: the grid of heading weight x guarded time (400 Case II
#    trials per point) and the presets on the same seeds (the frontier's left panel).
if [ "${NAVKIT_SKIP_TUNING:-0}" != 1 ]; then
  navkit sweep "$C/tune_case_ii.toml" --out out/contingency/tune_case_ii --jobs 2 --quiet --overwrite
  mkdir -p "$C/tune_case_ii"  # the sweep's report is kept; its episodes stay in out/
  cp out/contingency/tune_case_ii/summary.json out/contingency/tune_case_ii/summary.md \
    out/contingency/tune_case_ii/sweep.json "$C/tune_case_ii/"
  navkit compare case_ii --planners $PRESETS enhanced_contingency --trials 400 --seed 300 --jobs 2 \
    --out "$C/case_ii_tuning" --quiet --overwrite
  # Whether the same additions help MPPI: enhanced_mppi with them, untuned (the composition
  # of the enhanced_mppi_contingency preset, which shipped after this comparison).
  navkit compare case_ii --planners conventional enhanced_mppi "$C/enhanced_mppi_contingency.toml" --trials 400 \
    --seed 300 --jobs 2 --out "$C/case_ii_mppi_tuning" --quiet --overwrite
  # The strict end of the frontier: reachable discs over the whole horizon, resting allowed.
  navkit compare case_ii --planners conventional enhanced_contingency "$C/enhanced_contingency_strict.toml" \
    --trials 100 --seed 300 --jobs 2 --out "$C/case_ii_strict_tuning" --quiet --overwrite
fi

# 2. Case II on the report seeds: every preset, the new one, and three with the oracle.
navkit compare case_ii --planners $PRESETS enhanced_contingency $ORACLES --trials 300 --seed 2000 --jobs 2 \
  --out "$C/case_ii" --quiet --overwrite

# 2a. The _map presets, for completeness (Case II has no map: their episodes are their bases').
navkit compare case_ii --planners conventional conventional_map enhanced_map --trials 300 --seed 2000 --jobs 2 \
  --out "$C/case_ii_map" --quiet --overwrite

# 2b. enhanced_mppi_contingency (shipped after the MPPI comparison on tuning seeds), report seeds.
navkit compare case_ii --planners conventional enhanced_mppi_contingency --trials 300 --seed 2000 --jobs 2 \
  --out "$C/case_ii_mppi" --quiet --overwrite

# 3. The other readings of Case II (all 300 report seeds) and the reactive crowds (the first
#    100, 2000-2099: a crowd episode costs several Case II ones).
for s in case_ii_paper_scale case_ii_bounded_turn; do
  navkit compare "$s" --planners conventional enhanced enhanced_safe enhanced_contingency --trials 300 --seed 2000 \
    --jobs 2 --out "$C/$s" --quiet --overwrite
done
for s in crowd_sfm_12 crowd_sfm_24; do
  navkit compare "$s" --planners conventional enhanced enhanced_safe enhanced_contingency --trials 100 --seed 2000 \
    --jobs 2 --out "$C/$s" --quiet --overwrite
done

# 4. The scripted crowds: seedless motion, so one trial is every trial.
for s in head_on circle_crossing square_crossing overtaking; do
  navkit compare "$s" --planners conventional enhanced enhanced_safe enhanced_contingency --trials 1 --seed 2000 \
    --out "$C/$s" --quiet --overwrite
done

# 5. Tables and the frontier figure.
python "$C/tables.py"

# 6. The per-tick cost of the contingency constraint, K = 242, N = 12 and 100.
navkit benchmark --presets enhanced enhanced_contingency "$C/enhanced_contingency_guard_all.toml" --obstacles 12 100 \
  --json "$C/benchmark.json" --quiet
