#!/usr/bin/env bash
# Rebuild the shipped weights: the default dataset, the four variants with one training budget
# (STEPS steps of batch 32, 3,000 by default, the same for every variant, cosine learning rate
# 1e-3 -> 1e-5, the same sensor augmentation, the same traversability head and its loss weight
# HEAD_WEIGHT), then copy each run's best checkpoint (by validation coverage) into
# src/mtgnav/assets/checkpoints/<variant>. The step each best checkpoint comes from is in its
# checkpoint.json ("step"); docs/evaluation.md lists them with the validation curves.
#
# The shipped weights were made by this script on the 2-core development machine, the four runs
# side by side with one thread each (about 3.2 GB of memory each; docs/evaluation.md, "Training
# budget", gives the minutes).
# DATA=... trains on an existing dataset folder instead of building data/default.
set -euo pipefail
cd "$(dirname "$0")/.."
MTGNAV=${MTGNAV:-.venv/bin/mtgnav}
STEPS=${STEPS:-3000}
HEAD_WEIGHT=${HEAD_WEIGHT:-1}
DATA=${DATA:-}
if [ -z "$DATA" ]; then
  DATA=data/default
  $MTGNAV data synth --out "$DATA" --seed 0
fi
mkdir -p runs/final
train() {
  OMP_NUM_THREADS=1 nice -n 5 $MTGNAV train --variant "$1" data="$DATA" out="runs/final/$1" \
    max_steps="$STEPS" loss.head="$HEAD_WEIGHT" checkpoint_every=500 progress=false \
    > "runs/final/$1.log" 2>&1
}
for v in mtg mtg1 dlow cvae; do train "$v" & done
wait
for v in mtg mtg1 dlow cvae; do
  dst=src/mtgnav/assets/checkpoints/$v
  rm -rf "$dst" && mkdir -p "$dst"
  cp "runs/final/$v/checkpoints/best/"{model.safetensors,checkpoint.json,config.yaml} "$dst/"
done
