//! The bridge's latency benchmark (docs/benchmarks.md): frame → acknowledgement across the
//! bridge between two hosts (network + mount namespaces joined by a veth pair), against the
//! link's own round trip (a TCP echo of a frame-sized message between the same namespaces); on
//! the bare veth link, then with the link shaped to 5 ms ± 1 ms each way (tandem-link-proxy).
//! The robot side answers each frame at once (tandem-bridge-bench ack-echo: no journal).
//! It prints the figures and checks only that every frame was answered; it asserts no duration.
//! `TANDEM_BENCH_SAMPLES` (default 200) sets the frames and echoes measured;
//! `TANDEM_BENCH_BIN_DIR` runs the binaries of another build (target/release for the figures:
//! `cargo build --release -p tandem-bridge --bins`).

use std::path::Path;

mod support;
use support::{bin_dir, dev_certs, test_dir, Host, Proc, TwoHosts};

fn bins() -> std::path::PathBuf {
    std::env::var_os("TANDEM_BENCH_BIN_DIR").map(std::path::PathBuf::from).unwrap_or_else(bin_dir)
}

fn samples() -> usize {
    std::env::var("TANDEM_BENCH_SAMPLES").ok().and_then(|v| v.parse().ok()).unwrap_or(200)
}

fn bridge(host: &Host, role: &str, endpoint: (&str, String), certs: &Path, prefix: &str) -> Proc {
    let mut cmd = support::bridge_command(host, &bins().join("tandem-bridge"), role, endpoint, certs, prefix);
    cmd.args(["--send", if role == "xr" { "xr/frames" } else { "hierarchy/acks" }])
        .args(["--receive", if role == "xr" { "hierarchy/acks" } else { "xr/frames" }]);
    Proc::spawn(&format!("{role} bridge"), cmd)
}

fn bench(host: &Host, args: &[&str]) -> Proc {
    let mut cmd = host.command(&bins().join("tandem-bridge-bench"));
    cmd.args(args);
    Proc::spawn(&format!("bench {}", args[0]), cmd)
}

/// Runs one measurement to its result line.
fn result(p: &mut Proc) -> String {
    let line = p.wait_for("result ");
    let status = p.wait_exit();
    assert!(status.success(), "{} failed: {}", p.name, p.text());
    line
}

/// Frame → ack over the bridge and the TCP echo, on a link shaped (or not) by the proxy.
fn measure(n: u8, latency_ms: u64, jitter_ms: u64) -> (String, String) {
    let hosts = TwoHosts::new(n);
    let dir = test_dir("bridge-latency");
    let certs = dev_certs(&dir.path().join("certs"), &[&hosts.robot.address]);
    let prefix = format!("tandem-bridge-bench-{}-{n}", std::process::id());
    let robot_addr = hosts.robot.address.clone();
    // shaped: the robot's bridge behind the proxy on its loopback; bare: on the veth address
    let (listen, connect, echo, ping) = if latency_ms > 0 {
        ("tls/127.0.0.1:7447".to_string(), format!("tls/{robot_addr}:7448"), "127.0.0.1:7450".to_string(), format!("{robot_addr}:7449"))
    } else {
        (format!("tls/{robot_addr}:7447"), format!("tls/{robot_addr}:7447"), format!("{robot_addr}:7450"), format!("{robot_addr}:7450"))
    };
    let robot_bridge = bridge(&hosts.robot, "robot", ("--listen", listen), &certs, &prefix);
    robot_bridge.wait_for("bridge ready");
    let proxies: Vec<Proc> = if latency_ms > 0 {
        let proxy = |listen: String, upstream: &str| {
            let mut cmd = hosts.robot.command(&bins().join("tandem-link-proxy"));
            cmd.args(["--listen", &listen, "--upstream", upstream])
                .args(["--latency-ms", &latency_ms.to_string(), "--jitter-ms", &jitter_ms.to_string()]);
            let p = Proc::spawn("proxy", cmd);
            p.wait_for("ready");
            p
        };
        vec![proxy(format!("{robot_addr}:7448"), "127.0.0.1:7447"), proxy(format!("{robot_addr}:7449"), "127.0.0.1:7450")]
    } else {
        Vec::new()
    };
    let echo_frames = bench(&hosts.robot, &["ack-echo", "--prefix", &prefix]);
    echo_frames.wait_for("ready");
    let xr_bridge = bridge(&hosts.xr, "xr", ("--connect", connect), &certs, &prefix);
    xr_bridge.wait_for("the robot host's bridge is connected");
    let count = samples().to_string();
    let frames = result(&mut bench(&hosts.xr, &["frames", "--prefix", &prefix, "--count", &count]));
    let tcp_echo = bench(&hosts.robot, &["tcp-echo", "--listen", &echo]);
    tcp_echo.wait_for("ready");
    let tcp = result(&mut bench(&hosts.xr, &["tcp-ping", "--connect", &ping, "--count", &count]));
    drop((xr_bridge, echo_frames, tcp_echo, proxies, robot_bridge));
    (frames, tcp)
}

#[test]
fn frame_to_ack_across_the_bridge_against_the_links_round_trip() {
    let (frames, tcp) = measure(3, 0, 0);
    println!("bare veth link:   {frames}\nbare veth link:   {tcp}");
    let (frames, tcp) = measure(4, 5, 1);
    println!("shaped 5±1 ms:    {frames}\nshaped 5±1 ms:    {tcp}");
}
