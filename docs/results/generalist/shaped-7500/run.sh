#!/usr/bin/env bash
# The shaped recipe trained longer (docs/results/generalist/README.md, "The shaped recipe at 7,500
# episodes"): docs/results/generalist/shaped/run.sh's five seeds in two stages (tools/train-general.sh's
# EPISODES): to 5,000 episodes, then each run resumed to 7,500 (its PER beta schedule annealed
# over the first 5,000, at its end for the rest), with the same evaluations and choice; no model is
# copied to models/ unless MODEL names one. Run from the repository root.
#   docs/results/generalist/shaped-7500/run.sh     (OUT=runs/general-shaped-7500)
set -euo pipefail
OUT=${OUT:-runs/general-shaped-7500} EPISODES="5000 7500" exec docs/results/generalist/shaped/run.sh
