#!/usr/bin/env bash
# Simulated cache misses per traced ray, random vs clustered order, on both backends.
#
# Hardware counters are not available on these machines, so this runs a fixed, single-threaded
# bench kernel under `valgrind --tool=cachegrind --cache-sim=yes` and subtracts a run that does
# everything but trace (loads the scene, builds the acceleration structures and the workload,
# orders the rays: `--only ORDER,none`), so what is left is the tracing alone. The numbers are
# deterministic for a given binary, scene and ray count.
#
# Cache model (explicit, not the host's): D1 32 KiB 8-way 64 B lines; LL 2 MiB 16-way 64 B lines
# (the per-core L2 of these machines; cachegrind's LL is its last simulated level).
#
# usage: scripts/cachegrind.sh [SCENE.obj] [RAYS]
#   default scene: target/scenes/bunny/bunny.obj (unzipped from ../shared/scenes/bunny.zip)
#   env: CLUSTRAY=path/to/clustray (default target/release/clustray), OUT=dir for the raw files
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${CLUSTRAY:-target/release/clustray}
SCENE=${1:-target/scenes/bunny/bunny.obj}
RAYS=${2:-200000}
OUT=${OUT:-target/cachegrind}
mkdir -p "$OUT"
command -v valgrind >/dev/null || { echo "valgrind not found (apt-get install valgrind)" >&2; exit 1; }
[ -x "$BIN" ] || { echo "$BIN not built (cargo build --release)" >&2; exit 1; }
if [ ! -f "$SCENE" ] && [ "$SCENE" = target/scenes/bunny/bunny.obj ]; then
  mkdir -p target/scenes/bunny && unzip -oq ../shared/scenes/bunny.zip -d target/scenes/bunny
fi
CACHE="--D1=32768,8,64 --LL=2097152,16,64 --I1=32768,8,64"
COMMON=(bench "$SCENE" --rays "$RAYS" --reps 1 --threads 1 --no-count -q --json)

# run LABEL BACKENDS ONLY -> prints "I D1 LL rays" for the run
run() {
  local label=$1 backends=$2 only=$3
  valgrind --tool=cachegrind --cache-sim=yes $CACHE --cachegrind-out-file="$OUT/$label.cg" \
    "$BIN" "${COMMON[@]}" "${SHAPE[@]}" --backend "$backends" --only "$only" >"$OUT/$label.json" 2>"$OUT/$label.log"
  local num='s/,//g'
  local i d1 ll rays
  i=$(grep -E "I *refs:" "$OUT/$label.log" | sed "$num" | awk '{print $4}')
  d1=$(grep -E "D1 *misses:" "$OUT/$label.log" | sed "$num" | awk '{print $4}')
  ll=$(grep -E "LLd *misses:" "$OUT/$label.log" | sed "$num" | awk '{print $4}')
  rays=$(grep -m1 '"rays"' "$OUT/$label.json" | tr -dc 0-9)
  echo "$i $d1 $ll $rays"
}

printf "scene %s, %s rays requested, single thread\n" "$SCENE" "$RAYS"
printf "%-8s %-8s %-10s %14s %14s %14s\n" backend mode order "instr/ray" "D1 miss/ray" "LLd miss/ray"
for backends in embree bvh; do
  all=embree; [ "$backends" = bvh ] && all=embree,bvh
  # One cluster shape for every run of a backend, its own default, given explicitly: both
  # backends' orderings are then the same one, so the baseline orders exactly what the traced
  # run orders (with the two defaults the BVH's run would order twice, the baseline once).
  if [ "$backends" = bvh ]; then
    SHAPE=(--cluster-angle 45 --cluster-cells 8 --max-cluster 4096)
  else
    SHAPE=(--cluster-angle 10 --cluster-cells 0 --max-cluster 1024)
  fi
  for order in random clustered; do
    read -r bi bd bl _ < <(run "base-$backends-$order" "$all" "$order,none")
    if [ "$backends" = embree ]; then modes="single"; else modes="single cluster"; fi
    for mode in $modes; do
      read -r ti td tl rays < <(run "$backends-$mode-$order" "$all" "$order,$backends,$mode")
      awk -v b="$backends" -v m="$mode" -v o="$order" -v ti="$ti" -v bi="$bi" -v td="$td" \
          -v bd="$bd" -v tl="$tl" -v bl="$bl" -v r="$rays" 'BEGIN {
        printf "%-8s %-8s %-10s %14.1f %14.2f %14.3f\n", b, m, o, (ti-bi)/r, (td-bd)/r, (tl-bl)/r }'
    done
  done
done
