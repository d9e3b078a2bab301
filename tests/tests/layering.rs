//! The boundaries of ARCHITECTURE.md, kept by the dependency graph: the algorithm libraries,
//! the world description and the JSON toolbox link no IPC (neither the contract `ipc-types`,
//! nor the runtime `dexpipe-runtime`, nor iceoryx2), only the runtime depends on iceoryx2
//! directly (the contract links none of its runtime), and only `rerun-tap` links the rerun
//! SDK, only `zenoh-bridge` links zenoh (with its TCP link alone).

use std::path::Path;
use std::process::Command;

/// The crates that must not link the transport.
const IPC_FREE: [&str; 10] = [
    "dexpipe-world",
    "camera-ingest",
    "contour-extraction",
    "grasp-planner",
    "grasp-tracker",
    "force-allocator",
    "contact-controller",
    "plant-simulator",
    "plant-bridge",
    "dexpipe-tools",
];

/// `cargo tree --offline --locked --format {p}` with `args`, in the workspace: its output.
fn cargo_tree(args: &[&str]) -> String {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."))
        .args(["tree", "--offline", "--locked", "--format", "{p}"])
        .args(args)
        .output()
        .expect("run cargo tree");
    assert!(
        out.status.success(),
        "cargo tree {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The normal (non-dev, non-build) dependencies of `package`, one name per line.
fn normal_dependencies(package: &str) -> String {
    cargo_tree(&["-e", "normal", "--prefix", "none", "-p", package])
}

/// Every workspace package with its direct dependencies (normal, build and dev), by name.
fn direct_dependencies() -> Vec<(String, Vec<String>)> {
    let out = cargo_tree(&[
        "--workspace",
        // Each package's own dependencies, not only those no earlier package listed.
        "--no-dedupe",
        "-e",
        "normal,build,dev",
        "--depth",
        "1",
        "--prefix",
        "depth",
    ]);
    let mut packages: Vec<(String, Vec<String>)> = Vec::new();
    for line in out.lines() {
        let name = |rest: &str| rest.split_whitespace().next().unwrap_or("").to_string();
        if let Some(rest) = line.strip_prefix('0') {
            packages.push((name(rest), Vec::new()));
        } else if let (Some(rest), Some((_, deps))) = (line.strip_prefix('1'), packages.last_mut())
        {
            deps.push(name(rest));
        }
    }
    packages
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
        for ipc in ["ipc-types", "dexpipe-runtime", "iceoryx2"] {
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

#[test]
fn only_the_runtime_depends_on_iceoryx2_and_the_contract_links_none_of_it() {
    let packages = direct_dependencies();
    // A node reaches iceoryx2 through the runtime.
    assert!(
        packages
            .iter()
            .any(|(package, deps)| package == "force-allocator-node"
                && deps.iter().any(|dep| dep == "dexpipe-runtime")),
        "{packages:?}"
    );
    let direct: Vec<&str> = packages
        .iter()
        .filter(|(_, deps)| deps.iter().any(|dep| dep == "iceoryx2"))
        .map(|(package, _)| package.as_str())
        .collect();
    assert_eq!(direct, ["dexpipe-runtime"], "direct users of iceoryx2");
    // The contract derives iceoryx2's ZeroCopySend from its trait crate alone.
    let contract = normal_dependencies("ipc-types");
    assert!(
        links(&contract, "iceoryx2-bb-elementary-traits"),
        "{contract}"
    );
    for runtime in ["iceoryx2", "dexpipe-runtime"] {
        assert!(
            !links(&contract, runtime),
            "ipc-types links {runtime}:\n{contract}"
        );
    }
}

#[test]
fn only_the_zenoh_bridge_links_zenoh_and_with_its_tcp_link_alone() {
    // Every package's tree, dev-dependencies included (the tests drive the bridge through its
    // binary), has no zenoh unless it is the bridge.
    let packages = direct_dependencies();
    for (package, _) in &packages {
        if package == "zenoh-bridge" {
            continue;
        }
        let deps = cargo_tree(&["-e", "normal,dev", "--prefix", "none", "-p", package]);
        assert!(!links(&deps, "zenoh"), "{package} links zenoh");
    }
    let bridge = normal_dependencies("zenoh-bridge");
    assert!(
        links(&bridge, "zenoh") && links(&bridge, "zenoh-link-tcp"),
        "{bridge}"
    );
    // No other link, no TLS, QUIC, WebSocket or shared-memory stack.
    for heavy in [
        "zenoh-link-quic",
        "zenoh-link-tls",
        "zenoh-link-ws",
        "zenoh-link-udp",
        "zenoh-link-unixsock_stream",
        "zenoh-shm",
        "rustls",
        "quinn",
        "tokio-tungstenite",
    ] {
        assert!(!links(&bridge, heavy), "zenoh-bridge links {heavy}");
    }
}
