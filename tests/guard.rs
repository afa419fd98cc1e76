//! Guard tests: a test of the current test binary runs again in a child process with a fault
//! switch on (`tandem_journal::fault`, or a test's own setting), and must fail for the reason
//! it guards. docs/testing.md lists the switches and the tests they break.

use std::process::Command;

/// Runs the test `name` (its full path, `--exact`) of the running test binary with `env` set,
/// and asserts that it fails with a message containing `expect`. Returns its output.
pub fn assert_test_fails(name: &str, env: &[(&str, &str)], expect: &str) -> String {
    let exe = std::env::current_exe().expect("the test binary's path");
    let out = Command::new(&exe)
        .args(["--exact", name, "--nocapture", "--test-threads=1"])
        .envs(env.iter().copied())
        .output()
        .unwrap_or_else(|e| panic!("running {} again: {e}", exe.display()));
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("running 1 test"), "{name} is not a test of {}:\n{text}", exe.display());
    assert!(!out.status.success(), "{name} passed with {env:?}: it cannot fail for the claim it guards:\n{text}");
    assert!(text.contains(expect), "{name} failed with {env:?}, but not with {expect:?}:\n{text}");
    text
}
