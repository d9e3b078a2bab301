//! The `contour-extraction` binary keeps the child-process contract the supervisor relies on. (This test
//! is also what makes `cargo test --workspace` build the binary for the pipeline tests.)

#[test]
fn the_binary_keeps_the_child_contract() {
    dexpipe_tests::assert_child_contract(
        env!("CARGO_BIN_EXE_contour-extraction"),
        "contour-extraction",
        &[],
    );
}

#[test]
fn check_rejects_bad_settings_naming_the_key() {
    dexpipe_tests::assert_check_rejects(
        env!("CARGO_BIN_EXE_contour-extraction"),
        "contour-extraction",
        &[],
        &[
            (
                "min_object_area_px2 = -1.0\n",
                "processes.contour-extraction.settings.min_object_area_px2",
            ),
            (
                "threshold = { fixed = 255 }\n",
                "processes.contour-extraction.settings.threshold.fixed",
            ),
        ],
    );
}
