//! How a program points the OpenXR loader at this runtime: find the shared library cargo built
//! (a `cdylib` dependency lands in the profile folder's `deps/`, and `cargo build` copies it up)
//! and write a loader manifest naming it, for `XR_RUNTIME_JSON`.

use std::path::{Path, PathBuf};

/// The file name of this runtime's shared library.
pub const LIBRARY_FILE: &str = "libtandem_openxr_test_runtime.so";

/// This runtime's shared library as cargo built it for the program `exe` (a test, an example or
/// a binary of the same target folder): `deps/` first (`cargo test` rebuilds it there and
/// copies it up only on `cargo build`), then the folder itself, from `exe`'s folder and the one
/// above it. The error names where it looked and how to build it.
pub fn try_find_library(exe: &Path) -> Result<PathBuf, String> {
    let mut looked = Vec::new();
    for dir in exe.ancestors().skip(1).take(2) {
        for candidate in [dir.join("deps").join(LIBRARY_FILE), dir.join(LIBRARY_FILE)] {
            if candidate.exists() {
                return Ok(candidate);
            }
            looked.push(candidate.display().to_string());
        }
    }
    Err(format!("{LIBRARY_FILE} is not built (looked at {}); run `cargo build -p tandem-openxr-test-runtime`", looked.join(", ")))
}

/// Writes a loader manifest for `library` to `dir`/runtime.json and returns its path (the
/// value for `XR_RUNTIME_JSON`).
pub fn write_manifest(dir: &Path, library: &Path) -> std::io::Result<PathBuf> {
    let manifest = dir.join("runtime.json");
    let json = serde_json::json!({
        "file_format_version": "1.0.0",
        "runtime": { "name": "tandem-openxr-test-runtime", "library_path": library }
    });
    std::fs::write(&manifest, json.to_string())?;
    Ok(manifest)
}

/// [`try_find_library`] for the running program, then [`write_manifest`] into `dir`.
pub fn try_manifest_for_this_program(dir: &Path) -> Result<PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| format!("locating this program: {e}"))?;
    let library = try_find_library(&exe)?;
    write_manifest(dir, &library).map_err(|e| format!("writing the loader manifest into {}: {e}", dir.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_library_is_found_in_deps_first_and_a_missing_one_names_where_it_looked() {
        let root = tempfile::tempdir().expect("tempdir");
        let profile = root.path().join("debug");
        std::fs::create_dir_all(profile.join("deps")).expect("deps");
        std::fs::create_dir_all(profile.join("examples")).expect("examples");
        let missing = try_find_library(&profile.join("examples/bench")).expect_err("not built");
        assert!(missing.contains("debug/deps/libtandem_openxr_test_runtime.so") && missing.contains("cargo build -p"), "{missing}");
        std::fs::write(profile.join(LIBRARY_FILE), b"").expect("copied up");
        assert_eq!(try_find_library(&profile.join("examples/bench")), Ok(profile.join(LIBRARY_FILE)));
        std::fs::write(profile.join("deps").join(LIBRARY_FILE), b"").expect("built");
        // a test in deps/, an example in examples/, a binary in the profile folder
        for exe in ["deps/test-1234", "examples/bench", "tandem"] {
            assert_eq!(try_find_library(&profile.join(exe)), Ok(profile.join("deps").join(LIBRARY_FILE)), "{exe}");
        }
    }
}
