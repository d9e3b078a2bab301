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
