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
        &[
            ("[hand]\nfingers = 4\n", "hand.fingers"),
            // Every part of the tracker's settings is named from the top of the file.
            (
                "candidates = 100000\n",
                "processes.grasp-tracker.settings.candidates: 100000 must be 8 to 80",
            ),
            (
                "[rrp]\nnum_control = 0\n",
                "processes.grasp-tracker.settings.rrp.num_control: must be in 4..=1024",
            ),
            (
                "[rrp]\nmax_iterations = 1000000\n",
                "processes.grasp-tracker.settings.rrp.max_iterations: must be in 1..=1000",
            ),
            (
                "[homography]\nwindow_fraction = nan\n",
                "processes.grasp-tracker.settings.homography.window_fraction: must be finite",
            ),
            (
                "[analysis]\nwidth_tolerance = inf\n",
                "processes.grasp-tracker.settings.analysis.width_tolerance: inf must be positive and finite",
            ),
        ],
    );
}
