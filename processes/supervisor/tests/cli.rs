//! The `dexpipe` command line. (This test is also what makes `cargo test --workspace` build
//! the binary for the pipeline tests in `tests/`.)

use std::path::Path;

use dexpipe_tests::{run_to_end, Scratch};

fn dexpipe() -> &'static Path {
    Path::new(env!("CARGO_BIN_EXE_dexpipe"))
}

#[test]
fn help_lists_every_command() {
    let (code, help, _) = run_to_end(dexpipe(), &["--help"]);
    assert_eq!(code, 0);
    for command in ["run", "topics", "echo", "status"] {
        assert!(help.contains(command), "--help lacks {command}:\n{help}");
    }
}

#[test]
fn a_missing_or_unparsable_config_exits_2_naming_the_file() {
    let scratch = Scratch::new("cli_config");
    let missing = scratch.path.join("missing.toml");
    let missing = missing.to_string_lossy();
    let (code, _, err) = run_to_end(dexpipe(), &["run", &missing, "--check"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains(&*missing), "{err}");

    let broken = scratch.write("broken.toml", "[pipeline\n");
    let broken = broken.to_string_lossy();
    let (code, _, err) = run_to_end(dexpipe(), &["run", &broken, "--check"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains(&*broken), "{err}");
}

#[test]
fn every_shipped_config_checks() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).expect("config/") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            let (code, out, err) =
                run_to_end(dexpipe(), &["run", &path.to_string_lossy(), "--check"]);
            assert_eq!(code, 0, "{}:\n{out}{err}", path.display());
            checked += 1;
        }
    }
    assert!(checked >= 3, "only {checked} configs in {}", dir.display());
}
