#!/usr/bin/env bash
# The generalist's recipe with potential-based progress shaping (docs/results/generalist/README.md,
# "Progress shaping"): tools/train-general.sh with `--progress-potential 50` (docs/SPEC.md section
# 14), the same seeds, evaluations and choice; no model is copied to models/ unless MODEL names
# one (MODEL=turtlenav-shaped: models/turtlenav-shaped.*). Run from the repository root.
#   docs/results/generalist/shaped/run.sh     (OUT=runs/general-shaped SEEDS="1 2 3 4 5")
set -euo pipefail
OUT=${OUT:-runs/general-shaped} MODEL=${MODEL-} TRAINING="--progress-potential 50" \
  SEEDS=${SEEDS:-1 2 3 4 5} exec tools/train-general.sh
