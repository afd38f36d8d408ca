#!/bin/bash
# A/B of the BVH's instruction sets against the host-CPU build of main, alternated.
# Needs target/ab/clustray-main (a host-CPU build of main) and target/ab/clustray-dispatch (this
# branch), and target/scenes/gen3m (gen-scene --triangles 3000000 --seed 1 --mesh bunny.obj).
# Run under /work/notes/measure.sh on the shared machine.
cd "$(dirname "$0")/.."
S=target/scenes/gen3m/gen3m.obj
O=bench/results/isa
cat /proc/loadavg > $O/load.txt
for rep in 1 2 3; do
  cnt=""; [ $rep -gt 1 ] && cnt="--no-count"
  for v in main avx512 avx2 baseline; do
    if [ $v = main ]; then B=target/ab/clustray-main; E=""; else B=target/ab/clustray-dispatch; E="CLUSTRAY_ISA=$v"; fi
    t0=$(date +%s.%N)
    env $E $B bench $S --rays 1000000 --reps 1 --threads 1,2 --quiet $cnt --out $O/gen3m-$v-$rep.json > $O/gen3m-$v-$rep.txt 2>&1
    echo "bench $v rep $rep rc=$? $(echo "$(date +%s.%N) - $t0" | bc) s" | tee -a $O/log.txt
  done
done
for rep in 1 2 3; do
  for v in main dispatch; do
    B=target/ab/clustray-$v
    env $B bench $S --render --backend embree,bvh --orders generation,clustered --width 640 --height 480 --spp 2 --reps 1 --threads 2 --quiet --out $O/render-$v-$rep.json > $O/render-$v-$rep.txt 2>&1
    echo "render $v rep $rep rc=$? " | tee -a $O/log.txt
  done
done
cat /proc/loadavg >> $O/load.txt
