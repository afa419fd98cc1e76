//! The zenoh side of the bridge: the session's configuration (mutual TLS only, one listen
//! address or one peer to connect to, no multicast or gossip scouting), the key expressions of
//! the carried services, and the liveliness tokens by which each bridge sees the other come and go.

use serde_json::json;
use tandem_ipc_types::Topic;

use crate::config::{BridgeConfig, Role};

/// Link lease in milliseconds: a peer that has sent nothing (not even a keep-alive, four per
/// lease) for this long is gone, and the session to it is closed; the connecting side then
/// retries every [`RETRY_MAX_MS`] at most.
pub const LEASE_MS: u64 = 2000;
/// The first retry period of the connecting side, in milliseconds.
pub const RETRY_INIT_MS: u64 = 100;
/// The longest retry period of the connecting side, in milliseconds.
pub const RETRY_MAX_MS: u64 = 500;

/// The root of every key the bridge uses.
pub const KEY_ROOT: &str = "tandem-bridge";

/// The key of `topic`'s messages under `prefix`.
pub fn topic_key(prefix: &str, topic: Topic) -> String {
    format!("{KEY_ROOT}/{prefix}/t/{}", topic.suffix())
}

/// The key under which every topic of `prefix` lies (for one wildcard subscriber).
pub fn topics_key(prefix: &str) -> String {
    format!("{KEY_ROOT}/{prefix}/t/**")
}

/// The topic of a key, if it is one of `prefix`'s.
pub fn key_topic(prefix: &str, key: &str) -> Option<Topic> {
    let rest = key.strip_prefix(&format!("{KEY_ROOT}/{prefix}/t/"))?;
    crate::config::parse_topic(rest).ok()
}

/// The liveliness token of the bridge of `role`.
pub fn liveliness_key(prefix: &str, role: Role) -> String {
    format!("{KEY_ROOT}/{prefix}/bridge/{}", role.as_str())
}

/// The zenoh configuration of this bridge, as JSON (zenoh reads it as JSON5).
pub fn zenoh_config_json(cfg: &BridgeConfig) -> serde_json::Value {
    let path = |p: &std::path::Path| p.to_string_lossy().into_owned();
    let listen: Vec<String> = cfg.listen.iter().map(|e| e.locator()).collect();
    let connect: Vec<String> = cfg.connect.iter().map(|e| e.locator()).collect();
    json!({
        "mode": "peer",
        "listen": { "endpoints": listen, "timeout_ms": 0, "exit_on_failure": true },
        "connect": {
            "endpoints": connect,
            "timeout_ms": -1,
            "exit_on_failure": false,
            "retry": { "period_init_ms": RETRY_INIT_MS, "period_max_ms": RETRY_MAX_MS, "period_increase_factor": 2.0 }
        },
        "scouting": { "multicast": { "enabled": false }, "gossip": { "enabled": false } },
        "transport": {
            "link": {
                "protocols": ["tls"],
                "tx": { "lease": LEASE_MS, "keep_alive": 4 },
                "tls": {
                    "root_ca_certificate": path(&cfg.tls.ca),
                    "listen_certificate": path(&cfg.tls.cert),
                    "listen_private_key": path(&cfg.tls.key),
                    "connect_certificate": path(&cfg.tls.cert),
                    "connect_private_key": path(&cfg.tls.key),
                    "enable_mtls": true,
                    "verify_name_on_connect": true
                }
            },
            "shared_memory": { "enabled": false }
        },
        "adminspace": { "enabled": false }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::RawConfig;

    fn cfg(role: &str) -> BridgeConfig {
        BridgeConfig::check(&RawConfig {
            role: role.into(),
            prefix: "tandem".into(),
            listen: (role == "robot").then(|| "tls/10.0.0.2:7447".into()),
            connect: (role == "xr").then(|| "tls/10.0.0.2:7447".into()),
            ca: "/certs/ca.pem".into(),
            cert: "/certs/host.pem".into(),
            key: "/certs/host.key".into(),
            ..RawConfig::default()
        })
        .expect("config")
    }

    #[test]
    fn the_xr_host_listens_nowhere_and_the_robot_only_on_its_address() {
        let xr = zenoh_config_json(&cfg("xr"));
        assert_eq!(xr["listen"]["endpoints"], json!([]));
        assert_eq!(xr["connect"]["endpoints"], json!(["tls/10.0.0.2:7447"]));
        let robot = zenoh_config_json(&cfg("robot"));
        assert_eq!(robot["listen"]["endpoints"], json!(["tls/10.0.0.2:7447"]));
        assert_eq!(robot["connect"]["endpoints"], json!([]));
        for c in [xr, robot] {
            assert_eq!(c["transport"]["link"]["protocols"], json!(["tls"]));
            assert_eq!(c["transport"]["link"]["tls"]["enable_mtls"], json!(true));
            assert_eq!(c["scouting"]["multicast"]["enabled"], json!(false));
            assert_eq!(c["scouting"]["gossip"]["enabled"], json!(false));
        }
    }

    #[test]
    fn keys_name_their_topic_and_nothing_else() {
        for t in crate::config::ALL_TOPICS {
            assert_eq!(key_topic("tandem", &topic_key("tandem", t)), Some(t));
            assert_eq!(key_topic("other", &topic_key("tandem", t)), None);
        }
        assert_eq!(key_topic("tandem", "tandem-bridge/tandem/t/xr/nonsense"), None);
        assert_eq!(liveliness_key("p", Role::Xr), "tandem-bridge/p/bridge/xr");
    }
}
