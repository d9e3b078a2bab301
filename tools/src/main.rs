//! `dexpipe-tool`: parse the command line, run one command, print its JSON answer.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use dexpipe_tools::{commands, ToolError};

/// The dexpipe JSON toolbox: each command reads a JSON problem from a file argument or stdin
/// and prints a JSON answer, using the same library code as the pipeline processes.
#[derive(Parser)]
#[command(name = "dexpipe-tool", version, about, long_about = None)]
struct Cli {
    /// Pretty-print the JSON answer.
    #[arg(long, global = true)]
    pretty: bool,
    #[command(subcommand)]
    command: Command,
}

/// One variant per command, in the order of DESIGN.md's toolbox list.
#[derive(Subcommand)]
enum Command {
    /// Minimum-norm contact forces balancing a wrench inside linearised friction cones (thesis ch. 2).
    Allocate(commands::allocate::Args),
    /// Exact three-contact force-closure test on triples of boundary samples (thesis ch. 1).
    ForceClosure(commands::force_closure::Args),
    /// Shortest regrasp sequence of slides and jumps between two grasps (thesis ch. 1).
    Regrasp(commands::regrasp::Args),
    /// Threshold an image and follow every border: contours with area and moments (thesis ch. 3).
    Contours(commands::contours::Args),
    /// Contact controller parameters of Theorem 4.5.1 with every constraint checked (thesis ch. 4).
    DesignController(commands::design_controller::Args),
    /// One finger's closed loop, hybrid contact controller on the simulated plant (thesis ch. 4).
    SimulateContact(commands::simulate_contact::Args),
    /// A force-controlled planar grasp on the physical plant: held, slipping or dropped (thesis ch. 4 on the object of ch. 1).
    SimulateGrasp(commands::simulate_grasp::Args),
    /// Track a grasp along an image sequence: synthesis, translation, analysis, e_av and e_max (thesis ch. 3).
    Track(commands::track::Args),
    /// Every thesis table this project reproduces, row by row, as Markdown (REPRODUCTION.md);
    /// exits 1 when a row is outside its tolerance.
    Reproduce(commands::reproduce::Args),
}

impl Command {
    fn run(self) -> Result<serde_json::Value, ToolError> {
        #[allow(unused_imports)]
        use commands::*;
        match self {
            Command::Allocate(args) => allocate::run(args),
            Command::ForceClosure(args) => force_closure::run(args),
            Command::Regrasp(args) => regrasp::run(args),
            Command::Contours(args) => contours::run(args),
            Command::DesignController(args) => design_controller::run(args),
            Command::SimulateContact(args) => simulate_contact::run(args),
            Command::SimulateGrasp(args) => simulate_grasp::run(args),
            Command::Track(args) => track::run(args),
            Command::Reproduce(_) => Err(ToolError::Usage(
                "reproduce answers Markdown, not JSON".into(),
            )),
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Command::Reproduce(args) = cli.command {
        return match commands::reproduce::run(args) {
            Ok((text, all_within)) => {
                print!("{text}");
                if all_within {
                    ExitCode::SUCCESS
                } else {
                    eprintln!("dexpipe-tool: a row is outside its tolerance");
                    ExitCode::FAILURE
                }
            }
            Err(err) => {
                eprintln!("dexpipe-tool: {err}");
                ExitCode::from(err.exit_code() as u8)
            }
        };
    }
    match cli.command.run() {
        Ok(answer) => {
            let text = if cli.pretty {
                serde_json::to_string_pretty(&answer)
            } else {
                serde_json::to_string(&answer)
            };
            match text {
                Ok(text) => {
                    println!("{text}");
                    ExitCode::SUCCESS
                }
                Err(err) => {
                    eprintln!("dexpipe-tool: cannot encode the answer: {err}");
                    ExitCode::FAILURE
                }
            }
        }
        Err(err) => {
            eprintln!("dexpipe-tool: {err}");
            ExitCode::from(err.exit_code() as u8)
        }
    }
}
