//! The `grasp-tracker` binary keeps the child-process contract the supervisor relies on. (This
//! test is also what makes `cargo test --workspace` build the binary for the pipeline tests.)

#[test]
fn the_binary_keeps_the_child_contract() {
    dexpipe_tests::assert_child_contract(env!("CARGO_BIN_EXE_grasp-tracker"), "grasp-tracker", &[]);
}

#[test]
fn check_rejects_bad_settings_naming_the_key() {
    dexpipe_tests::assert_check_rejects(
        env!("CARGO_BIN_EXE_grasp-tracker"),
        "grasp-tracker",
        &[],
        &[("[hand]\nfingers = 4\n", "hand.fingers")],
    );
}
