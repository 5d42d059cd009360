#!/bin/bash
# Native cost: 3 interleaved repetitions of each setting; train 30 and 150 episodes, and bench.
cd /tmp/xcpu; . ./settings.sh
export LD_LIBRARY_PATH=$HOME/.cache/turtlenav/torch-2.15.0/torch/lib
echo "rep,setting,episodes,process_wall_s,train_wall_s" > timing.csv
echo "rep,setting,bench_line" > bench.csv
for rep in 1 2 3; do
  for s in s1_none s5_avx2cnr s7_avx2cnr_atenavx2 s6_avx2cnr_glibc s4_both; do
    for ep in 30 150; do
      out=r/time-$s-$ep-$rep; rm -rf $out
      t0=$(date +%s.%N)
      env ${S[$s]} ./trainer-host train --scenario static --algo per-d2mqn --episodes $ep --seed 1 --out $out -q >/dev/null
      t1=$(date +%s.%N)
      echo "$rep,$s,$ep,$(echo "$t1 - $t0" | bc),$(tail -1 $out/metrics.csv | awk -F, '{print $NF}')" >> timing.csv
    done
    b=$(env ${S[$s]} ./trainer-host bench --algo per-d2mqn 2>&1 | tail -1)
    echo "$rep,$s,\"$b\"" >> bench.csv
  done
done
echo done
