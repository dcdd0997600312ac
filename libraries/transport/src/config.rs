//! The Zenoh configuration of a process: peer mode, no multicast scouting, and listening
//! only where told (never on all interfaces by default).

use crate::error::without_source_locations;
use crate::error::TransportError;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// How this process joins the others.
#[derive(Clone, Debug)]
pub struct NetworkOptions {
    /// A Zenoh JSON5/YAML config file. core3d's defaults (peer mode, no scouting, no listener)
    /// apply to every key it does not set; `listen` and `connect` apply on top of it.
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

/// The largest message (after reassembly of its fragments) Zenoh accepts on a link:
/// Zenoh's default `transport/link/rx/max_message_size`, 1 GiB, which core3d keeps (a map or
/// a frame with its masks is far smaller; a deployment may lower it in `--zenoh-config`). A
/// larger one is dropped by Zenoh. What a peer that ignores credit can make a receiver hold
/// is bounded by it: see docs/distributed.md, "What a peer can make a receiver hold".
pub const MAX_MESSAGE_SIZE: u64 = 1 << 30;

/// core3d's defaults, as (Zenoh key, JSON5 value): peer mode, no scouting, listening nowhere.
/// They apply to every process; a `--zenoh-config` file overrides only the keys it sets.
const DEFAULTS: [(&str, &str); 5] = [
    ("mode", "\"peer\""),
    ("scouting/multicast/enabled", "false"),
    ("scouting/gossip/enabled", "false"),
    // Zenoh's default peer listener is every interface: listen only where told.
    ("listen/endpoints", "[]"),
    // A peer started a little later is found quickly.
    (
        "connect/retry",
        "{period_init_ms: 100, period_max_ms: 1000, period_increase_factor: 2}",
    ),
];

/// The file's content as a tree, to tell which keys it sets explicitly.
fn file_tree(path: &Path) -> Result<serde_json::Value, TransportError> {
    let fail = |e: String| TransportError::Config(format!("{}: {e}", path.display()));
    let text = std::fs::read_to_string(path).map_err(|e| fail(e.to_string()))?;
    match path.extension().and_then(|e| e.to_str()) {
        Some("yaml") | Some("yml") => serde_yaml::from_str(&text).map_err(|e| fail(e.to_string())),
        _ => json5::from_str(&text).map_err(|e| fail(e.to_string())),
    }
}

fn sets_key(tree: &serde_json::Value, key: &str) -> bool {
    key.split('/')
        .try_fold(tree, |node, part| node.get(part))
        .is_some_and(|value| !value.is_null())
}

impl NetworkOptions {
    pub(crate) fn zenoh_config(&self) -> Result<zenoh::Config, TransportError> {
        let set = |config: &mut zenoh::Config, key: &str, value: &str| {
            config.insert_json5(key, value).map_err(|e| {
                TransportError::Config(format!(
                    "{key}: {}",
                    without_source_locations(&e.to_string())
                ))
            })
        };
        let (mut config, tree) = match &self.config_file {
            Some(path) => (
                zenoh::Config::from_file(path).map_err(|e| {
                    TransportError::Config(format!(
                        "{}: {}",
                        path.display(),
                        without_source_locations(&e.to_string())
                    ))
                })?,
                file_tree(path)?,
            ),
            None => (zenoh::Config::default(), serde_json::Value::Null),
        };
        for (key, value) in DEFAULTS {
            if !sets_key(&tree, key) {
                set(&mut config, key, value)?;
            }
        }
        if !self.listen.is_empty() {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn options_with_file(name: &str, text: &str) -> (NetworkOptions, PathBuf) {
        let dir = std::env::temp_dir().join(format!("core3d-config-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let options = NetworkOptions {
            config_file: Some(path.clone()),
            ..NetworkOptions::default()
        };
        (options, dir)
    }

    fn json(config: &zenoh::Config, key: &str) -> serde_json::Value {
        serde_json::from_str(&config.get_json(key).unwrap()).unwrap()
    }

    #[test]
    fn a_file_without_listen_or_scouting_keeps_the_safe_defaults() {
        let (options, dir) = options_with_file(
            "acl.json5",
            "{ access_control: { enabled: false, default_permission: 'deny' } }",
        );
        let config = options.zenoh_config().unwrap();
        std::fs::remove_dir_all(dir).unwrap();
        // Zenoh's own default would be tcp/[::]:0 (all interfaces) and multicast scouting on.
        assert_eq!(json(&config, "listen/endpoints"), serde_json::json!([]));
        assert_eq!(json(&config, "scouting/multicast/enabled"), false);
        assert_eq!(json(&config, "scouting/gossip/enabled"), false);
        assert_eq!(json(&config, "mode"), "peer");
        // The file's own key is kept.
        assert_eq!(json(&config, "access_control/default_permission"), "deny");
    }

    #[test]
    fn a_yaml_file_without_listen_keeps_the_safe_defaults() {
        let (options, dir) = options_with_file("other.yaml", "metadata:\n  name: test\n");
        let config = options.zenoh_config().unwrap();
        std::fs::remove_dir_all(dir).unwrap();
        assert_eq!(json(&config, "listen/endpoints"), serde_json::json!([]));
        assert_eq!(json(&config, "scouting/multicast/enabled"), false);
    }

    #[test]
    fn keys_the_file_sets_override_the_defaults_and_flags_override_the_file() {
        let (mut options, dir) = options_with_file(
            "explicit.json5",
            "{ scouting: { multicast: { enabled: true } }, \
               listen: { endpoints: ['tcp/127.0.0.1:7001'] } }",
        );
        let config = options.zenoh_config().unwrap();
        assert_eq!(json(&config, "scouting/multicast/enabled"), true);
        assert_eq!(json(&config, "scouting/gossip/enabled"), false);
        assert_eq!(
            json(&config, "listen/endpoints"),
            serde_json::json!(["tcp/127.0.0.1:7001"])
        );
        options.listen = vec!["tcp/127.0.0.1:7002".to_string()];
        let config = options.zenoh_config().unwrap();
        std::fs::remove_dir_all(dir).unwrap();
        assert_eq!(
            json(&config, "listen/endpoints"),
            serde_json::json!(["tcp/127.0.0.1:7002"])
        );
    }

    /// The bound docs/distributed.md ("What a peer can make a receiver hold") builds on:
    /// Zenoh's own limit on one reassembled message, which core3d leaves at Zenoh's default.
    #[test]
    fn the_largest_message_a_receiver_reassembles_is_zenoh_s_1_gib_default() {
        let config = NetworkOptions::default().zenoh_config().unwrap();
        assert_eq!(
            json(&config, "transport/link/rx/max_message_size"),
            serde_json::json!(MAX_MESSAGE_SIZE)
        );
        let (options, dir) = options_with_file(
            "limit.json5",
            "{ transport: { link: { rx: { max_message_size: 67108864 } } } }",
        );
        let config = options.zenoh_config().unwrap();
        std::fs::remove_dir_all(dir).unwrap();
        assert_eq!(
            json(&config, "transport/link/rx/max_message_size"),
            serde_json::json!(67108864)
        );
    }

    #[test]
    fn an_unreadable_file_names_the_file() {
        let options = NetworkOptions {
            config_file: Some(PathBuf::from("/nonexistent/zenoh.json5")),
            ..NetworkOptions::default()
        };
        let error = options.zenoh_config().unwrap_err().to_string();
        assert!(error.contains("/nonexistent/zenoh.json5"), "{error}");
    }
}
