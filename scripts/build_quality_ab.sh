#!/bin/bash
# usage: scripts/build_quality_ab.sh SCENE REPS embree|bvh VARIANT...  (VARIANT: base = target/baseline/clustray,
# default, low, medium, high); prints load, build and tracing time of each run, alternated.
cd "$(dirname "$0")/.."
S=$1; R=$2; B=$3; shift 3
for rep in $(seq $R); do
  for v in "$@"; do
    if [ "$v" = base ]; then bin=target/baseline/clustray; q=""; else bin=target/release/clustray; q="--build-quality $v"; [ "$v" = default ] && q=""; fi
    out=$($bin render $S --spp 4 --max-depth 4 --backend $B $q --out /tmp/q_loader.png 2>/dev/null)
    first=$(echo "$out" | grep ^rendered); tot=$(echo "$out" | grep ^total)
    lb=$(echo "$first" | sed -E 's/.*scene load \+ build ([0-9.]+) s.*/\1/')
    rest=$(echo "$first" | sed -nE 's/.*; load ([0-9.]+) s, build ([0-9.]+) s \((.*) quality\)/load \1 build \2 \3/p')
    trace=$(echo "$tot" | sed -E 's/.*tracing ([0-9.]+) ms.*/\1/')
    echo "$B $v rep$rep load+build $lb $rest trace_ms $trace la $(cut -d' ' -f1 /proc/loadavg)"
  done
done
