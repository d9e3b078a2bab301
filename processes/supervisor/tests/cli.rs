//! The `dexpipe` command line. (This test is also what makes `cargo test --workspace` build
//! the binary for the pipeline tests in `tests/`.)

use std::path::Path;
use std::time::Duration;

use dexpipe_tests::{leftovers, run_to_end, unique_prefix, Scratch, Supervisor};

fn dexpipe() -> &'static Path {
    Path::new(env!("CARGO_BIN_EXE_dexpipe"))
}

#[test]
fn help_lists_every_command() {
    let (code, help, _) = run_to_end(dexpipe(), &["--help"]);
    assert_eq!(code, 0);
    for command in [
        "run",
        "topics",
        "echo",
        "status",
        "layouts",
        "replay",
        "recording-summary",
    ] {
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

/// Every shipped config passes `--check`, but `config/replay.toml`, which replays the
/// `dexpipe.rrd` of the working directory: without one its check fails, naming the file
/// (tests/tests/configs.rs checks and runs it on a recorded run).
#[test]
fn every_shipped_config_checks() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
    let empty = Scratch::new("cli_check_configs");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).expect("config/") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            let out = std::process::Command::new(dexpipe())
                .args(["run", &path.to_string_lossy(), "--check"])
                .current_dir(&empty.path)
                .output()
                .expect("dexpipe run --check");
            let (code, err) = (
                out.status.code().unwrap_or(-1),
                String::from_utf8_lossy(&out.stderr),
            );
            if path.ends_with("replay.toml") {
                assert_eq!(code, 2, "{}:\n{err}", path.display());
                assert!(
                    err.contains("replay refused its settings") && err.contains("dexpipe.rrd"),
                    "{err}"
                );
            } else {
                assert_eq!(code, 0, "{}:\n{err}", path.display());
            }
            checked += 1;
        }
    }
    assert!(checked >= 3, "only {checked} configs in {}", dir.display());
}

#[test]
fn times_too_long_to_represent_do_not_panic_a_run() {
    // Every value passes the configuration's checks (finite, positive) and is past what a
    // Duration holds: they mean never. The source finishes at once, which ends the run; the
    // other child runs until its SIGTERM, which it gets without a grace period to run out.
    let scratch = Scratch::new("cli_huge_times");
    let prefix = unique_prefix("cli_huge_times");
    let config = scratch.write(
        "huge.toml",
        r#"
[pipeline]
name = "huge-times"
duration_s = 1e300
startup_timeout_s = 1e300
heartbeat_timeout_s = 1e300
grace_period_s = 1e300
[processes.source]
binary = "true"
source = true
crash_loop_backoff_s = 1e300
crash_loop_backoff_max_s = 1e300
crash_loop_window_s = 1e300
[processes.waiter]
binary = "sh"
args = ["-c", "for a in \"$0\" \"$@\"; do [ \"$a\" = --check ] && exit 0; done; exec sleep 1000"]
crash_loop_backoff_s = 1e300
crash_loop_backoff_max_s = 1e300
crash_loop_window_s = 1e300
"#,
    );
    let logs = scratch.path.join("logs");
    let mut sup = Supervisor::start(&[
        "run",
        &config.to_string_lossy(),
        "--duration",
        "1e20",
        "--prefix",
        &prefix,
        "--log-dir",
        &logs.to_string_lossy(),
    ]);
    let code = sup.wait_exit(Duration::from_secs(60));
    let out = sup.output();
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("stopping: every source finished"), "{out}");
    assert!(out.contains("stopped:  waiter"), "{out}");
    assert!(!out.contains("panicked"), "{out}");
    assert!(leftovers(&prefix).is_empty(), "{:?}", leftovers(&prefix));
}
