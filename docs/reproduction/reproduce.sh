#!/usr/bin/env bash
# Every run behind docs/reproduction.md, in order. Run from the project root with navkit
# installed; about 10 minutes on a 2-core machine. Results other than timing.json are
# identical on every run.
set -euo pipefail
R=docs/reproduction

# 1. Tuning, on seeds 1-30 only (the report uses seeds from 1000 up). Its chosen values
#    are the ones the conventional and enhanced presets ship with.
python docs/reproduction/tune_case_ii.py --trials 30 --jobs 2 --out out/tuning

# 2. Case I-1 and I-2: one deterministic episode per planner (no randomness in the motion).
for case in case_i1 case_i2; do
  navkit compare "$case" --planners conventional enhanced --trials 1 --out "$R/$case" --quiet
done

# 3. Case II: the paper's 20 paired trials, then 200.
navkit compare case_ii --planners conventional enhanced --trials 20 --jobs 1 --out "$R/case_ii_20" --quiet
navkit compare case_ii --planners conventional enhanced --trials 200 --jobs 2 --out "$R/case_ii_200" --quiet

# 4. Case II, 200 trials with the presets as they were before tuning (every weight 0.5).
navkit compare case_ii --planners "$R/conventional_untuned.toml" "$R/enhanced_untuned.toml" --trials 200 --jobs 2 \
  --out "$R/case_ii_200_untuned" --quiet
