//! bench-viz's `--smoke` run (one second of a live session's logging into an .rrd sink): the
//! benchmark runs and its checks hold. No duration is asserted.

#[test]
fn bench_viz_smoke() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_bench-viz")).arg("--smoke").output().expect("bench-viz runs");
    assert!(
        out.status.success(),
        "bench-viz --smoke failed ({}):\n{}{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}
