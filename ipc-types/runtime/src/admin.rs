//! Inspection and cleanup of a run's iceoryx2 resources: the nodes and services under a
//! prefix, and removal of what dead processes left behind.

use std::path::{Path, PathBuf};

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
    /// The names of the nodes attached to it (the process names), sorted; a node whose
    /// details cannot be read is left out.
    pub node_names: Vec<String>,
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

fn node_name(state: &NodeState<Ipc>) -> Option<String> {
    let details = match state {
        NodeState::Alive(view) => view.details().clone(),
        NodeState::Dead(view) => view.details().clone(),
        NodeState::Inaccessible(_) | NodeState::Undefined(_) => None,
    };
    details.map(|d| d.name().as_str().to_string())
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
            node_names: details.dynamic_details.as_ref().map_or_else(Vec::new, |d| {
                let mut names: Vec<String> = d.nodes.iter().filter_map(node_name).collect();
                names.sort();
                names
            }),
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
/// nodes are removed from their services), then every file left that is a resource of exactly
/// this prefix ([`resource_files`]: never one of another run whose prefix starts with this
/// one). Refuses when a live node still uses the prefix, since its resources are in use.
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
    let nodes_dir = root_dir().join(NODES_DIR);
    for path in resource_files(prefix) {
        if std::fs::remove_file(&path).is_ok() {
            // A node's own directory (`nodes/<node id>/`) goes with its last file.
            if let Some(dir) = path.parent().filter(|d| d.parent() == Some(&nodes_dir)) {
                let _ = std::fs::remove_dir(dir);
            }
            report.files.push(path);
        }
    }
    Ok(report)
}

/// The prefix's node counter (`/dev/shm/<prefix>node.<version>.global_mgmt`): iceoryx2 0.10
/// creates it with the first node under a prefix and keeps it when the last one goes.
pub fn node_counter_files(prefix: &str) -> Vec<PathBuf> {
    resource_files(prefix)
        .into_iter()
        .filter(|path| path.extension().is_some_and(|e| e == "global_mgmt"))
        .collect()
}

/// Removes the prefix's node counter ([`node_counter_files`]) unless a live node is under the
/// prefix: what a short-lived tool (`dexpipe echo`) that opened the first node of a prefix
/// leaves when it goes. Best effort: a failure leaves the file, which the next run's cleanup
/// removes.
pub fn remove_unused_node_counter(prefix: &str) {
    // A listing that fails counts as in use.
    let unused = list_nodes(prefix).is_ok_and(|nodes| nodes.iter().all(|n| !n.alive));
    if unused {
        for path in node_counter_files(prefix) {
            let _ = std::fs::remove_file(path);
        }
    }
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

/// The directory of the node files under the root (iceoryx2's `global.node.directory`).
const NODES_DIR: &str = "nodes";
/// The suffix of a node's details file, `nodes/<node id>/<prefix>node.details`.
const NODE_DETAILS: &str = "node.details";

/// Every file of the run `prefix` in `/dev/shm` and, recursively, in the iceoryx2 root
/// directory: the files whose name is the prefix followed by one of the names iceoryx2 0.10
/// gives its resources ([`is_resource_name`]). A file of another run whose prefix starts with
/// this one (`qa_x_` beside `qa_`) is not one of them; neither is a name both prefixes could
/// have made (prefixes that do not end in `_`, `qa_` beside `qa_1`) while the other run has a
/// live node.
pub fn resource_files(prefix: &str) -> Vec<PathBuf> {
    fn walk(dir: &Path, recurse: bool, out: &mut Vec<(PathBuf, String)>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                if recurse {
                    walk(&path, true, out);
                }
            } else if let Some(name) = entry.file_name().to_str() {
                out.push((path, name.to_string()));
            }
        }
    }
    let mut files = Vec::new();
    walk(Path::new("/dev/shm"), false, &mut files);
    let root = root_dir();
    walk(&root, true, &mut files);
    let neighbours = live_neighbour_prefixes(prefix, &root.join(NODES_DIR));
    let mut out: Vec<PathBuf> = files
        .into_iter()
        .filter(|(_, name)| is_resource_of(name, prefix))
        .filter(|(_, name)| !neighbours.iter().any(|other| is_resource_of(name, other)))
        .map(|(path, _)| path)
        .collect();
    out.sort();
    out
}

/// True when `file_name` is `prefix` followed by an iceoryx2 resource name.
fn is_resource_of(file_name: &str, prefix: &str) -> bool {
    file_name.strip_prefix(prefix).is_some_and(is_resource_name)
}

/// The other prefixes with a live node whose files could be confused with `prefix`'s: one is
/// a string prefix of the other. Read from the node details files
/// (`nodes/<node id>/<prefix>node.details`), whose name gives the prefix exactly.
fn live_neighbour_prefixes(prefix: &str, nodes_dir: &Path) -> Vec<String> {
    let mut prefixes = std::collections::BTreeSet::new();
    let Ok(nodes) = std::fs::read_dir(nodes_dir) else {
        return Vec::new();
    };
    for node in nodes.flatten() {
        let Ok(files) = std::fs::read_dir(node.path()) else {
            continue;
        };
        for file in files.flatten() {
            if let Some(other) = file
                .file_name()
                .to_str()
                .and_then(|name| name.strip_suffix(NODE_DETAILS))
            {
                if other != prefix && (other.starts_with(prefix) || prefix.starts_with(other)) {
                    prefixes.insert(other.to_string());
                }
            }
        }
    }
    prefixes
        .into_iter()
        .filter(|other| list_nodes(other).is_ok_and(|nodes| nodes.iter().any(|node| node.alive)))
        .collect()
}

/// The length of a hash in a file name: iceoryx2 0.10's SHA-1, 40 hexadecimal digits.
const HASH_LEN: usize = 40;

/// True when `rest` (a file name less its prefix) is a name iceoryx2 0.10 gives a resource,
/// exactly (`iceoryx2::service::naming_scheme` and `config_scheme`, the node's files, and the
/// shared-memory storages of `iceoryx2-cal`, which put the hash of their type and `_` before
/// the name: `<hash>_<name>`):
/// - `<id>.dynamic`, `.event`, `.event_mgmt`, `.port_tag`, `.node_monitor`,
///   `.node_monitor_context`, `.node_monitor_owner_lock`, `.blackboard_mgmt`,
///   `.blackboard_data`: an id is a decimal number (a port, service, listener or node id);
/// - `<id>.data`, `<id>__mgmt.data`, `<id>__<segment>.data`: a port's data segments;
/// - `<sender id>_<receiver id>.connection`;
/// - `<hash>.service`, `.service_tag`, `.type_definition`: the service's hash;
/// - `node.details` (in the node's directory), `node.<major>_<minor>_<patch>.global_mgmt`
///   (the prefix's node counter).
///
/// The hashes have a fixed length and the ids no `_`, so the files of a run whose prefix is
/// this one followed by more (`qa_x_` beside `qa_`) never match.
pub fn is_resource_name(rest: &str) -> bool {
    fn id(s: &str) -> bool {
        !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit())
    }
    fn hash(s: &str) -> bool {
        s.len() == HASH_LEN && s.bytes().all(|b| b.is_ascii_hexdigit())
    }
    fn name(rest: &str) -> bool {
        let Some((stem, suffix)) = rest.split_once('.') else {
            return false;
        };
        match suffix {
            "dynamic"
            | "event"
            | "event_mgmt"
            | "port_tag"
            | "node_monitor"
            | "node_monitor_context"
            | "node_monitor_owner_lock"
            | "blackboard_mgmt"
            | "blackboard_data" => id(stem),
            "data" => match stem.split_once("__") {
                Some((port, segment)) => id(port) && (segment == "mgmt" || id(segment)),
                None => id(stem),
            },
            "connection" => stem
                .split_once('_')
                .is_some_and(|(sender, receiver)| id(sender) && id(receiver)),
            "service" | "service_tag" | "type_definition" => hash(stem),
            "details" => stem == "node",
            _ => {
                stem == "node"
                    && suffix.strip_suffix(".global_mgmt").is_some_and(|version| {
                        let parts: Vec<&str> = version.split('_').collect();
                        parts.len() == 3 && parts.iter().all(|p| id(p))
                    })
            }
        }
    }
    let typed = rest
        .get(..HASH_LEN)
        .filter(|h| hash(h))
        .and_then(|_| rest[HASH_LEN..].strip_prefix('_'));
    name(rest) || typed.is_some_and(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_names_iceoryx2_gives_its_resources_parse_exactly() {
        // As seen in a run's /dev/shm and /tmp/iceoryx2 (less the prefix).
        let hash = "0354a209029e7d094a819e2d4030ea331e6caaf0";
        for rest in [
            format!("{hash}_237684940504028968038483102091.data"),
            format!("{hash}_1029966565258803051436754078091.dynamic"),
            format!("{hash}_1109194727773084570256691693963.event_mgmt"),
            format!("{hash}_node.0_10_0.global_mgmt"),
            format!(
                "{hash}_237684940504028968038483102091_1267651052801648334351630338443.connection"
            ),
            "1109194727773084570256691693963.event".to_string(),
            "158456777823409498473648621963.port_tag".into(),
            format!("{hash}.service_tag"),
            format!("{hash}.service"),
            "node.details".into(),
            "158456777823348580774941034891.node_monitor".into(),
            "158456777823348580774941034891.node_monitor_context".into(),
            "158456777823348580774941034891.node_monitor_owner_lock".into(),
            "12__mgmt.data".into(),
            "12__3.data".into(),
        ] {
            assert!(is_resource_name(&rest), "{rest}");
        }
        for rest in [
            "",
            "dynamic",
            ".dynamic",
            "x_123.dynamic",
            "12a.data",
            "12__.data",
            "12_34_5.connection",
            "_34.connection",
            "12.unknown",
            "x_node.details",
            "x_node.0_10_0.global_mgmt",
            "node.0_10.global_mgmt",
            "x_0354a209029e7d094a819e2d4030ea331e6caaf0.service",
            "0354a209029e7d094a819e2d4030ea331e6caaf.service",
            "x_0354a209029e7d094a819e2d4030ea331e6caaf0_12.dynamic",
            "0354a209029e7d094a819e2d4030ea331e6caaf0_x_12.dynamic",
        ] {
            assert!(!is_resource_name(rest), "{rest}");
        }
    }

    #[test]
    fn a_longer_prefix_files_are_not_this_prefix_files() {
        let hash = "b9fc73e5c1f646968758453273c6c65cb372831b";
        for name in [
            format!("qa_x_{hash}_123.dynamic"),
            format!("qa_x_{hash}_12_34.connection"),
            format!("qa_x_{hash}_12.data"),
            format!("qa_x_{hash}_node.0_10_0.global_mgmt"),
            "qa_x_123.event".into(),
            format!("qa_x_{hash}.service"),
            "qa_x_node.details".into(),
            "qa_x_1.node_monitor".into(),
        ] {
            assert!(is_resource_of(&name, "qa_x_"), "{name}");
            assert!(!is_resource_of(&name, "qa_"), "{name}");
        }
        let own = format!("qa_{hash}_123.dynamic");
        assert!(is_resource_of(&own, "qa_"));
        assert!(!is_resource_of(&own, "qa_x_"));
    }
}
