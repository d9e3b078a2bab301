//! `dexpipe-measure`'s command line (its measurements run a default pipeline for minutes and
//! are README's, not CI's): every command is documented, a wrong argument exits 2.

use dexpipe_tests::{binary, run_to_end};

#[test]
fn the_commands_are_documented_and_a_wrong_argument_exits_2() {
    let exe = binary("dexpipe-measure");
    let (code, out, err) = run_to_end(&exe, &["--help"]);
    assert_eq!(code, 0, "{out}{err}");
    for command in ["kill-to-resume", "latency", "soak"] {
        assert!(out.contains(command), "{out}");
    }
    let (code, out, err) = run_to_end(&exe, &["soak", "--seconds", "long"]);
    assert_eq!(code, 2, "{out}{err}");
    assert!(err.contains("--seconds"), "{err}");
}
