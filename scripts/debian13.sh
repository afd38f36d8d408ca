#!/usr/bin/env bash
# Runs a clean clone of this repository's HEAD on Debian 13 (trixie: Embree 4, OpenMPI 5,
# libclang 19), in a Debian 13 root made with debootstrap from Debian's package archive, with
# this machine's Rust toolchain bind-mounted. Must run as root (debootstrap, chroot, mount).
#
#   scripts/debian13.sh                    # the README's two commands: make render, make test
#   scripts/debian13.sh -- CMD...          # any command in the clone (e.g. -- make render)
#   scripts/debian13.sh --shell            # an interactive shell in the clone
#
# The root is kept in $CLUSTRAY_DEBIAN13_ROOT (default /var/cache/clustray/debian13) and reused
# while it is complete (a marker file written last); a missing or half-made one is made again.
# The root holds only the base system, make, git and python3 (for scripts/embree_modes.sh): the
# project's packages are installed by the README's commands themselves (`make render` and
# `make test` run `make deps`), which is what this checks. Each run clones HEAD afresh into the
# root; ../shared (the scenes) is bind-mounted read-only beside the clone, as on a developer's
# machine. The build's target directory is kept
# in the root between runs (CLUSTRAY_DEBIAN13_FRESH=1 removes it first).
set -euo pipefail

repo="$(cd "$(dirname "$0")/.." && pwd)"
root="${CLUSTRAY_DEBIAN13_ROOT:-/var/cache/clustray/debian13}"
mirror="${CLUSTRAY_DEBIAN_MIRROR:-http://deb.debian.org/debian}"
marker="$root/.clustray-root-complete"
home="${HOME:-$(getent passwd "$(id -u)" | cut -d: -f6)}"
rustup_home="${RUSTUP_HOME:-$home/.rustup}"
cargo_home="${CARGO_HOME:-$home/.cargo}"

mode=readme
if [ "${1:-}" = "--shell" ]; then
  mode=shell
  shift
elif [ "${1:-}" = "--" ]; then
  mode=command
  shift
fi

if [ "$(id -u)" != 0 ]; then
  echo "scripts/debian13.sh: needs root (debootstrap, chroot, mount)" >&2
  exit 2
fi

say() { echo "debian13: $*"; }

make_root() {
  if ! command -v debootstrap >/dev/null; then
    say "installing debootstrap"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap
  fi
  local tmp="$root.tmp"
  rm -rf "$tmp"
  mkdir -p "$(dirname "$root")"
  say "making a Debian 13 root in $root (debootstrap trixie from $mirror)"
  debootstrap --variant=minbase --include=ca-certificates,make,git,python3 trixie "$tmp" "$mirror" \
    >"$tmp.log" 2>&1 || { tail -20 "$tmp.log" >&2; exit 1; }
  rm -f "$tmp.log"
  touch "$tmp/.clustray-root-complete"
  rm -rf "$root"
  mv "$tmp" "$root"
}

if [ ! -f "$marker" ]; then
  make_root
fi

mounts=()
cleanup() {
  local i
  for ((i = ${#mounts[@]} - 1; i >= 0; i--)); do
    umount -l "${mounts[$i]}" 2>/dev/null || true
  done
}
trap cleanup EXIT

bind() { # bind SRC DEST [ro]: a folder or a file
  if [ -d "$1" ]; then mkdir -p "$2"; else mkdir -p "$(dirname "$2")"; touch "$2"; fi
  mount --bind "$1" "$2"
  mounts+=("$2")
  if [ "${3:-}" = ro ]; then
    mount -o remount,bind,ro "$2"
  fi
}

mount -t proc proc "$root/proc"
mounts+=("$root/proc")
mount --rbind /dev "$root/dev"
mount --make-rslave "$root/dev"
mounts+=("$root/dev")
mount --rbind /sys "$root/sys"
mount --make-rslave "$root/sys"
mounts+=("$root/sys")
cp -L /etc/resolv.conf "$root/etc/resolv.conf" 2>/dev/null || true
bind "$rustup_home" "$root/opt/rustup" ro
# CARGO_HOME stays writable: the crates the build downloads are cached there for the next run.
bind "$cargo_home" "$root/opt/cargo"
# cargo-nextest, where this machine has it outside CARGO_HOME (the test command uses it).
if nextest=$(command -v cargo-nextest) && [ "${nextest#"$cargo_home"}" = "$nextest" ]; then
  bind "$nextest" "$root/usr/local/bin/cargo-nextest" ro
fi

work="$root/build"
mkdir -p "$work"
rm -rf "$work/clustray"
git clone -q --no-local "$repo" "$work/clustray"
if [ -d "$repo/../shared" ]; then
  bind "$(cd "$repo/../shared" && pwd)" "$work/shared" ro
fi
if [ "${CLUSTRAY_DEBIAN13_FRESH:-0}" = 1 ]; then
  rm -rf "$work/target"
fi

in_root() {
  chroot "$root" /usr/bin/env -i \
    HOME=/root TERM="${TERM:-dumb}" LANG=C.UTF-8 CI="${CI:-}" \
    ${CARGO_INCREMENTAL:+CARGO_INCREMENTAL=$CARGO_INCREMENTAL} \
    RUSTUP_HOME=/opt/rustup CARGO_HOME=/opt/cargo RUSTUP_AUTO_INSTALL=0 \
    CARGO_TARGET_DIR=/build/target \
    PATH=/opt/cargo/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    /bin/bash -c "cd /build/clustray && $1"
}

case "$mode" in
  shell) in_root "exec bash -i" ;;
  command) in_root "$(printf '%q ' "$@")" ;;
  readme)
    say "$(. "$root/etc/os-release" && echo "$PRETTY_NAME"), clone of $(git -C "$repo" rev-parse --short HEAD)"
    start=$(date +%s)
    in_root "make render && /build/target/release/clustray --version"
    say "make render passed ($(($(date +%s) - start)) s)"
    start=$(date +%s)
    in_root "make test"
    say "make test passed ($(($(date +%s) - start)) s)"
    ;;
esac
