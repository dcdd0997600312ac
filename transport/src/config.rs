//! The Zenoh configuration of a process: peer mode, no multicast scouting, and listening
//! only where told (never on all interfaces by default).

use crate::error::TransportError;
use std::path::PathBuf;
use std::time::Duration;

/// How this process joins the others.
#[derive(Clone, Debug)]
pub struct NetworkOptions {
    /// A Zenoh JSON5 config file; `listen` and `connect` still apply on top of it.
    pub config_file: Option<PathBuf>,
    /// Endpoints to listen on, e.g. `tcp/127.0.0.1:7447`. Empty: listen nowhere.
    pub listen: Vec<String>,
    /// Endpoints of other machines to connect to.
    pub connect: Vec<String>,
    /// How long to wait for a peer that has not appeared.
    pub peer_timeout: Duration,
}

impl Default for NetworkOptions {
    fn default() -> Self {
        Self {
            config_file: None,
            listen: Vec::new(),
            connect: Vec::new(),
            peer_timeout: Duration::from_secs(30),
        }
    }
}

fn endpoints_json(endpoints: &[String]) -> String {
    serde_json::Value::from(endpoints.to_vec()).to_string()
}

impl NetworkOptions {
    pub(crate) fn zenoh_config(&self) -> Result<zenoh::Config, TransportError> {
        let set = |config: &mut zenoh::Config, key: &str, value: &str| {
            config
                .insert_json5(key, value)
                .map_err(|e| TransportError::Config(format!("{key}: {e}")))
        };
        let mut config = match &self.config_file {
            Some(path) => zenoh::Config::from_file(path)
                .map_err(|e| TransportError::Config(format!("{}: {e}", path.display())))?,
            None => {
                let mut config = zenoh::Config::default();
                set(&mut config, "mode", "\"peer\"")?;
                set(&mut config, "scouting/multicast/enabled", "false")?;
                set(&mut config, "scouting/gossip/enabled", "false")?;
                // Zenoh's default peer listener is every interface: listen only where told.
                set(&mut config, "listen/endpoints", "[]")?;
                // A peer started a little later is found quickly.
                set(
                    &mut config,
                    "connect/retry",
                    "{period_init_ms: 100, period_max_ms: 1000, period_increase_factor: 2}",
                )?;
                config
            }
        };
        if !self.listen.is_empty() || self.config_file.is_none() {
            set(
                &mut config,
                "listen/endpoints",
                &endpoints_json(&self.listen),
            )?;
        }
        if !self.connect.is_empty() {
            set(
                &mut config,
                "connect/endpoints",
                &endpoints_json(&self.connect),
            )?;
        }
        Ok(config)
    }
}
