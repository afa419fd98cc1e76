//! What the bridge is told (pure): its role, the endpoint it listens on or connects to, the TLS
//! files, and which services cross in which direction. Every check that can be made before
//! touching the network is made here, with an error that names the setting.

use std::net::IpAddr;
use std::path::PathBuf;

use tandem_ipc_types::Topic;

/// Every topic of a session (the bridge can carry any of them).
pub const ALL_TOPICS: [Topic; 13] = [
    Topic::Session,
    Topic::Frames,
    Topic::Acks,
    Topic::Events,
    Topic::State,
    Topic::Scene,
    Topic::Hulls,
    Topic::Spec,
    Topic::Targets,
    Topic::Plan,
    Topic::Sim,
    Topic::SimReport,
    Topic::VizStatus,
];

/// The services the xr host sends by default (the robot host receives them).
pub const XR_SENDS: [Topic; 2] = [Topic::Session, Topic::Frames];
/// The services the robot host sends by default (the xr host receives them): what xr and
/// tandem-viz read.
pub const ROBOT_SENDS: [Topic; 8] =
    [Topic::Acks, Topic::Events, Topic::State, Topic::Scene, Topic::Hulls, Topic::Plan, Topic::Sim, Topic::SimReport];

/// Which host this bridge runs on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Role {
    /// The XR PC: tandem-xr (and tandem-viz); connects to the robot host.
    Xr,
    /// The robot PC: hierarchy, hull, planner, sim; listens for the xr host.
    Robot,
}

impl Role {
    /// `xr` or `robot`.
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Xr => "xr",
            Role::Robot => "robot",
        }
    }

    /// The other host's role.
    pub fn other(self) -> Role {
        match self {
            Role::Xr => Role::Robot,
            Role::Robot => Role::Xr,
        }
    }

    /// Parses `xr` or `robot`.
    pub fn parse(text: &str) -> Result<Role, ConfigError> {
        match text {
            "xr" => Ok(Role::Xr),
            "robot" => Ok(Role::Robot),
            other => Err(ConfigError::Role(other.to_string())),
        }
    }

    /// The services this role sends by default.
    pub fn default_sends(self) -> Vec<Topic> {
        match self {
            Role::Xr => XR_SENDS.to_vec(),
            Role::Robot => ROBOT_SENDS.to_vec(),
        }
    }
}

/// A bad setting.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConfigError {
    /// Not a role.
    #[error("role {0:?}: expected \"xr\" or \"robot\"")]
    Role(String),
    /// Not a `tls/HOST:PORT` endpoint.
    #[error("endpoint {0:?}: expected tls/ADDRESS:PORT (the link is always TLS with mutual certificates), e.g. tls/192.168.1.20:7447")]
    Endpoint(String),
    /// A listen endpoint on every interface.
    #[error("listen endpoint {0:?} is every interface: give the one address the robot host is reached on (e.g. tls/192.168.1.20:7447)")]
    Unspecified(String),
    /// A service name no topic has.
    #[error("service {0:?} is not a Tandem service; the services are {1}")]
    Service(String, String),
    /// A service configured to cross both ways.
    #[error("service {0:?} is both sent and received: each crosses in one direction")]
    BothWays(String),
    /// The role lacks its endpoint.
    #[error("the {0} host needs {1}")]
    Missing(&'static str, &'static str),
}

/// A `tls/HOST:PORT` endpoint.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Endpoint {
    /// The host (an address or a name).
    pub host: String,
    /// The port.
    pub port: u16,
}

impl Endpoint {
    /// Parses `tls/HOST:PORT` (`HOST` an IPv4 address, `[IPv6]` or a name).
    pub fn parse(text: &str) -> Result<Endpoint, ConfigError> {
        let bad = || ConfigError::Endpoint(text.to_string());
        let rest = text.strip_prefix("tls/").ok_or_else(bad)?;
        let (host, port) = rest.rsplit_once(':').ok_or_else(bad)?;
        let port: u16 = port.parse().map_err(|_| bad())?;
        let bare = host.trim_start_matches('[').trim_end_matches(']');
        if port == 0 || bare.is_empty() || bare.contains(['/', ' ']) {
            return Err(bad());
        }
        Ok(Endpoint { host: host.to_string(), port })
    }

    /// Whether the host is the any-address (`0.0.0.0`, `[::]`).
    pub fn is_unspecified(&self) -> bool {
        self.host.trim_start_matches('[').trim_end_matches(']').parse::<IpAddr>().is_ok_and(|a| a.is_unspecified())
    }

    /// The zenoh locator text.
    pub fn locator(&self) -> String {
        format!("tls/{}:{}", self.host, self.port)
    }
}

/// The certificate files of mutual TLS (PEM): the certificate authority both hosts trust, and
/// this host's certificate and key.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TlsFiles {
    /// The CA certificate.
    pub ca: PathBuf,
    /// This host's certificate (signed by the CA).
    pub cert: PathBuf,
    /// This host's private key.
    pub key: PathBuf,
}

/// The bridge's whole configuration, checked.
#[derive(Clone, Debug, PartialEq)]
pub struct BridgeConfig {
    /// This host's role.
    pub role: Role,
    /// The service prefix of the session (the same on both hosts).
    pub prefix: String,
    /// Where to listen (the robot host).
    pub listen: Option<Endpoint>,
    /// Where to connect (the xr host: the robot host's endpoint).
    pub connect: Option<Endpoint>,
    /// The TLS files.
    pub tls: TlsFiles,
    /// Services read here and sent to the peer.
    pub sends: Vec<Topic>,
    /// Services received from the peer and published here.
    pub receives: Vec<Topic>,
}

/// Parses a service name (`xr/frames`, `hierarchy/state`, …).
pub fn parse_topic(name: &str) -> Result<Topic, ConfigError> {
    ALL_TOPICS.into_iter().find(|t| t.suffix() == name).ok_or_else(|| {
        ConfigError::Service(name.to_string(), ALL_TOPICS.iter().map(|t| t.suffix()).collect::<Vec<_>>().join(", "))
    })
}

/// Parses a comma-separated list of service names (empty: none).
pub fn parse_topics(list: &str) -> Result<Vec<Topic>, ConfigError> {
    let mut out: Vec<Topic> =
        list.split(',').map(str::trim).filter(|s| !s.is_empty()).map(parse_topic).collect::<Result<_, _>>()?;
    out.sort();
    out.dedup();
    Ok(out)
}

/// The raw settings, as given on the command line.
#[derive(Clone, Debug, Default)]
pub struct RawConfig {
    /// `xr` or `robot`.
    pub role: String,
    /// The service prefix.
    pub prefix: String,
    /// `tls/HOST:PORT` to listen on.
    pub listen: Option<String>,
    /// `tls/HOST:PORT` to connect to.
    pub connect: Option<String>,
    /// The TLS files.
    pub ca: PathBuf,
    /// This host's certificate.
    pub cert: PathBuf,
    /// This host's key.
    pub key: PathBuf,
    /// Services sent (None: the role's default).
    pub sends: Option<String>,
    /// Services received (None: what the other role sends by default).
    pub receives: Option<String>,
}

impl BridgeConfig {
    /// Checks the raw settings.
    pub fn check(raw: &RawConfig) -> Result<BridgeConfig, ConfigError> {
        let role = Role::parse(&raw.role)?;
        let listen = raw.listen.as_deref().map(Endpoint::parse).transpose()?;
        if let Some(l) = &listen {
            if l.is_unspecified() {
                return Err(ConfigError::Unspecified(l.locator()));
            }
        }
        let connect = raw.connect.as_deref().map(Endpoint::parse).transpose()?;
        match role {
            Role::Robot if listen.is_none() => return Err(ConfigError::Missing("robot", "--listen tls/ADDRESS:PORT")),
            Role::Xr if connect.is_none() => return Err(ConfigError::Missing("xr", "--connect tls/ADDRESS:PORT (the robot host)")),
            _ => {}
        }
        let sends = match &raw.sends {
            Some(list) => parse_topics(list)?,
            None => role.default_sends(),
        };
        let receives = match &raw.receives {
            Some(list) => parse_topics(list)?,
            None => role.other().default_sends(),
        };
        if let Some(t) = sends.iter().find(|t| receives.contains(t)) {
            return Err(ConfigError::BothWays(t.suffix().to_string()));
        }
        let tls = TlsFiles { ca: raw.ca.clone(), cert: raw.cert.clone(), key: raw.key.clone() };
        Ok(BridgeConfig { role, prefix: raw.prefix.clone(), listen, connect, tls, sends, receives })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(role: &str) -> RawConfig {
        RawConfig {
            role: role.into(),
            prefix: "tandem".into(),
            listen: Some("tls/10.0.0.2:7447".into()),
            connect: Some("tls/10.0.0.2:7447".into()),
            ..RawConfig::default()
        }
    }

    #[test]
    fn endpoints_must_be_tls_with_a_port() {
        assert_eq!(Endpoint::parse("tls/10.1.2.3:7447"), Ok(Endpoint { host: "10.1.2.3".into(), port: 7447 }));
        assert_eq!(Endpoint::parse("tls/[fe80::1]:7447").map(|e| e.locator()), Ok("tls/[fe80::1]:7447".into()));
        for bad in ["tcp/10.1.2.3:7447", "10.1.2.3:7447", "tls/10.1.2.3", "tls/:7447", "tls/h:0", "tls/h:99999"] {
            assert!(matches!(Endpoint::parse(bad), Err(ConfigError::Endpoint(_))), "{bad}");
        }
    }

    #[test]
    fn the_robot_listens_on_one_interface_only() {
        for any in ["tls/0.0.0.0:7447", "tls/[::]:7447"] {
            let r = RawConfig { listen: Some(any.into()), ..raw("robot") };
            assert!(matches!(BridgeConfig::check(&r), Err(ConfigError::Unspecified(_))), "{any}");
        }
        let r = RawConfig { listen: None, ..raw("robot") };
        assert!(matches!(BridgeConfig::check(&r), Err(ConfigError::Missing("robot", _))));
        let x = RawConfig { connect: None, ..raw("xr") };
        assert!(matches!(BridgeConfig::check(&x), Err(ConfigError::Missing("xr", _))));
    }

    #[test]
    fn the_defaults_are_mirror_images_and_a_service_crosses_one_way() {
        let xr = BridgeConfig::check(&raw("xr")).expect("xr");
        let robot = BridgeConfig::check(&raw("robot")).expect("robot");
        assert_eq!(xr.sends, robot.receives);
        assert_eq!(xr.receives, robot.sends);
        assert!(xr.sends.contains(&Topic::Frames) && xr.receives.contains(&Topic::Acks));
        let both = RawConfig { sends: Some("xr/frames".into()), receives: Some("xr/frames, hierarchy/acks".into()), ..raw("xr") };
        assert_eq!(BridgeConfig::check(&both), Err(ConfigError::BothWays("xr/frames".into())));
        let unknown = RawConfig { sends: Some("xr/frames,xr/nonsense".into()), ..raw("xr") };
        assert!(matches!(BridgeConfig::check(&unknown), Err(ConfigError::Service(s, all)) if s == "xr/nonsense" && all.contains("hierarchy/acks")));
        assert!(matches!(Role::parse("headset"), Err(ConfigError::Role(_))));
    }

    #[test]
    fn every_topic_name_parses_back() {
        for t in ALL_TOPICS {
            assert_eq!(parse_topic(t.suffix()), Ok(t));
        }
        assert_eq!(parse_topics(" xr/frames ,, xr/session,xr/frames"), Ok(vec![Topic::Session, Topic::Frames]));
    }
}
