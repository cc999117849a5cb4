#!/usr/bin/env bash
# The runs whose result files a change of layout must leave byte-identical: the README's
# main job (Case II, 20 paired trials of three planners), one sweep (the enhanced preset's
# tuning grid, docs/reproduction.md, tuning seeds 1-30) and Case I-1 (seedless).
# usage: docs/architecture/run_outputs.sh CHECKOUT OUT
#   CHECKOUT: a checkout with navkit installed in CHECKOUT/.venv; OUT: a folder to fill.
# Compare two such folders with docs/architecture/same_outputs.py.
set -euo pipefail
tree=$(cd "$1" && pwd); mkdir -p "$2"; out=$(cd "$2" && pwd)
cd "$tree"
rm -rf "$out/compare" "$out/sweep" "$out/case_i1"
.venv/bin/navkit compare case_ii --planners conventional enhanced enhanced_safe --trials 20 --out "$out/compare" --quiet
.venv/bin/navkit sweep docs/reproduction/tune_case_ii_enhanced.toml --out "$out/sweep" --jobs 2 --quiet
.venv/bin/navkit compare case_i1 --planners conventional enhanced enhanced_safe --trials 1 --out "$out/case_i1" --quiet
