#!/usr/bin/env bash
# Rebuild the shipped weights: the default dataset, the four variants with one training budget
# (6,000 steps of batch 32, the same for every variant, cosine learning rate 1e-3 -> 1e-5, the
# same sensor augmentation), then copy each run's best checkpoint (by validation coverage)
# into src/mtgnav/assets/checkpoints/<variant>.
#
# The shipped weights were made by exactly this script on the 2-core development machine, the
# four runs side by side with one thread each (docs/evaluation.md, "Training budget", gives the minutes).
set -euo pipefail
cd "$(dirname "$0")/.."
MTGNAV=${MTGNAV:-.venv/bin/mtgnav}
STEPS=${STEPS:-6000}
$MTGNAV data synth --out data/default --seed 0
mkdir -p runs/final
for v in mtg mtg1 dlow cvae; do
  OMP_NUM_THREADS=1 $MTGNAV train --variant "$v" data=data/default out="runs/final/$v" \
    max_steps="$STEPS" checkpoint_every=500 progress=false > "runs/final/$v.log" 2>&1 &
done
wait
for v in mtg mtg1 dlow cvae; do
  dst=src/mtgnav/assets/checkpoints/$v
  rm -rf "$dst" && mkdir -p "$dst"
  cp "runs/final/$v/checkpoints/best/"{model.safetensors,checkpoint.json,config.yaml} "$dst/"
done
