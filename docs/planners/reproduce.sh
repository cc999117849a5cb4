#!/usr/bin/env bash
# Every run behind docs/planners.md, in order. Run from the project root with navkit
# installed; about 40 minutes on a 2-core machine (NAVKIT_SKIP_TUNING=1 skips step 1).
# Results other than timing.json and the benchmark are identical on every run. Tuning
# uses seeds 1-20 only; the report runs use the report seeds of docs/reproduction.md:
# 1000-1199 (Case II) and 1000-1019 (crowd scenarios).
set -euo pipefail
P=docs/planners
PLANNERS="conventional enhanced conventional_mppi enhanced_mppi"

# 1. Tuning of the two MPPI presets on Case II seeds 1-20 (docs/planners/tune_mppi.py).
if [ "${NAVKIT_SKIP_TUNING:-0}" != 1 ]; then
  python "$P/tune_mppi.py" --trials 20 --jobs 2 --out out/tuning_mppi
fi

# 2. Case II, 200 paired trials on the report seeds.
navkit compare case_ii --planners $PLANNERS --trials 200 --seed 1000 --jobs 2 --out "$P/case_ii_200" --quiet

# 3. Crowd scenarios, 20 paired trials each on the report seeds.
for s in head_on circle_crossing square_crossing overtaking; do
  navkit compare "$s" --planners $PLANNERS --trials 20 --seed 1000 --jobs 2 --out "$P/crowd/$s" --quiet
done

# 4. The tables.
python "$P/table.py" "$P/case_ii_200/results.json" "$P"/crowd/*/results.json

# 5. Tick times: the DWA presets as shipped and at 2.8 s with 1000 and 2000 candidates,
#    the MPPI presets at 2.8 s with K = 1000 and 2000 samples; 12 obstacles (Case II).
navkit benchmark --presets conventional enhanced "$P/enhanced_2p8s.toml" "$P/enhanced_grid1000_2p8s.toml" \
  "$P/enhanced_grid2000_2p8s.toml" conventional_mppi enhanced_mppi "$P/conventional_mppi_k1000_2p8s.toml" \
  "$P/conventional_mppi_k2000_2p8s.toml" "$P/enhanced_mppi_k1000_2p8s.toml" "$P/enhanced_mppi_k2000_2p8s.toml" \
  --obstacles 12 --ticks 300
