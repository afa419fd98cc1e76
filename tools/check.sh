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
# The build lints all targets (libraries, binaries, tests, examples; the workspace has no
# benches) before any test runs, and `cargo test` then reuses every artifact; the tests' own
# nested `cargo build` (tests/bins.rs) inherits this environment and reuses them too.
# CARGO_INCREMENTAL=0: a fresh clone gains nothing from incremental caches, which cost
# gigabytes of disk (a CI run once ran out of space in its test build).
#
#   bash tools/check.sh            (after bash tools/setup.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_INCREMENTAL=0
# clippy-driver from PATH (rustup's proxy), else the active toolchain's own
driver="$(command -v clippy-driver || echo "$(rustc --print sysroot)/bin/clippy-driver")"
"$driver" --version >/dev/null || {
    echo "tools/check.sh: clippy-driver is missing ($driver): rustup component add clippy" >&2
    exit 1
}
export RUSTC_WORKSPACE_WRAPPER="$driver"
export RUSTFLAGS="${RUSTFLAGS:+$RUSTFLAGS }-Dwarnings"
cargo build --workspace --all-targets --locked
cargo test --workspace --locked
