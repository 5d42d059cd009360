#!/bin/bash
# matrix.sh SETTING... : native a vs b, native vs each qemu model, qemu models pairwise
cd /tmp/xcpu
for s in "$@"; do
  printf '%-14s nat-a/b: %-28s' "$s" "$(./cmp.py r/$s-nativea r/$s-nativeb)"
  for c in Haswell Nehalem EPYC-Rome; do [ -d r/$s-$c ] && printf ' | nat/%s: %s' "$c" "$(./cmp.py r/$s-nativea r/$s-$c)"; done
  [ -d r/$s-Haswell ] && [ -d r/$s-Nehalem ] && printf ' | Has/Neh: %s' "$(./cmp.py r/$s-Haswell r/$s-Nehalem)"
  echo
done
