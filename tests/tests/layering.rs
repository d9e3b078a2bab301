//! The boundaries of ARCHITECTURE.md, kept by the dependency graph: the algorithm libraries,
//! the world description and the JSON toolbox link no IPC (neither `ipc-types` nor iceoryx2),
//! and only `rerun-tap` links the rerun SDK.

use std::path::Path;
use std::process::Command;

/// The crates that must not link the transport.
const IPC_FREE: [&str; 9] = [
    "dexpipe-world",
    "camera-ingest",
    "contour-extraction",
    "grasp-planner",
    "grasp-tracker",
    "force-allocator",
    "contact-controller",
    "plant-simulator",
    "dexpipe-tools",
];

/// The normal (non-dev, non-build) dependencies of `package`, one name per line.
fn normal_dependencies(package: &str) -> String {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."))
        .args([
            "tree",
            "--offline",
            "--locked",
            "-e",
            "normal",
            "--prefix",
            "none",
            "--format",
            "{p}",
            "-p",
            package,
        ])
        .output()
        .expect("run cargo tree");
    assert!(
        out.status.success(),
        "cargo tree -p {package}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn links(deps: &str, name: &str) -> bool {
    deps.lines()
        .any(|line| line.split_whitespace().next() == Some(name))
}

#[test]
fn algorithm_libraries_and_the_toolbox_link_no_ipc() {
    for package in IPC_FREE {
        let deps = normal_dependencies(package);
        assert!(
            links(&deps, package),
            "{package} missing from its own tree:\n{deps}"
        );
        for ipc in ["ipc-types", "iceoryx2"] {
            assert!(!links(&deps, ipc), "{package} links {ipc}:\n{deps}");
        }
    }
}

#[test]
fn the_nodes_link_the_transport_and_only_the_tap_links_rerun() {
    // The check above must be able to fail: a node does link the transport.
    let node = normal_dependencies("force-allocator-node");
    assert!(links(&node, "iceoryx2") && links(&node, "force-allocator"));
    for package in IPC_FREE
        .iter()
        .copied()
        .chain(["force-allocator-node", "dexpipe-supervisor"])
    {
        assert!(
            !links(&normal_dependencies(package), "re_sdk"),
            "{package} links the rerun SDK"
        );
    }
    assert!(links(&normal_dependencies("rerun-tap"), "re_sdk"));
}
