//! A copied `tandem` works without its source tree, and the demo leaves a checkout clean.
//!
//! The binaries of this build (`tandem` and the process binaries; the profile of this test run,
//! built as `cargo test --workspace` builds them) and libmujoco are copied to an empty folder
//! (PREFIX/bin, PREFIX/lib, as README.md's "Install" lays them out). In a private mount
//! namespace (`unshare`, util-linux) an empty tmpfs is mounted over the workspace, the build
//! path the binaries were compiled at, so nothing there can be read; from a fresh `git clone`
//! of the committed tree the copied `tandem` plays a bundled scene's script (`tandem run`;
//! plates-and-screw has a mesh) and runs `tandem demo` with its default output folder. After it,
//! `git status --porcelain` in the clone is empty. Fails, never skips, without unshare or git.

use std::process::Command;

mod common;
use common::{bin_dir, build_bins, git, workspace};

const BINARIES: [&str; 7] = [
    "tandem",
    "tandem-hierarchy",
    "tandem-hull",
    "tandem-planner",
    "tandem-sim",
    "tandem-xr",
    "tandem-viz",
];

/// What runs in the mount namespace: hide the workspace, then run from the clone.
const IN_NAMESPACE: &str = r#"
set -eu
root="$1"; prefix="$2"; clone="$3"; run="$4"; tag="$5"
mount -t tmpfs tmpfs "$root"
if [ -e "$root/Cargo.toml" ] || [ -n "$(ls -A "$root")" ]; then echo "the workspace is still visible" >&2; exit 90; fi
cd "$clone"
"$prefix/bin/tandem" run --script tests/scripts/plates-and-screw.script --out "$run"
set +e
"$prefix/bin/tandem" demo --prefix "$tag" --timeout-s 600
echo "demo exit $?"
"#;

#[test]
fn copied_binaries_run_a_bundled_script_and_the_demo_without_the_source_tree_and_leave_the_clone_clean(
) {
    build_bins();
    let root = workspace();
    let tmp = tempfile::tempdir().expect("tempdir");
    let base = tmp.path().canonicalize().expect("tmp");
    assert!(
        !base.starts_with(&root),
        "the temporary folder {} must be outside the workspace",
        base.display()
    );
    let prefix = base.join("prefix");
    for sub in ["bin", "lib"] {
        std::fs::create_dir_all(prefix.join(sub)).expect("mkdir");
    }
    for b in BINARIES {
        let from = bin_dir().join(b);
        std::fs::copy(&from, prefix.join("bin").join(b))
            .unwrap_or_else(|e| panic!("copying {}: {e}", from.display()));
    }
    let mujoco = root.join(".deps/mujoco");
    let mut libs = 0;
    for e in std::fs::read_dir(&mujoco)
        .unwrap_or_else(|e| panic!("{}: {e} (run tools/setup.sh)", mujoco.display()))
    {
        let p = e.expect("entry").path();
        if p.file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with("libmujoco.so"))
        {
            std::fs::copy(&p, prefix.join("lib").join(p.file_name().expect("name")))
                .expect("copy libmujoco");
            libs += 1;
        }
    }
    assert!(libs > 0, "no libmujoco.so in {}", mujoco.display());

    // a fresh clone of the committed tree
    let clone = base.join("clone");
    let common = git(
        &root,
        &["rev-parse", "--path-format=absolute", "--git-common-dir"],
    );
    let head = git(&root, &["rev-parse", "HEAD"]);
    let out = Command::new("git")
        .args(["clone", "--quiet", "--no-checkout", common.trim()])
        .arg(&clone)
        .output()
        .expect("git clone");
    assert!(
        out.status.success(),
        "git clone: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    git(&clone, &["checkout", "--quiet", head.trim()]);
    assert_eq!(
        git(&clone, &["status", "--porcelain"]),
        "",
        "the fresh clone is clean"
    );

    let tag = format!("tandem-test-installed-{}", std::process::id());
    let run = base.join("run");
    let out = Command::new("unshare")
        .args(["--map-root-user", "--mount", "sh", "-c", IN_NAMESPACE, "sh"])
        .args([
            root.as_os_str(),
            prefix.as_os_str(),
            clone.as_os_str(),
            run.as_os_str(),
        ])
        .arg(&tag)
        .output()
        .unwrap_or_else(|e| {
            panic!("cannot run unshare (util-linux) for a private mount namespace: {e}")
        });
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "in the namespace: {}\n{stdout}\n{stderr}",
        out.status
    );
    // the script on the bundled scene, with its built-in mesh
    assert!(
        stdout.contains("on scene plates-and-screw") && run.join("journal.mcap").exists(),
        "{stdout}\n{stderr}"
    );
    // the demo: 0, or 3 when it ran but planning or execution failed (reported)
    assert!(
        stdout.contains("demo exit 0") || stdout.contains("demo exit 3"),
        "{stdout}\n{stderr}"
    );
    let out_dir = clone.join("tandem-demo");
    assert!(
        stdout.contains(&format!("output    {}", out_dir.display())),
        "the demo says where its output went:\n{stdout}"
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out_dir.join("report.json")).expect("report.json"))
            .expect("json");
    assert_eq!(
        report["journal"]["same_as_one_process_run"], true,
        "{report}"
    );
    assert!(
        out_dir
            .join("recording.rrd")
            .metadata()
            .expect("recording.rrd")
            .len()
            > 0
    );
    assert_eq!(
        git(&clone, &["status", "--porcelain", "--untracked-files=all"]),
        "",
        "the demo leaves the checkout clean"
    );
}
