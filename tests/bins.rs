//! The workspace's binaries for tests that run them: where they are, and building them in
//! the profile of the running test binary, from the committed Cargo.lock.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The folder of the binaries (target/<profile>).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test exe");
    exe.parent().and_then(Path::parent).expect("target dir").to_path_buf()
}

/// The cargo profile this test binary was built with, from its folder (`target/debug` is the
/// `dev` profile; `target/release` and custom profiles are named as their folder).
pub fn profile() -> String {
    let dir = bin_dir();
    match dir.file_name().and_then(|n| n.to_str()) {
        Some("debug") | None => "dev".into(),
        Some(other) => other.into(),
    }
}

/// Builds every binary of the workspace with the feature set of `cargo test --workspace`, in
/// this test binary's profile, from the committed Cargo.lock (`--locked`).
///
/// `--tests` makes cargo resolve features with dev-dependencies, as the outer `cargo test` does;
/// `cargo build --bins -p …` would resolve another feature set and recompile wgpu, naga and
/// others a second time. `--lib` also builds the libraries' own crate types (the OpenXR test
/// runtime's cdylib). The variables cargo sets for a running test (`CARGO_MANIFEST_DIR`,
/// `CARGO_PKG_*`, …) are taken out: build scripts watch some of them (ring's reruns when
/// `CARGO_MANIFEST_DIR` changes), and inheriting them recompiled ring, the Rerun SDK, viz and
/// every test crate at each alternation between `cargo test` and this build. After `cargo test
/// --workspace` this is a freshness check of seconds.
pub fn build_bins() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let profile = profile();
    let mut cmd = Command::new(cargo);
    cmd.args(["build", "--locked", "--profile", &profile, "--workspace", "--lib", "--bins", "--tests"])
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."));
    tandem_ipc_types::runtime::without_crate_env(&mut cmd);
    let ok = cmd.status().expect("cargo build");
    assert!(ok.success(), "building the process binaries (profile {profile}, --locked) failed");
}
