//! Inspection and cleanup of a run's iceoryx2 resources: the nodes and services under a
//! prefix, and removal of what dead processes left behind.

use std::path::PathBuf;

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use iceoryx2::service::static_config::messaging_pattern::MessagingPattern as StaticPattern;

use crate::{config_for_prefix, Ipc, TransportError};

/// A node registered under a prefix.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    /// Node name (the process name for dexpipe processes).
    pub name: String,
    /// Owner process id.
    pub pid: i32,
    /// False when the process died without cleaning up.
    pub alive: bool,
}

/// A service registered under a prefix.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceInfo {
    /// Service name, e.g. `plant/state`.
    pub name: String,
    /// Messaging pattern: `publish-subscribe` or `event`.
    pub pattern: &'static str,
    /// Payload type name (publish-subscribe only).
    pub payload_type: String,
    /// Nodes attached to it.
    pub nodes: usize,
}

fn admin_err(what: &str, err: impl core::fmt::Debug) -> TransportError {
    TransportError::Wait {
        reason: format!("{what}: {err:?}"),
    }
}

/// Lists the nodes under `prefix`.
pub fn list_nodes(prefix: &str) -> Result<Vec<NodeInfo>, TransportError> {
    let config = config_for_prefix(prefix)?;
    let mut nodes = Vec::new();
    Node::<Ipc>::list(&config, |state| {
        let (details, alive) = match &state {
            NodeState::Alive(view) => (view.details().clone(), true),
            NodeState::Dead(view) => (view.details().clone(), false),
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => (None, false),
        };
        if let Some(details) = details {
            nodes.push(NodeInfo {
                name: details.name().as_str().to_string(),
                pid: details.process_id().value(),
                alive,
            });
        }
        CallbackProgression::Continue
    })
    .map_err(|err| admin_err("cannot list nodes", err))?;
    nodes.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(nodes)
}

/// Lists the services under `prefix`, sorted by name.
pub fn list_services(prefix: &str) -> Result<Vec<ServiceInfo>, TransportError> {
    let config = config_for_prefix(prefix)?;
    let mut services = Vec::new();
    Ipc::list(&config, |details| {
        let static_details = &details.static_details;
        let (pattern, payload_type) = match static_details.messaging_pattern() {
            StaticPattern::PublishSubscribe(ps) => (
                "publish-subscribe",
                ps.message_type_details().payload.type_name().to_string(),
            ),
            StaticPattern::Event(_) => ("event", String::new()),
            _ => ("other", String::new()),
        };
        services.push(ServiceInfo {
            name: static_details.name().as_str().to_string(),
            pattern,
            payload_type,
            nodes: details
                .dynamic_details
                .as_ref()
                .map_or(0, |d| d.nodes.len()),
        });
        CallbackProgression::Continue
    })
    .map_err(|err| admin_err("cannot list services", err))?;
    services.sort_by(|a, b| a.name.cmp(&b.name).then(a.pattern.cmp(b.pattern)));
    Ok(services)
}

/// What [`remove_stale_resources`] did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CleanupReport {
    /// Dead nodes whose resources iceoryx2 removed.
    pub dead_nodes: usize,
    /// Leftover files removed by name.
    pub files: Vec<PathBuf>,
}

/// Removes what dead processes of the run `prefix` left behind: first through iceoryx2 (dead
/// nodes are removed from their services), then any file that still carries the prefix in
/// `/dev/shm` or in the iceoryx2 root directory. Refuses when a live node still uses the
/// prefix, since its resources are in use.
pub fn remove_stale_resources(prefix: &str) -> Result<CleanupReport, TransportError> {
    let config = config_for_prefix(prefix)?;
    let mut report = CleanupReport::default();
    let mut alive = Vec::new();
    Node::<Ipc>::list(&config, |state| {
        match state {
            NodeState::Alive(view) => {
                if let Some(details) = view.details() {
                    alive.push(format!(
                        "{} (pid {})",
                        details.name().as_str(),
                        details.process_id().value()
                    ));
                }
            }
            NodeState::Dead(view) => {
                if view.try_remove_stale_resources().is_ok() {
                    report.dead_nodes += 1;
                }
            }
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|err| admin_err("cannot list nodes", err))?;
    if !alive.is_empty() {
        return Err(TransportError::Wait {
            reason: format!(
                "the prefix {prefix:?} is in use by live processes: {}",
                alive.join(", ")
            ),
        });
    }
    for path in resource_files(prefix) {
        let removed = if path.is_dir() {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
        if removed.is_ok() {
            report.files.push(path);
        }
    }
    Ok(report)
}

/// The iceoryx2 root directory (`/tmp/iceoryx2/` by default).
pub fn root_dir() -> PathBuf {
    crate::node::quiet_iceoryx2_log();
    PathBuf::from(
        Config::global_config()
            .global
            .root_path()
            .as_string()
            .to_string(),
    )
}

/// Every file or directory whose name starts with `prefix` in `/dev/shm` and, recursively, in
/// the iceoryx2 root directory.
pub fn resource_files(prefix: &str) -> Vec<PathBuf> {
    fn walk(dir: &std::path::Path, prefix: &str, recurse: bool, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            let matches = entry.file_name().to_string_lossy().starts_with(prefix);
            if matches {
                out.push(path);
            } else if recurse && path.is_dir() {
                walk(&path, prefix, true, out);
            }
        }
    }
    let mut out = Vec::new();
    walk(std::path::Path::new("/dev/shm"), prefix, false, &mut out);
    walk(&root_dir(), prefix, true, &mut out);
    out.sort();
    out
}
