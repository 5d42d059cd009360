#!/usr/bin/env bash
# The committed taught recipe with the open floor taught too (docs/results/taught/README.md,
# section 6): tools/train-taught.sh with `open` after the target worlds, the same seeds, the same
# selection episodes and choice, the table's episodes with `open` added, no model copied to
# models/. Seed 1 is the development run open1 (the same command). Run from the repository root.
#   docs/results/taught/open/run.sh     (OUT=runs/taught-open)
set -euo pipefail
OUT=${OUT:-runs/taught-open} MODEL="" EXTRA_WORLDS=open exec tools/train-taught.sh
