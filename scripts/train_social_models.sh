#!/usr/bin/env bash
# Trains the shipped social-cue models (models/mutual-gaze.json, models/hand-selection.json)
# on simulated sessions: 24 "participants" (one session each, seeds 100-123), rotating over
# the three training scenarios and the nine objects, 100 frames each. Prints both
# cross-validation reports; hand selection also by the paper's protocol (train on 19, test
# on 5, 5 trials).
#
#   scripts/train_social_models.sh [WORKDIR]      (default: a temporary folder)
set -euo pipefail
cd "$(dirname "$0")/.."
work="${1:-$(mktemp -d)}"
cargo build --release -q -p socialteach
bin=target/release/socialteach
scenarios=(constrained from-afar with-distractors)
objects=(025_mug 011_banana 010_potted_meat_can 004_sugar_box 006_mustard_bottle 037_scissors 003_cracker_box 021_bleach_cleanser 035_power_drill)
sessions=()
for i in $(seq 0 23); do
  sc=${scenarios[$((i % 3))]}
  ob=${objects[$((i % 9))]}
  dir="$work/p$i"
  if [ ! -f "$dir/$ob/manifest.json" ]; then
    "$bin" sim --scenario "$sc" --objects "$ob" --frames 100 --seed $((100 + i)) --out "$dir" >/dev/null
  fi
  sessions+=("$dir/$ob")
done
mkdir -p models
"$bin" train-social mutual-gaze --sessions "${sessions[@]}" --out models/mutual-gaze.json --threads 2
"$bin" train-social hand-selection --sessions "${sessions[@]}" --out models/hand-selection.json --threads 2
