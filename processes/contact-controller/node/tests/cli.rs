//! The `contact-controller` binary keeps the child-process contract the supervisor relies on. (This test
//! is also what makes `cargo test --workspace` build the binary for the pipeline tests.)

#[test]
fn the_binary_keeps_the_child_contract() {
    dexpipe_tests::assert_child_contract(
        env!("CARGO_BIN_EXE_contact-controller"),
        "contact-controller",
        &[],
    );
}

#[test]
fn check_rejects_bad_settings_naming_the_key() {
    dexpipe_tests::assert_check_rejects(
        env!("CARGO_BIN_EXE_contact-controller"),
        "contact-controller",
        &[],
        &[
            ("stale_limit_periods = 0\n", "stale_limit_periods"),
            (
                "stale_limit_periods = 4294967295\n",
                "processes.contact-controller.settings.stale_limit_periods: must be in 1..=1000, got 4294967295",
            ),
            (
                "[task]\nforce_rate_n_per_s = 0.0\n",
                "processes.contact-controller.settings.task.force_rate_n_per_s: must be finite and > 0",
            ),
            (
                "[task]\nhold_s = -1.0\n",
                "processes.contact-controller.settings.task.hold_s: must be finite and >= 0, got -1",
            ),
            (
                "[task]\nopen_position_m = nan\n",
                "processes.contact-controller.settings.task.open_position_m: must be finite, got NaN",
            ),
            (
                "[design]\np2 = -1.0\n",
                "processes.contact-controller.settings.design.p2",
            ),
            (
                "[hand]\ncontact_damping_ns_per_m = -1.0\n",
                "hand.contact_damping_ns_per_m",
            ),
        ],
    );
}
