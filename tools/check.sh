#!/usr/bin/env bash
# The whole test suite, as the README's test command and CI run it: clippy with warnings as
# errors on every target of the workspace, then every test, from ONE compilation.
#
# `cargo clippy` checks every dependency in check mode, and `cargo test` then compiles them all
# again in build mode: on a 2-core machine that check pass was about a third of CI (12 of 34
# min). Here clippy-driver is the compiler of the workspace's own crates
# (RUSTC_WORKSPACE_WRAPPER: it is rustc with Clippy's lints, so the crates it compiles are the
# ones the tests run) and RUSTFLAGS=-Dwarnings makes every warning, rustc's and Clippy's, an
# error, as `cargo clippy -- -D warnings` does; dependencies keep cargo's --cap-lints allow.
# The build lints every target the tests build (libraries, binaries, unit and integration
# tests, examples; the workspace has no benches, and `--all-targets` would also compile every
# binary once more as a bench harness, which nothing runs) before any test runs, and the test
# run then reuses every artifact; the tests' own
# nested `cargo build` (tests/bins.rs) inherits this environment and reuses them too.
# CARGO_INCREMENTAL=0: a fresh clone gains nothing from incremental caches, which cost
# gigabytes of disk (a CI run once ran out of space in its test build).
#
# The tests run under cargo-nextest when it is installed (.config/nextest.toml), else under
# `cargo test`; the same tests either way.
#
# It installs what it needs itself: `tools/setup.sh build` (libmujoco) first, then `tools/setup.sh
# run` (system packages, the Python oracles, the Debian 13 root: downloads and unpacking, minutes
# on a fresh machine) beside the CPU-bound build, and the tests start when both are done.
#
#   bash tools/check.sh
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_INCREMENTAL=0
started_s=$(date +%s)
# clippy-driver from PATH (rustup's proxy), else the active toolchain's own
driver="$(command -v clippy-driver || echo "$(rustc --print sysroot)/bin/clippy-driver")"
"$driver" --version >/dev/null || {
    echo "tools/check.sh: clippy-driver is missing ($driver): rustup component add clippy" >&2
    exit 1
}
export RUSTC_WORKSPACE_WRAPPER="$driver"
export RUSTFLAGS="${RUSTFLAGS:+$RUSTFLAGS }-Dwarnings"
bash tools/setup.sh build
mkdir -p target
setup_log=target/setup-run.log
echo "[check] tools/setup.sh run goes on beside the build (log: $setup_log)"
bash tools/setup.sh run >"$setup_log" 2>&1 &
setup_pid=$!
build_status=0
cargo build --workspace --lib --bins --tests --examples --locked || build_status=$?
# never interrupted (it may be inside apt or dpkg): waited for, whatever the build did
setup_status=0
wait "$setup_pid" || setup_status=$?
cat "$setup_log"
[ "$setup_status" -eq 0 ] || { echo "tools/check.sh: tools/setup.sh run failed (its log is above)" >&2; exit "$setup_status"; }
[ "$build_status" -eq 0 ] || exit "$build_status"
echo "[check] built in $(( $(date +%s) - started_s )) s; the tests start"
if cargo nextest --version >/dev/null 2>&1; then
    # cargo-nextest (the project's machines have it): a process per test, tests of different
    # binaries side by side, the slowest first (.config/nextest.toml). Four at a time on two
    # cores: the multi-process tests mostly wait for their children (measured 2026-12-21 on
    # the 2-vCPU VM: 381 s with `cargo test`, 253 s with nextest -j 2, 197 s with -j 4).
    cargo nextest run --workspace --locked --test-threads "${TANDEM_TEST_THREADS:-4}"
    # nextest runs no doc tests
    cargo test --workspace --locked --doc
else
    echo "[check] cargo-nextest is not installed: the tests run one binary at a time (cargo test)"
    cargo test --workspace --locked
fi
echo "[check] passed in $(( $(date +%s) - started_s )) s"
