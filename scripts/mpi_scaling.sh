#!/usr/bin/env bash
# Times `mpirun -np N clustray render` against one process on this machine (BENCHMARKS.md,
# "Across ranks (MPI)"): each configuration in a fresh job, configurations alternated, medians
# of wall seconds (whole command: start-up, every rank's scene load and build, render, gather,
# writing) and of the render's own seconds (the summary's; under mpirun the shared render from
# the first unit to the last pixel sum at rank 0), plus the spread of the ranks' busy seconds.
#
#   scripts/mpi_scaling.sh [--reps N] [--configs "LABEL:NP:THREADS:FLAGS;..."] SCENE [render flags]
#
# NP 0 = one process without mpirun. FLAGS are extra render flags, words joined by commas
# (e.g. `--schedule,static`). Needs a build with `--features mpi` ($CLUSTRAY, default
# target/release/clustray). Ranks are not bound to cores (`--bind-to none`), as one process's
# threads are not.
set -euo pipefail
cd "$(dirname "$0")/.."
B=${CLUSTRAY:-target/release/clustray}
reps=3
configs="one-2t:0:2:;np1-2t:1:2:;np2-1t-static:2:1:--schedule,static;np2-1t-dynamic:2:1:--schedule,dynamic;np2-2t-dynamic:2:2:--schedule,dynamic;np3-1t-static:3:1:--schedule,static;np3-1t-dynamic:3:1:--schedule,dynamic"
while [ $# -gt 0 ]; do
  case "$1" in
    --reps) reps=$2; shift 2;;
    --configs) configs=$2; shift 2;;
    *) break;;
  esac
done
[ $# -ge 1 ] || { echo "usage: $0 [--reps N] [--configs C] SCENE [render flags]" >&2; exit 2; }
scene=$1; shift
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
IFS=';' read -r -a list <<< "$configs"
declare -A wall render spread
for ((rep = 0; rep < reps; rep++)); do
  for c in "${list[@]}"; do
    IFS=':' read -r label np threads flags <<< "$c"
    extra=(${flags//,/ })
    cmd=("$B" render "$scene" "$@" --threads "$threads" --out "$out/$label.png" "${extra[@]}")
    if [ "$np" != 0 ]; then
      cmd=(mpirun --allow-run-as-root --oversubscribe --bind-to none -np "$np" "${cmd[@]}")
    fi
    t0=$(date +%s.%N)
    log=$("${cmd[@]}" 2>&1)
    t1=$(date +%s.%N)
    r=$(sed -n 's/^rendered .*: \([0-9.]*\) s, .*/\1/p' <<< "$log")
    # Busy seconds per rank (column 5 of the rank table): max/min.
    s=$(awk '/^rank  units/{t=1;next} t&&NF==6{print $5}' <<< "$log" | sort -g |
        awk 'NR==1{lo=$1} {hi=$1} END{if (NR) printf "%.2f-%.2f", lo, hi; else print "-"}')
    wall[$label]+="$(echo "$t1 - $t0" | bc) "
    render[$label]+="$r "
    spread[$label]=$s
    echo "rep $rep $label: wall $(echo "$t1 - $t0" | bc) s, render $r s, busy $s" >&2
  done
done
med() { tr ' ' '\n' <<< "$1" | grep -v '^$' | sort -g | awk '{a[NR]=$1} END{print a[int((NR+1)/2)]}'; }
printf '%-16s %8s %9s  %s\n' config "wall s" "render s" "busy s per rank (last rep, min-max)"
for c in "${list[@]}"; do
  label=${c%%:*}
  printf '%-16s %8.2f %9.2f  %s\n' "$label" "$(med "${wall[$label]}")" "$(med "${render[$label]}")" \
    "${spread[$label]}"
done
