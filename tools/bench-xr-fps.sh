#!/usr/bin/env bash
# Frames per second of tandem-xr's rendering session through Monado (null compositor, simulated
# HMD) and through our test runtime, on lavapipe, same scene and same eye size (Monado's), in one
# run, alternating: Monado, then the test runtime, ROUNDS times. Both run inside the Debian 13
# root (tools/debian13-root.sh), through the same Debian 13 loader. Prints each run's line
# (processes/xr/examples/bench_xr_fps.rs) and the machine's load before and after.
#
#   bash tools/bench-xr-fps.sh [ROUNDS] [FRAMES]     (default 3 rounds of 150 frames)
set -euo pipefail
cd "$(dirname "$0")/.."
rounds="${1:-3}"
frames="${2:-150}"
say() { printf '\033[1m[bench-xr-fps]\033[0m %s\n' "$*" >&2; }

# the whole workspace with an example selected: the feature set of `cargo test --workspace` (a
# `-p` subset resolves other features and recompiled wgpu and more, 13 min on 2 cores)
cargo build --locked --workspace --lib --bins --example bench_xr_fps >&2
bin="$PWD/target/debug/examples/bench_xr_fps"
xdg="$(mktemp -d /tmp/tandem-bench-xr-fps.XXXXXX)"
chmod 700 "$xdg"
monado_pid=""
cleanup() {
    [ -n "$monado_pid" ] && kill -KILL "$monado_pid" 2>/dev/null || true
    rm -rf "$xdg"
}
trap cleanup EXIT
XDG_RUNTIME_DIR="$xdg" XRT_COMPOSITOR_NULL=1 SIMULATED_ENABLE=1 SIMULATED_LEFT=simple \
    SIMULATED_RIGHT=simple XRT_NO_STDIN=1 bash tools/debian13-root.sh run monado-service \
    >"$xdg/monado.log" 2>&1 &
monado_pid=$!
# the service's socket appears once it serves clients
for _ in $(seq 300); do
    [ -S "$xdg/monado_comp_ipc" ] && break
    kill -0 "$monado_pid" 2>/dev/null || { cat "$xdg/monado.log" >&2; exit 1; }
    sleep 0.1
done
[ -S "$xdg/monado_comp_ipc" ] || { say "monado-service did not start"; cat "$xdg/monado.log" >&2; exit 1; }
say "load before: $(cut -d' ' -f1-3 /proc/loadavg); $(nproc) CPUs: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
eye=""
for r in $(seq "$rounds"); do
    line="$(XDG_RUNTIME_DIR="$xdg" XR_RUNTIME_JSON=/usr/share/openxr/1/openxr_monado.json \
        bash tools/debian13-root.sh run "$bin" --frames "$frames" 2>>"$xdg/xr.log" | tail -1)"
    echo "round $r monado: $line"
    eye="$(sed -n 's/.* eye=\([0-9]*x[0-9]*\) .*/\1/p' <<<"$line")"
    [ -n "$eye" ] || { say "no eye size from the Monado run"; tail -20 "$xdg/xr.log" >&2; exit 1; }
    line="$(TANDEM_XR_TEST_VIEW_SIZE="$eye" bash tools/debian13-root.sh run "$bin" --test-runtime \
        --frames "$frames" 2>>"$xdg/xr.log" | tail -1)"
    echo "round $r test-runtime: $line"
done
say "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
