#!/usr/bin/env bash
# Set up (first run only) and run the main job: solve the bundled Winchcombe fireball with
# each method in METHODS and write the text reports, JSON solutions and plots into OUT.
#   bash tools/quickstart.sh [OUT]            (default OUT: winchcombe_out/ in the repository)
# Camera UK000X's clock is ~3.6 s off, hence --max-toffset 5 (the default bound is 1 s).
source "$(dirname "$0")/env.sh"
OUT="${1:-winchcombe_out}"
METHODS="los,mc"          # comma-separated solver methods (bayesmeteor solve --help)
bayesmeteor info example:winchcombe
bayesmeteor solve example:winchcombe --method "$METHODS" --max-toffset 5 --seed 1 --out "$OUT"
echo "Reports, solutions and plots in $OUT/ (e.g. $OUT/los_report.txt, $OUT/plots/)"
