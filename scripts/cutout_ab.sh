#!/bin/bash
# usage: scripts/cutout_ab.sh DIR REPS   (DIR from scripts/gen_cutout_scene.py)
# Renders DIR/cards.obj (alpha-tested leaf cards) and DIR/cards-opaque.obj (the same geometry,
# no map_d) with each backend, alternated; prints rays, tracing time and Mrays/s of tracing.
cd "$(dirname "$0")/.."
D=$1; R=${2:-3}
for rep in $(seq $R); do
  for b in embree bvh; do
    for s in cards cards-opaque; do
      out=$(target/release/clustray render $D/$s.obj --spp 4 --max-depth 4 --backend $b \
            --out /tmp/cutout_ab_$s.png 2>/dev/null)
      rays=$(echo "$out" | grep ^rendered | sed -E 's/.* s, ([0-9]+) rays,.*/\1/')
      trace=$(echo "$out" | grep ^total | sed -E 's/.*tracing ([0-9.]+) ms.*/\1/')
      echo "$b $s rep$rep rays $rays trace_ms $trace trace_mrays_s $(echo "scale=2; $rays / $trace / 1000" | bc)"
    done
  done
done
