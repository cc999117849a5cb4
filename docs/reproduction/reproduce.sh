#!/usr/bin/env bash
# Every run behind docs/reproduction.md, in order. Run from the project root with navkit
# installed; about an hour on a 2-core machine (NAVKIT_SKIP_TUNING=1 skips step 1). Results other than timing.json are
# identical on every run. Tuning uses seeds below 1000 only; every report run uses the
# report seeds 1000-1199 (Case II) or 1000-1019 (crowd scenarios).
set -euo pipefail
R=docs/reproduction

# 1. Tuning, on seeds below 1000 only: the conventional and enhanced presets on seeds
#    1-30, enhanced_safe on seeds 1-100 in two rounds (about 25 minutes in all).
if [ "${NAVKIT_SKIP_TUNING:-0}" != 1 ]; then
  python docs/reproduction/tune_case_ii.py --jobs 2 --out out/tuning
  python docs/reproduction/tune_enhanced_safe.py --round 1 --trials 100 --jobs 2 --out out/tuning_safe
  python docs/reproduction/tune_enhanced_safe.py --round 2 --trials 100 --jobs 2 --out out/tuning_safe
fi

# 2. Case I-1 and I-2: one deterministic episode per planner.
for case in case_i1 case_i2; do
  navkit compare "$case" --planners conventional enhanced enhanced_safe --trials 1 --out "$R/$case" --quiet
done

# 3. Case II, before the escape fallback: the presets as they were, braking when nothing
#    is admissible (the collision classification "before").
navkit compare case_ii --planners "$R/conventional_brake.toml" "$R/enhanced_brake.toml" --trials 200 --seed 1000 --jobs 2 \
  --out "$R/case_ii_200_before" --quiet

# 4. Case II now: the paper's 20 trials, then 200.
navkit compare case_ii --planners conventional enhanced enhanced_safe --trials 20 --seed 1000 --jobs 2 --out "$R/case_ii_20" --quiet
navkit compare case_ii --planners conventional enhanced enhanced_safe --trials 200 --seed 1000 --jobs 2 --out "$R/case_ii_200" --quiet

# 5. Crowd scenarios, 20 trials each.
for s in head_on circle_crossing square_crossing overtaking; do
  navkit compare "$s" --planners conventional enhanced enhanced_safe --trials 20 --seed 1000 --jobs 2 --out "$R/crowd/$s" --quiet
done

# 6. Case II as the paper may have meant it: bounded turns, the whole-box window, the
#    paper's time scale.
navkit compare case_ii_bounded_turn --planners conventional enhanced enhanced_safe --trials 200 --seed 1000 --jobs 2 \
  --out "$R/case_ii_bounded_turn_200" --quiet
navkit compare case_ii --planners "$R/conventional_full_box.toml" "$R/enhanced_full_box.toml" "$R/enhanced_safe_full_box.toml" \
  --trials 200 --seed 1000 --jobs 2 --out "$R/case_ii_full_box_200" --quiet
navkit compare case_ii_paper_scale --planners conventional enhanced enhanced_safe --trials 200 --seed 1000 --jobs 2 \
  --out "$R/case_ii_paper_scale_200" --quiet

# 7. The collision classification of every Case II run.
python "$R/classify.py" "$R"/case_ii_200_before/results.json "$R"/case_ii_200/results.json \
  "$R"/case_ii_bounded_turn_200/results.json "$R"/case_ii_full_box_200/results.json "$R"/case_ii_paper_scale_200/results.json

# 8. Standing still in a denser crowd (24 obstacles), before and after, 20 trials.
navkit compare "$R/case_ii_24.toml" --planners "$R/enhanced_brake.toml" enhanced enhanced_safe --trials 20 --seed 1000 --jobs 2 \
  --out "$R/case_ii_24_20" --quiet
