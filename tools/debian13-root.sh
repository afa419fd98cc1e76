#!/usr/bin/env bash
# A Debian 13 (trixie) root with Monado, for the tests that need a real OpenXR runtime.
#
#   tools/debian13-root.sh ensure        make the root once (debootstrap from Debian's archive:
#                                        root needed, ~3 min, ~1 GB); a later run only checks it
#   tools/debian13-root.sh path          print where the root is
#   tools/debian13-root.sh versions      print the versions of the packages the tests pin
#   tools/debian13-root.sh run CMD ARG…  run CMD inside the root, in a mount namespace of its own
#                                        with /proc, /sys, /dev (and /dev/pts, /dev/shm), /tmp and
#                                        this repository bind-mounted at the same paths (and
#                                        the folders in TANDEM_DEBIAN13_BIND, colon-separated:
#                                        e.g. a CARGO_TARGET_DIR outside the clone); the
#                                        environment passes through; CMD replaces this script
#                                        (exec), so its pid is the caller's child and signals
#                                        reach it directly
#
# Why: Debian 12 (the build machine) has no Monado package; Debian 13 has monado-service 25.
# Our binaries, built on Debian 12, run unchanged inside the Debian 13 root (its glibc is
# newer). The root lives outside the clone, in the user's cache folder
# (${XDG_CACHE_HOME:-~/.cache}/tandem/trixie-root, or TANDEM_DEBIAN13_ROOT), so repeated CI runs
# on one machine reuse it. tools/setup.sh calls `ensure`. Idempotent: the root is built in a
# `.partial` folder and renamed when complete; a stamp file lists its packages, and packages
# added to the list below are installed into an existing root with apt-get.
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
root="${TANDEM_DEBIAN13_ROOT:-${XDG_CACHE_HOME:-$HOME/.cache}/tandem/trixie-root}"
mirror="${TANDEM_DEBIAN_MIRROR:-http://deb.debian.org/debian}"
suite=trixie
# monado-service 25 (the runtime), its OpenXR client library, the loader, lavapipe (Monado's
# null compositor renders on it), the Khronos core validation layer and hello_xr
# (libopenxr-utils); procps for the tests' diagnostics
packages=(monado-service libopenxr-loader1 libopenxr1-monado mesa-vulkan-drivers libvulkan1
    openxr-layer-corevalidation libopenxr-utils procps)
# the major version every test relies on (the remote driver's wire struct, headless behaviour)
monado_major=25
stamp="$root/.tandem-root"

say() { printf '\033[1m[debian13-root]\033[0m %s\n' "$*" >&2; }
die() { say "error: $*"; exit 1; }

need_root() {
    [ "$(id -u)" -eq 0 ] || die "$1 needs root (debootstrap, chroot and mounts): run it as root or with sudo"
}

versions() {
    chroot "$root" dpkg-query -W -f '${Package} ${Version}\n' "${packages[@]}"
}

check_versions() {
    local v
    v="$(chroot "$root" dpkg-query -W -f '${Version}' monado-service)" || die "monado-service is not installed in $root"
    case "$v" in
        "$monado_major".*) ;;
        *) die "monado-service $v in $root; the tests are written against Monado $monado_major (remove $root to rebuild it)" ;;
    esac
}

ensure() {
    if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "${packages[*]}" ]; then
        check_versions
        return 0
    fi
    need_root "making the Debian 13 root"
    if [ -f "$stamp" ]; then
        say "installing packages added since the root was made into $root"
        chroot "$root" env DEBIAN_FRONTEND=noninteractive apt-get update -qq
        chroot "$root" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${packages[@]}" >/dev/null
    else
        command -v debootstrap >/dev/null || {
            say "installing debootstrap"
            DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap >/dev/null
        }
        local partial="$root.partial"
        rm -rf "$partial"
        mkdir -p "$(dirname "$root")"
        say "making a Debian 13 root with Monado in $root (debootstrap from $mirror: ~3 min, ~1 GB)"
        local inc
        inc="$(IFS=,; echo "${packages[*]}")"
        debootstrap --variant=minbase --include="$inc" "$suite" "$partial" "$mirror" >"$partial.log" 2>&1 \
            || die "debootstrap failed; its log is $partial.log"
        rm -f "$partial.log"
        rm -rf "$root"
        mv "$partial" "$root"
    fi
    mkdir -p "$root/run/user/0"
    printf '%s' "${packages[*]}" >"$stamp"
    check_versions
    say "ready: $(versions | tr '\n' ' ')"
}

run() {
    [ "$#" -gt 0 ] || die "run: give a command"
    need_root "running a command in the Debian 13 root"
    [ -f "$stamp" ] || die "no Debian 13 root at $root: run tools/debian13-root.sh ensure (or tools/setup.sh) first"
    # a private mount namespace: the bind mounts vanish with the command, whatever becomes of it
    exec unshare --mount --propagation private -- /bin/sh -euc '
        root=$1; repo=$2; binds=$3; shift 3
        for d in proc sys dev tmp; do mount --rbind "/$d" "$root/$d"; done
        for d in "$repo" $(echo "$binds" | tr ":" " "); do
            [ -d "$d" ] || continue
            mkdir -p "$root$d"
            mount --bind "$d" "$root$d"
        done
        mkdir -p "$root/run/user/0"
        cd "$root$repo"
        exec chroot "$root" /bin/sh -c "cd \"\$0\" && exec \"\$@\"" "$repo" "$@"
    ' sh "$root" "$repo" "${TANDEM_DEBIAN13_BIND:-}" "$@"
}

case "${1:-}" in
    ensure) ensure ;;
    path) echo "$root" ;;
    versions) versions ;;
    run) shift; run "$@" ;;
    *) die "usage: $0 ensure | path | versions | run CMD [ARG...]" ;;
esac
