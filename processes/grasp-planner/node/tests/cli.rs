//! The `grasp-planner` binary keeps the child-process contract the supervisor relies on. (This test
//! is also what makes `cargo test --workspace` build the binary for the pipeline tests.)

#[test]
fn the_binary_keeps_the_child_contract() {
    dexpipe_tests::assert_child_contract(env!("CARGO_BIN_EXE_grasp-planner"), "grasp-planner", &[]);
}

#[test]
fn check_rejects_bad_settings_naming_the_key() {
    dexpipe_tests::assert_check_rejects(
        env!("CARGO_BIN_EXE_grasp-planner"),
        "grasp-planner",
        &[],
        &[
            (
                "[world.object]\nfriction_coefficient = -1.0\n",
                "world.object.friction_coefficient",
            ),
            (
                "goal = [0, 0, 5]\n",
                "processes.grasp-planner.settings.goal",
            ),
        ],
    );
}
