//! Creating a process's iceoryx2 node from a known configuration: iceoryx2's built-in defaults,
//! or the iceoryx2 config file named by [`CONFIG_ENV`]. Tandem does not use iceoryx2's own
//! search for a config file (the working directory, the user's and the system's folders), which
//! warns at every start where there is none, and would make a session depend on whichever file
//! happens to lie there. The supervisor's children inherit the variable.

use std::sync::OnceLock;

use iceoryx2::node::{Node, NodeBuilder};
use iceoryx2::prelude::{Config, FilePath, SemanticString};

use crate::port::Ipc;
use crate::service::IpcError;

/// The environment variable that names an iceoryx2 config file (TOML, iceoryx2's format) for
/// every Tandem process; unset, iceoryx2's built-in defaults are used.
pub const CONFIG_ENV: &str = "TANDEM_ICEORYX2_CONFIG";

static CONFIG: OnceLock<Result<Config, String>> = OnceLock::new();

fn load(path: Option<std::ffi::OsString>) -> Result<Config, String> {
    let Some(path) = path else { return Ok(Config::default()) };
    let shown = path.to_string_lossy().into_owned();
    let file = FilePath::new(path.as_encoded_bytes())
        .map_err(|e| format!("{CONFIG_ENV}={shown:?} is not a usable file path ({e:?})"))?;
    Config::from_file(&file).map_err(|e| {
        format!("{CONFIG_ENV}={shown:?}: cannot read it as an iceoryx2 config file ({e:?}); fix the file or unset {CONFIG_ENV} to use iceoryx2's defaults")
    })
}

/// The iceoryx2 configuration of this process (read once).
pub fn ipc_config() -> Result<&'static Config, IpcError> {
    CONFIG
        .get_or_init(|| load(std::env::var_os(CONFIG_ENV)))
        .as_ref()
        .map_err(|e| IpcError::Config(e.clone()))
}

/// Creates this process's iceoryx2 node with [`ipc_config`].
pub fn create_node() -> Result<Node<Ipc>, IpcError> {
    NodeBuilder::new().config(ipc_config()?).create::<Ipc>().map_err(|e| IpcError::other("creating the iceoryx2 node", e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_file_means_the_defaults_and_a_bad_file_is_named_in_the_error() {
        assert!(matches!(load(None), Ok(c) if c == Config::default()));
        let dir = std::env::temp_dir().join(format!("tandem-node-config-{}", std::process::id()));
        let _ = std::fs::create_dir_all(&dir);
        let bad = dir.join("bad.toml");
        let _ = std::fs::write(&bad, "this is [not an iceoryx2 config");
        let e = load(Some(bad.clone().into_os_string())).err().unwrap_or_default();
        assert!(e.contains("bad.toml") && e.contains(CONFIG_ENV), "{e}");
        let missing = load(Some(dir.join("missing.toml").into_os_string())).err().unwrap_or_default();
        assert!(missing.contains("missing.toml"), "{missing}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
