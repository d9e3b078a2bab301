//! `dexpipe-recording`: replay a recording into a running pipeline (see `rerun_tap::cli`).

fn main() -> std::process::ExitCode {
    rerun_tap::cli::main()
}
