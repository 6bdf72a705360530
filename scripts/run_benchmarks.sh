#!/usr/bin/env bash
# The comparison of docs/results.md, sized for a 2-core machine: the first SCENES scenes of each
# task's 100-scene suite, every method, BUDGET seconds per trial; then a budget trend for three
# methods at a smaller budget. Resumable: rerun the same command after an interruption.
#   bash scripts/run_benchmarks.sh [SCENES=12] [BUDGET=30] [TREND_BUDGET=10]
set -euo pipefail
SCENES=${1:-12}
BUDGET=${2:-30}
TREND=${3:-10}
OUT=${OUT:-runs/bench}
METHODS=classifier+recovery,classifier,classifier+random-recovery,no-classifier,full-dynamics,collision-checking,ensemble-gating,mppi
for task in dragging dual; do
  rope-planning benchmark --task "$task" --suite "data/suites/$task" --max-scenes "$SCENES" --methods "$METHODS" \
    --budget "$BUDGET" --workers 2 --out "$OUT/${task}_b${BUDGET}"
done
for task in dragging dual; do
  rope-planning benchmark --task "$task" --suite "data/suites/$task" --max-scenes "$SCENES" \
    --methods classifier+recovery,classifier,no-classifier --budget "$TREND" --workers 2 --out "$OUT/${task}_b${TREND}"
done
for task in dragging dual; do
  rope-planning report "$OUT/${task}_b${BUDGET}" --json "$OUT/${task}_b${BUDGET}/report.json" \
    --plot "docs/images/success_${task}.png"
  rope-planning report "$OUT/${task}_b${TREND}" "$OUT/${task}_b${BUDGET}" --trend-plot "docs/images/budget_trend_${task}.png"
done
