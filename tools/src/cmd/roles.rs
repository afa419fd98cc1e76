//! A session on two hosts (`tandem up --role xr|robot --peer ENDPOINT`, docs/bridge.md): which
//! of a session's processes run on each host, and the bridge that joins them (tandem-bridge,
//! with `[bridge]` of the configuration and the flags over it). Pure: the specs are data; the
//! bridge itself checks its settings (`tandem-bridge --check-config`).

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context;

use super::config::Config;
use super::supervise::ProcessSpec;

/// The bridge's binary.
pub const BRIDGE: &str = "tandem-bridge";

/// Which host of a two-host session this is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The XR PC: tandem-xr (and tandem-viz); its bridge connects to the robot host.
    Xr,
    /// The robot PC: hierarchy, hull, planner and sim (and the journal); its bridge listens.
    Robot,
}

impl Role {
    /// `xr` or `robot`.
    pub fn parse(text: &str) -> anyhow::Result<Role> {
        match text {
            "xr" => Ok(Role::Xr),
            "robot" => Ok(Role::Robot),
            other => anyhow::bail!("role {other:?}: expected xr (the headset's host) or robot (the planner's and simulator's host)"),
        }
    }

    /// `xr` or `robot`.
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Xr => "xr",
            Role::Robot => "robot",
        }
    }

    /// Whether a process of a session (a spec's short name) runs on this host.
    pub fn runs(self, process: &str) -> bool {
        match self {
            Role::Xr => matches!(process, "xr" | "viz"),
            Role::Robot => matches!(process, "hierarchy" | "hull" | "planner" | "sim"),
        }
    }

    /// Whether this host keeps the journal (runs the hierarchy).
    pub fn keeps_journal(self) -> bool {
        self.runs("hierarchy")
    }
}

/// The two-host settings of a `tandem up`: the role, the robot host's endpoint and the
/// certificate folder, from the flags over `[bridge]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Hosts {
    /// This host's role.
    pub role: Role,
    /// The robot host's endpoint (`tls/ADDRESS:PORT`).
    pub peer: String,
    /// ca.pem, ROLE.pem and ROLE.key.
    pub certs_dir: PathBuf,
}

/// The two-host settings, or `None` for a session on one host. `role`, `peer` and `certs` are
/// the flags; `config.bridge` gives what they leave out.
pub fn hosts(config: &Config, role: Option<&str>, peer: Option<&str>, certs: Option<&Path>) -> anyhow::Result<Option<Hosts>> {
    let b = &config.bridge;
    let Some(role) = role.or(b.role.as_deref()) else {
        anyhow::ensure!(peer.is_none(), "--peer joins two hosts: give this host's --role (xr or robot) too");
        return Ok(None);
    };
    let role = Role::parse(role)?;
    let peer = peer.or(b.peer.as_deref()).with_context(|| {
        format!(
            "--role {} needs the robot host's endpoint: --peer tls/ADDRESS:PORT (or bridge.peer in the configuration)",
            role.as_str()
        )
    })?;
    let certs_dir = certs.map(Path::to_path_buf).unwrap_or_else(|| b.certs_dir.clone());
    let certs_dir = std::fs::canonicalize(&certs_dir).with_context(|| {
        format!("the certificate folder {}: make one with tools/dev-certs.sh DIR ROBOT_ADDRESS (docs/bridge.md), or give --certs DIR", certs_dir.display())
    })?;
    Ok(Some(Hosts { role, peer: peer.to_string(), certs_dir }))
}

/// The bridge's arguments for `hosts` under `config` (without `--check-config`).
pub fn bridge_args(config: &Config, hosts: &Hosts) -> Vec<OsString> {
    let role = hosts.role.as_str();
    let endpoint = match hosts.role {
        Role::Robot => "--listen",
        Role::Xr => "--connect",
    };
    let cert = |name: String| hosts.certs_dir.join(name).into_os_string();
    let mut args: Vec<OsString> = vec![
        "--role".into(),
        role.into(),
        "--prefix".into(),
        config.session.prefix.clone().into(),
        endpoint.into(),
        hosts.peer.clone().into(),
        "--ca".into(),
        cert("ca.pem".into()),
        "--cert".into(),
        cert(format!("{role}.pem")),
        "--key".into(),
        cert(format!("{role}.key")),
    ];
    let b = &config.bridge;
    if let Some(send) = &b.send {
        args.extend(["--send".into(), send.join(",").into()]);
    }
    if let Some(receive) = &b.receive {
        args.extend(["--receive".into(), receive.join(",").into()]);
    }
    if let Some(ros2) = &b.ros2_connect {
        args.extend(["--ros2-connect".into(), ros2.into()]);
    }
    if let Some(domain) = b.ros2_domain {
        args.extend(["--ros2-domain".into(), domain.to_string().into()]);
    }
    if let Some(topic) = &b.ros2_topic {
        args.extend(["--ros2-topic".into(), topic.into()]);
    }
    args
}

/// The processes of this host: those of `session` that run here, and the bridge first (it
/// carries what they publish from the start; a crashed bridge is restarted like any process).
pub fn host_specs(bin: &Path, config: &Config, hosts: &Hosts, session: Vec<ProcessSpec>) -> Vec<ProcessSpec> {
    let bridge = ProcessSpec {
        name: "bridge".to_string(),
        program: bin.join(BRIDGE),
        args: bridge_args(config, hosts),
        done_on_success: false,
        extra_grace: Duration::ZERO,
    };
    std::iter::once(bridge).chain(session.into_iter().filter(|s| hosts.role.runs(&s.name))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cmd::supervise::session_specs;
    use crate::cmd::supervise::tests::strings;

    fn names(specs: &[ProcessSpec]) -> Vec<&str> {
        specs.iter().map(|s| s.name.as_str()).collect()
    }

    #[test]
    fn each_host_runs_its_processes_and_the_bridge() {
        let config = Config::load(None).expect("defaults");
        let dir = tempfile::tempdir().expect("dir");
        let certs = dir.path().to_path_buf();
        let session = || session_specs(Path::new("/bin"), &config, Path::new("/s/j.mcap"), Vec::new(), &[]);
        for (role, expected) in [("robot", vec!["bridge", "hierarchy", "hull", "planner", "sim"]), ("xr", vec!["bridge", "xr"])] {
            let h = hosts(&config, Some(role), Some("tls/10.0.0.2:7447"), Some(&certs)).expect("hosts").expect("two hosts");
            let specs = host_specs(Path::new("/bin"), &config, &h, session());
            assert_eq!(names(&specs), expected, "{role}");
            let args = strings(&specs[0].args);
            let flag = if role == "robot" { "--listen" } else { "--connect" };
            let at = args.iter().position(|a| *a == flag).expect("endpoint flag");
            assert_eq!(args[at + 1], "tls/10.0.0.2:7447");
            let key = args.iter().position(|a| *a == "--key").expect("--key");
            assert!(args[key + 1].ends_with(&format!("/{role}.key")), "{args:?}");
        }
        assert!(hosts(&config, None, None, None).expect("one host").is_none());
    }

    #[test]
    fn a_half_given_two_host_session_is_an_error_that_says_what_is_missing() {
        let mut config = Config::load(None).expect("defaults");
        let dir = tempfile::tempdir().expect("dir");
        let e = hosts(&config, Some("robot"), None, Some(dir.path())).expect_err("no peer");
        assert!(e.to_string().contains("--peer"), "{e}");
        let e = hosts(&config, None, Some("tls/10.0.0.2:7447"), Some(dir.path())).expect_err("no role");
        assert!(e.to_string().contains("--role"), "{e}");
        let e = hosts(&config, Some("headset"), Some("tls/10.0.0.2:7447"), Some(dir.path())).expect_err("bad role");
        assert!(e.to_string().contains("xr"), "{e}");
        let e = hosts(&config, Some("xr"), Some("tls/10.0.0.2:7447"), Some(&dir.path().join("none"))).expect_err("no certs");
        assert!(format!("{e:#}").contains("dev-certs.sh"), "{e:#}");
        // the configuration's [bridge] gives what the flags leave out
        config.bridge.role = Some("xr".into());
        config.bridge.peer = Some("tls/10.9.9.9:1".into());
        config.bridge.certs_dir = dir.path().to_path_buf();
        config.bridge.send = Some(vec!["xr/frames".into(), "xr/session".into()]);
        let h = hosts(&config, None, None, None).expect("hosts").expect("two hosts");
        assert_eq!((h.role, h.peer.as_str()), (Role::Xr, "tls/10.9.9.9:1"));
        let args = bridge_args(&config, &h);
        let args = strings(&args);
        let at = args.iter().position(|a| *a == "--send").expect("--send");
        assert_eq!(args[at + 1], "xr/frames,xr/session");
    }
}
