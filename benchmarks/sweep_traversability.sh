#!/usr/bin/env bash
# Sweep of the MTG traversability weight: 4 runs side by side (1 thread each), equal budgets,
# then the last validation coverage and non-traversable share of each.
#   bash benchmarks/sweep_traversability.sh [DATA] [STEPS]
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-data/default}
STEPS=${2:-1000}
MTGNAV=${MTGNAV:-.venv/bin/mtgnav}
mkdir -p runs/sweep
for w in 1 3 5 10; do
  OMP_NUM_THREADS=1 $MTGNAV train --variant mtg data="$DATA" out="runs/sweep/trav$w" \
    loss.traversability=$w max_steps="$STEPS" lr=1e-3 progress=false > "runs/sweep/trav$w.log" 2>&1 &
done
wait
.venv/bin/python benchmarks/plot_training.py runs/sweep/trav{1,3,5,10} --out runs/sweep/curves.png
