#!/usr/bin/env bash
# mix11's recipe at seeds 1-5 (docs/results/taught/README.md, section 4): tools/train-taught.sh with
# the berth among walkers (`--teacher-berth 0.25 --berth-around everything-near-movers`) instead of
# `--rescue`, the same seeds, evaluations and seed figures, no model copied to models/. Seed 1 is
# the development run mix11 (the same command). Run from the repository root.
#   docs/results/taught/near/run.sh     (OUT=runs/taught-near)
set -euo pipefail
OUT=${OUT:-runs/taught-near} MODEL="" \
  TEACHING="--teacher-berth 0.25 --berth-around everything-near-movers" exec tools/train-taught.sh
