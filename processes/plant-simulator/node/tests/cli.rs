//! The `plant-simulator` binary keeps the child-process contract the supervisor relies on. (This test
//! is also what makes `cargo test --workspace` build the binary for the pipeline tests.)

#[test]
fn the_binary_keeps_the_child_contract() {
    dexpipe_tests::assert_child_contract(
        env!("CARGO_BIN_EXE_plant-simulator"),
        "plant-simulator",
        &[],
    );
}

#[test]
fn check_rejects_bad_settings_naming_the_key() {
    dexpipe_tests::assert_check_rejects(
        env!("CARGO_BIN_EXE_plant-simulator"),
        "plant-simulator",
        &[],
        &[("speedup = 0.0\n", "speedup")],
    );
}
