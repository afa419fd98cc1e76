//! The runtime configuration (assets/config/tandem.toml, built in): defaults of `tandem up`
//! and `tandem demo`, a `--config FILE` over them, flags over both.

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::Deserialize;

/// The built-in configuration file.
pub const DEFAULT_TOML: &str = include_str!("../../../assets/config/tandem.toml");

/// `[session]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionConfig {
    /// iceoryx2 service prefix.
    pub prefix: String,
    /// Folder of a session (journal and logs).
    pub journal_dir: PathBuf,
}

/// `[rates]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RatesConfig {
    /// Late-joiner connection interval and supervisor tick (milliseconds).
    pub connect_interval_ms: u64,
    /// Simulation states per simulated second.
    pub sim_state_hz: f64,
    /// How long a lockstep peer (xr, the hierarchy) polls for the reply it expects before it
    /// blocks on its wait set (microseconds; 0: block at once).
    pub lockstep_poll_us: u64,
}

/// `[hull]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HullConfig {
    /// Padding around member geometry (metres); absent: the scene's `hull_padding_m`.
    #[serde(default)]
    pub member_radius_m: Option<f64>,
    /// Padding per nesting level (metres); absent: the scene's `hull_padding_m`.
    #[serde(default)]
    pub level_step_m: Option<f64>,
    /// Threads for the hulls an edit recomputes (1 or 2).
    #[serde(default = "two_hull_threads")]
    pub threads: u8,
}

fn two_hull_threads() -> u8 {
    2
}

/// `[planner]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerConfig {
    /// Seed of the planner.
    pub seed: u64,
}

/// `[supervisor]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupervisorConfig {
    /// First restart delay (milliseconds).
    pub restart_initial_ms: u64,
    /// Largest restart delay (milliseconds).
    pub restart_max_ms: u64,
    /// A process up this long is stable: its back-off starts again (milliseconds).
    pub stable_ms: u64,
    /// SIGTERM-to-SIGKILL grace on stop (milliseconds).
    pub stop_grace_ms: u64,
}

/// `[viz]`: the Rerun recorder, tandem-viz.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VizConfig {
    /// How long tandem-viz waits for its recording to flush once stopped (milliseconds;
    /// tandem-viz --flush-timeout-ms); its stop grace is this on top of `stop_grace_ms`.
    pub flush_timeout_ms: u64,
}

/// `[xr]`: the live OpenXR session of `tandem up --xr openxr`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct XrConfig {
    /// Input only, nothing rendered (tandem-xr --headless).
    pub headless: bool,
    /// A desktop window mirroring the left eye (tandem-xr --mirror).
    pub mirror: bool,
    /// How many controller frames may wait for the hierarchy before the oldest is dropped
    /// (tandem-xr --max-lag-frames).
    pub max_lag_frames: u64,
    /// Never drop a controller frame (tandem-xr --lossless-input).
    pub lossless_input: bool,
}

/// `[bridge]`: a session on two hosts (`tandem up --role xr|robot --peer ENDPOINT`,
/// docs/bridge.md). tandem-bridge checks these settings itself (`--check-config`): the tool
/// only passes them on.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeSection {
    /// `xr` or `robot`; absent: every process on this host, no bridge.
    #[serde(default)]
    pub role: Option<String>,
    /// The robot host's endpoint, `tls/ADDRESS:PORT`: the robot listens there, xr connects.
    #[serde(default)]
    pub peer: Option<String>,
    /// The folder of tools/dev-certs.sh's files: ca.pem and ROLE.pem, ROLE.key.
    #[serde(default = "default_certs_dir")]
    pub certs_dir: PathBuf,
    /// The services this host sends (absent: the role's, docs/bridge.md).
    #[serde(default)]
    pub send: Option<Vec<String>>,
    /// The services this host receives (absent: what the other role sends).
    #[serde(default)]
    pub receive: Option<Vec<String>>,
    /// The robot host: also publish each plan's trajectories to ROS 2 through this zenoh
    /// endpoint (docs/ros2.md).
    #[serde(default)]
    pub ros2_connect: Option<String>,
    /// The ROS 2 domain of `ros2_connect`.
    #[serde(default)]
    pub ros2_domain: Option<u32>,
    /// The ROS 2 topic of `ros2_connect`.
    #[serde(default)]
    pub ros2_topic: Option<String>,
}

fn default_certs_dir() -> PathBuf {
    PathBuf::from("tandem-certs")
}

/// `[study]`: study labels recorded in the journal (issue 24); each may be left out.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyConfig {
    /// `study.participant`.
    pub participant: Option<String>,
    /// `study.condition`.
    pub condition: Option<String>,
    /// `study.task`.
    pub task: Option<String>,
}

/// The whole configuration.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// `[session]`.
    pub session: SessionConfig,
    /// `[rates]`.
    pub rates: RatesConfig,
    /// `[hull]`.
    pub hull: HullConfig,
    /// `[planner]`.
    pub planner: PlannerConfig,
    /// `[supervisor]`.
    pub supervisor: SupervisorConfig,
    /// `[viz]`.
    pub viz: VizConfig,
    /// `[xr]`.
    pub xr: XrConfig,
    /// `[study]`.
    #[serde(default)]
    pub study: StudyConfig,
    /// `[bridge]`.
    #[serde(default)]
    pub bridge: BridgeSection,
}

fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

impl Config {
    /// The built-in defaults, with `file` (if any) over them.
    pub fn load(file: Option<&Path>) -> anyhow::Result<Config> {
        let mut table: toml::Table = DEFAULT_TOML.parse().context("the built-in configuration")?;
        if let Some(path) = file {
            let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
            let over: toml::Table = text.parse().with_context(|| format!("{} is not valid TOML", path.display()))?;
            merge(&mut table, over);
        }
        let config: Config = toml::Value::Table(table).try_into().with_context(|| match file {
            Some(p) => format!("{}: see assets/config/tandem.toml for the keys", p.display()),
            None => "the built-in configuration".to_string(),
        })?;
        anyhow::ensure!(config.rates.connect_interval_ms > 0, "rates.connect_interval_ms must be positive");
        anyhow::ensure!(config.rates.sim_state_hz > 0.0, "rates.sim_state_hz must be positive");
        anyhow::ensure!(
            config.rates.lockstep_poll_us <= 10_000,
            "rates.lockstep_poll_us is {} µs; at most 10000 (10 ms): past that, block on the wait set",
            config.rates.lockstep_poll_us
        );
        anyhow::ensure!(config.xr.max_lag_frames >= 1, "xr.max_lag_frames must be at least 1 (xr.lossless_input = true keeps every frame)");
        anyhow::ensure!((1..=2).contains(&config.hull.threads), "hull.threads must be 1 or 2, got {}", config.hull.threads);
        for (key, v) in [("member_radius_m", config.hull.member_radius_m), ("level_step_m", config.hull.level_step_m)] {
            if let Some(v) = v {
                anyhow::ensure!(v.is_finite() && v >= 0.0, "hull.{key} is {v}: a padding is a length ≥ 0 in metres (leave it out to use the scene's hull_padding_m)");
            }
        }
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_load_and_a_file_overrides_some_keys() {
        let d = Config::load(None).expect("defaults");
        assert_eq!(d.session.prefix, "tandem");
        let dir = tempfile::tempdir().expect("dir");
        let f = dir.path().join("c.toml");
        std::fs::write(&f, "[session]\nprefix = \"other\"\n").expect("write");
        let c = Config::load(Some(&f)).expect("load");
        assert_eq!(c.session.prefix, "other");
        assert_eq!(c.session.journal_dir, d.session.journal_dir);
        std::fs::write(&f, "[session]\nprefx = \"typo\"\n").expect("write");
        let e = Config::load(Some(&f)).expect_err("unknown key");
        assert!(format!("{e:#}").contains("prefx"), "{e:#}");
        assert_eq!(d.hull.threads, 2);
        std::fs::write(&f, "[hull]\nthreads = 3\n").expect("write");
        let e = Config::load(Some(&f)).expect_err("three hull threads");
        assert!(format!("{e:#}").contains("hull.threads"), "{e:#}");
    }
}
