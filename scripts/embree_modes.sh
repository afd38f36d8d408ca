#!/usr/bin/env bash
# Measures every --embree-mode the linked Embree has, per ray kind, as whole renders: trace
# milliseconds of depth 0 (camera rays: `auto`'s Primary kind), and of depths >= 1 in clustered
# order (Cluster kind) and in generation order (Unordered kind), read from --stats-json.
#
#   scripts/embree_modes.sh [SCENE.obj] [--reps N] [--out FILE.jsonl]
#     default scene: target/scenes/bunny/bunny.obj (unzipped from ../shared/scenes/bunny.zip),
#     512x512, 4 spp, --max-depth 3, all cores; 3 reps, runs interleaved (mode by mode, each
#     repetition in a rotated sequence); prints medians per mode and kind.
#
# It uses target/release/clustray (CLUSTRAY=path for another binary). Run it on Debian 13 with
# `scripts/debian13.sh -- scripts/embree_modes.sh` to measure Embree 4.
set -euo pipefail
cd "$(dirname "$0")/.."
SCENE=target/scenes/bunny/bunny.obj
REPS=3
OUT=
while [ $# -gt 0 ]; do
  case "$1" in
    --reps) REPS=$2; shift 2;;
    --out) OUT=$2; shift 2;;
    *) SCENE=$1; shift;;
  esac
done
if [ ! -f "$SCENE" ] && [ "$SCENE" = target/scenes/bunny/bunny.obj ]; then
  mkdir -p target/scenes/bunny && unzip -oq ../shared/scenes/bunny.zip -d target/scenes/bunny
fi
CLUSTRAY=${CLUSTRAY:-${CARGO_TARGET_DIR:-target}/release/clustray}
[ -x "$CLUSTRAY" ] || cargo build --release --bin clustray
VERSION=$("$CLUSTRAY" --version)
# The modes this Embree has: the --embree-mode error for a bad value lists them.
MODES=$( ("$CLUSTRAY" render "$SCENE" --embree-mode list 2>&1 || true) | grep -oP 'one of \K[^(]*' | tr -d ',')
MODES=$(echo $MODES | tr ' ' '\n' | grep -v '^auto$' | tr '\n' ' ')
OUT=${OUT:-$(mktemp /tmp/embree_modes.XXXXXX.jsonl)}
: > "$OUT"
echo "$VERSION; $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'); modes: $MODES" >&2
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
read -r -a M <<< "$MODES"
n=${#M[@]}
for ((rep = 0; rep < REPS; rep++)); do
  for ((i = 0; i < n; i++)); do
    mode=${M[$(((i + rep) % n))]}
    for order in clustered generation; do
      "$CLUSTRAY" render "$SCENE" --width 512 --height 512 --spp 4 --max-depth 3 --order "$order" \
        --embree-mode "$mode" --quiet --out "$TMP/x.png" --stats-json "$TMP/s.json" >/dev/null
      python3 - "$TMP/s.json" "$mode" "$order" "$rep" >> "$OUT" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
d = s["depths"]
print(json.dumps({"mode": sys.argv[2], "order": sys.argv[3], "rep": int(sys.argv[4]),
                  "embree": s.get("embree_version"), "depth0_ms": 1e3 * d[0]["tracing_s"],
                  "bounce_ms": 1e3 * sum(x["tracing_s"] for x in d[1:]),
                  "bounce_rays": sum(x["rays"] + x["shadow_rays"] for x in d[1:]),
                  "render_s": s["render_s"]}))
PY
    done
  done
done
python3 - "$OUT" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
modes = list(dict.fromkeys(r["mode"] for r in rows))
med = lambda xs: statistics.median(xs) if xs else float("nan")
print(f"Embree {rows[0]['embree']}: trace ms, medians of {max(r['rep'] for r in rows) + 1} runs")
print(f"{'mode':20} {'camera (d0)':>12} {'clustered d>=1':>15} {'generation d>=1':>16}")
for m in modes:
    cam = med([r["depth0_ms"] for r in rows if r["mode"] == m])
    cl = med([r["bounce_ms"] for r in rows if r["mode"] == m and r["order"] == "clustered"])
    ge = med([r["bounce_ms"] for r in rows if r["mode"] == m and r["order"] == "generation"])
    print(f"{m:20} {cam:12.1f} {cl:15.1f} {ge:16.1f}")
print(f"(rows in {sys.argv[1]})")
PY
