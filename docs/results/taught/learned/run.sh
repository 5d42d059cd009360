#!/usr/bin/env bash
# The taught recipe with a learned teacher (docs/results/taught/README.md, section 8):
# tools/train-taught.sh under one period of command latency on the state with the last commands,
# the open floor taught too and the worlds with random walkers (crowd, general, drawn) taught
# twice, where the PER-D2MQN generalist labels the states of crowd, drawn, general and complex
# in the oracle's place (`imitate --learned-teacher`); the same seeds, selection episodes and
# choice; the chosen seed goes to models/turtlenav-taught.* (MODEL, empty: none). Seed 1 is the
# development run lt5 (the same command).
# TEACHER: the learned teacher's model (default the PER-D2MQN generalist the development runs
# used). Run from the repository root.
#   docs/results/taught/learned/run.sh     (OUT=runs/taught-learned)
set -euo pipefail
teacher=${TEACHER:-models/turtlenav-general.postcard}
teaching=(--rescue --drive "{command_latency=1}" --state motion-commands
  --learned-teacher "$teacher" --learned-teacher-worlds crowd,drawn,general,complex)
# TEACHING is read as one line of words.
OUT=${OUT:-runs/taught-learned} MODEL=${MODEL-turtlenav-taught} EXTRA_WORLDS="open crowd general drawn" \
  TEACHING="${teaching[*]}" exec tools/train-taught.sh
