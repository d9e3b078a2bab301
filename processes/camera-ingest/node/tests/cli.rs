//! The `camera-ingest` binary keeps the child-process contract the supervisor relies on. (This test
//! is also what makes `cargo test --workspace` build the binary for the pipeline tests.)

#[test]
fn the_binary_keeps_the_child_contract() {
    dexpipe_tests::assert_child_contract(env!("CARGO_BIN_EXE_camera-ingest"), "camera-ingest", &[]);
}

#[test]
fn check_rejects_bad_settings_naming_the_key() {
    dexpipe_tests::assert_check_rejects(
        env!("CARGO_BIN_EXE_camera-ingest"),
        "camera-ingest",
        &[],
        &[
            ("source = \"files\"\n", "processes.camera-ingest.settings.directory"),
            ("horizontal_fov_deg = 200.0\n", "horizontal_fov_deg"),
            ("[world.object]\nshape = { kind = \"mask\", path = \"no/such.png\", metres_per_pixel = 0.001 }\n", "world.object.shape"),
        ],
    );
}
