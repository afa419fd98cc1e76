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
/// others a second time. After `cargo test --workspace` this is a freshness check of seconds.
pub fn build_bins() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let profile = profile();
    let ok = Command::new(cargo)
        .args(["build", "--locked", "--profile", &profile, "--workspace", "--bins", "--tests"])
        .status()
        .expect("cargo build");
    assert!(ok.success(), "building the process binaries (profile {profile}, --locked) failed");
}

