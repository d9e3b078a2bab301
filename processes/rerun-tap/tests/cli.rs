//! The `rerun-tap` binary keeps the child-process contract the supervisor relies on. (This test
//! is also what makes `cargo test --workspace` build the binary for the pipeline tests.)

#[test]
fn the_binary_keeps_the_child_contract() {
    dexpipe_tests::assert_child_contract(
        env!("CARGO_BIN_EXE_rerun-tap"),
        "rerun-tap",
        &["--record", "unused.rrd"],
    );
}

#[test]
fn check_rejects_bad_settings_naming_the_key() {
    dexpipe_tests::assert_check_rejects(
        env!("CARGO_BIN_EXE_rerun-tap"),
        "rerun-tap",
        &["--record", "unused.rrd"],
        &[
            (
                "image_rate_hz = -1.0\n",
                "processes.rerun-tap.settings.image_rate_hz",
            ),
            ("application_id = \"\"\n", "application_id"),
            ("file_batch_s = 0.0\n", "file_batch_s"),
        ],
    );
}
