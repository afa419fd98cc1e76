//! The link is mutual TLS: a peer whose certificate another CA signed, and a TLS client with no
//! certificate at all (openssl s_client, a client we did not write), are refused by the robot
//! host's bridge, which logs each refusal; a peer with a certificate of the session's CA is
//! accepted (the control). Loopback only, on a port the system picked for this test.

use std::process::Command;

mod support;
use support::{bin_dir, dev_certs, test_dir, Proc};

/// What the robot bridge's log says when zenoh's TLS listener refuses a handshake.
const REFUSED: &str = "refused a peer on the TLS link";

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).expect("a free port")
}

/// A bridge trusting `ca`'s CA and proving itself with `certs`' `host_cert`.
fn bridge(role: &str, prefix: &str, endpoint: (&str, String), ca: &std::path::Path, certs: &std::path::Path, host_cert: &str) -> Proc {
    let mut cmd = Command::new(bin_dir().join("tandem-bridge"));
    cmd.args(["--role", role, "--prefix", prefix, endpoint.0, &endpoint.1])
        .arg("--ca")
        .arg(ca.join("ca.pem"))
        .arg("--cert")
        .arg(certs.join(format!("{host_cert}.pem")))
        .arg("--key")
        .arg(certs.join(format!("{host_cert}.key")));
    Proc::spawn(&format!("{role} bridge ({})", certs.display()), cmd)
}

#[test]
fn a_peer_without_the_sessions_certificate_is_refused_and_logged() {
    let dir = test_dir("bridge-tls");
    let good = dev_certs(&dir.path().join("good"), &["127.0.0.1"]);
    let other = dev_certs(&dir.path().join("other"), &["127.0.0.1"]);
    let port = free_port();
    let prefix = format!("tandem-bridge-tls-{}", std::process::id());
    let robot = bridge("robot", &prefix, ("--listen", format!("tls/127.0.0.1:{port}")), &good, &good, "robot");
    robot.wait_for("bridge ready");

    // a TLS client with no certificate at all
    let s_client = Command::new("openssl")
        .args(["s_client", "-connect", &format!("127.0.0.1:{port}"), "-CAfile"])
        .arg(good.join("ca.pem"))
        .stdin(std::process::Stdio::null())
        .output()
        .expect("openssl s_client (apt-get install openssl)");
    let refusal = robot.wait_for_match("the refusal of a client without a certificate", |l| l.contains(REFUSED) && l.contains("no certificates"));
    assert!(refusal.contains("WARN"), "the refusal is a warning: {refusal}\nopenssl: {}", String::from_utf8_lossy(&s_client.stdout));

    // a bridge that trusts the robot's CA but whose own certificate another CA signed: refused,
    // and it never sees the robot's
    let intruder = bridge("xr", &prefix, ("--connect", format!("tls/127.0.0.1:{port}")), &good, &other, "xr");
    let refusal = robot.wait_for_match("the refusal of a certificate of another CA", |l| l.contains(REFUSED) && l.contains("invalid peer certificate"));
    assert!(refusal.contains("WARN"), "the refusal is a warning: {refusal}");

    // the control: the session's own certificate is accepted
    let xr = bridge("xr", &prefix, ("--connect", format!("tls/127.0.0.1:{port}")), &good, &good, "xr");
    xr.wait_for("the robot host's bridge is connected");
    robot.wait_for("the xr host's bridge is connected");
    assert!(
        !intruder.text().contains("bridge is connected"),
        "the intruder saw the robot's bridge:\n{}",
        intruder.text()
    );
}
