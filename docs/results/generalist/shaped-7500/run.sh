#!/usr/bin/env bash
# The shaped recipe trained longer (docs/results/generalist/README.md, "The shaped recipe at 7,500
# episodes"): docs/results/generalist/shaped/run.sh's five seeds to 5,000 episodes, then each run
# resumed to 7,500 (`train --resume-if-any` with more episodes continues it: its PER beta schedule
# annealed over the first 5,000, at its end for the rest), with the same evaluations and choice;
# no model is copied to models/ unless MODEL names one. Run from the repository root.
#   docs/results/generalist/shaped-7500/run.sh     (OUT=runs/general-shaped-7500)
set -euo pipefail
export OUT=${OUT:-runs/general-shaped-7500} MODEL=${MODEL-}
EPISODES=5000 MODEL="" docs/results/generalist/shaped/run.sh
EPISODES=7500 exec docs/results/generalist/shaped/run.sh
