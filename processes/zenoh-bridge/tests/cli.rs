//! The `zenoh-bridge` binary keeps the child-process contract the supervisor relies on (this
//! test is also what makes `cargo test --workspace` build the binary for the pipeline tests).

#[test]
fn the_binary_keeps_the_child_contract() {
    dexpipe_tests::assert_child_contract(env!("CARGO_BIN_EXE_zenoh-bridge"), "zenoh-bridge", &[]);
}

#[test]
fn check_rejects_bad_settings_naming_the_key() {
    dexpipe_tests::assert_check_rejects(
        env!("CARGO_BIN_EXE_zenoh-bridge"),
        "zenoh-bridge",
        &[],
        &[
            (
                "export = [\"plant/state\"]\nimport = [\"plant/state\"]\n",
                "processes.zenoh-bridge.settings.import",
            ),
            (
                "connect = [\"quic/127.0.0.1:7447\"]\n",
                "processes.zenoh-bridge.settings.connect",
            ),
            (
                "export = [\"camera/frames\"]\n",
                "processes.zenoh-bridge.settings.export",
            ),
        ],
    );
}
