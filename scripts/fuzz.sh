#!/usr/bin/env bash
# Runs clustray's cargo-fuzz targets (fuzz/fuzz_targets/) one after the other, each for
# SECONDS (default 600), single job, and copies every crash to tests/data/fuzz/<target>/ where
# tests/fuzz_regressions.rs replays it.
#
#   scripts/fuzz.sh [SECONDS] [TARGET...]      # default: all targets, 600 s each
#
# Needs cargo-fuzz (`cargo install cargo-fuzz`). cargo-fuzz passes nightly-only flags to rustc
# (`-Zsanitizer=address`, `-Cpasses=sancov-module`, ...). Only the stable toolchain is
# installed here and no nightly can be fetched, so RUSTC_BOOTSTRAP=1 lets the stable compiler
# accept them (it is the same compiler; the flag only unlocks unstable options). Set
# RUSTC_BOOTSTRAP=0 to use a real nightly (`cargo +nightly fuzz`) instead.
#
# Corpus: fuzz/corpus/<target>, seeded from tests/data/bad/* and scenes/* (ignored by git).
# Environment: FUZZ_JOBS (default 1), FUZZ_RSS_MB (default 2048), FUZZ_SANITIZER (default
# address; "none" builds faster and runs ~2x more executions).
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
seconds=${1:-600}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(scene_obj mtl_sidecar ray_order)
jobs=${FUZZ_JOBS:-1}
rss=${FUZZ_RSS_MB:-2048}
sanitizer=${FUZZ_SANITIZER:-address}

if ! cargo fuzz --version >/dev/null 2>&1; then
    echo "error: cargo-fuzz is not installed: cargo install cargo-fuzz" >&2
    exit 2
fi
if [ "${RUSTC_BOOTSTRAP:-}" != 0 ]; then
    export RUSTC_BOOTSTRAP=1
    toolchain=()
else
    unset RUSTC_BOOTSTRAP
    toolchain=(+nightly)
fi
# The fuzz project builds into fuzz/target; a CARGO_TARGET_DIR set for the main crate would
# mix instrumented and plain artefacts.
unset CARGO_TARGET_DIR

seed() {
    local target=$1 dir=fuzz/corpus/$1
    mkdir -p "$dir"
    case $target in
    scene_obj)
        for f in tests/data/bad/*.obj scenes/*.obj; do
            local base=${f%.obj} out
            out="$dir/seed-$(basename "$base")"
            {
                cat "$f"
                if ls "$base".mtl >/dev/null 2>&1; then printf '\0MTL\0'; cat "$base".mtl; fi
                if [ -f "$base".toml ]; then printf '\0TOML\0'; cat "$base".toml; fi
            } >"$out"
        done
        for f in tests/data/bad/*.mtl; do cp "$f" "$dir/seed-mtl-$(basename "$f")"; done
        ;;
    mtl_sidecar)
        for f in tests/data/bad/*.toml scenes/*.toml; do
            cp "$f" "$dir/seed-$(basename "$f")"
        done
        ;;
    ray_order) ;; # structured input (arbitrary); libFuzzer starts from nothing
    esac
}

# -jobs=1 would fork one child logging to fuzz-0.log; one job is the plain in-process run.
parallel=()
[ "$jobs" -le 1 ] || parallel=(-jobs="$jobs" -workers="$jobs")

# Build every target once, then run the binaries: `cargo fuzz run` would rebuild the
# instrumented clustray whenever any file of the repository (tests included) is newer.
cargo "${toolchain[@]}" fuzz build --release --sanitizer "$sanitizer" >&2
bindir=fuzz/target/$(rustc -vV | sed -n 's/^host: //p')/release

status=0
for t in "${targets[@]}"; do
    seed "$t"
    art=fuzz/artifacts/$t
    mkdir -p "$art"
    echo "== $t: ${seconds}s, $jobs job(s), sanitizer $sanitizer" >&2
    log=fuzz/artifacts/$t.log
    set +e
    ASAN_OPTIONS=${ASAN_OPTIONS:-detect_odr_violation=0} "$bindir/$t" \
        -max_total_time="$seconds" -max_len=65536 -timeout=10 -rss_limit_mb="$rss" \
        "${parallel[@]}" -print_final_stats=1 \
        -artifact_prefix="$art/" "fuzz/corpus/$t" >"$log" 2>&1
    rc=$?
    set -e
    grep -E '^stat::|DONE' "$log" >&2 || true
    found=0
    for c in "$art"/crash-* "$art"/timeout-* "$art"/oom-* "$art"/leak-*; do
        [ -e "$c" ] || continue
        mkdir -p "tests/data/fuzz/$t"
        cp "$c" "tests/data/fuzz/$t/"
        echo "$t: found $(basename "$c") -> tests/data/fuzz/$t/ (log: $log)" >&2
        found=1
    done
    if [ $rc -ne 0 ] || [ $found -ne 0 ]; then status=1; fi
done
exit $status
