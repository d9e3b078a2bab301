//! The `plant-bridge` binary keeps the child-process contract the supervisor relies on (this
//! test is also what makes `cargo test --workspace` build the binary for the pipeline tests).

#[test]
fn the_binary_keeps_the_child_contract() {
    dexpipe_tests::assert_child_contract(env!("CARGO_BIN_EXE_plant-bridge"), "plant-bridge", &[]);
}

#[test]
fn check_rejects_bad_settings_naming_the_key() {
    dexpipe_tests::assert_check_rejects(
        env!("CARGO_BIN_EXE_plant-bridge"),
        "plant-bridge",
        &[],
        &[
            ("receive_deadline_periods = 0\n", "receive_deadline_periods"),
            ("device_address = \"nowhere\"\n", "device_address"),
        ],
    );
}
