//! `socialteach`: the command line of the socialteach system.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Exit code for input that is malformed or inconsistent.
const EXIT_BAD_INPUT: u8 = 2;

#[derive(Parser)]
#[command(
    name = "socialteach",
    version,
    about = "Teach a robot new objects through social cues"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Validate an input and print a JSON summary: an OpenPose JSON file or folder of
    /// `*_keypoints.json`, a text file of yarpOpenPose `target:o` bottles (one per line), or a
    /// session folder. Bad input exits with code 2 and one line naming file, field and problem.
    Inspect {
        /// File or folder to check.
        path: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Inspect { path } => match socialteach_formats::inspect::inspect(&path) {
            Ok(summary) => match serde_json::to_string_pretty(&summary) {
                Ok(text) => {
                    println!("{text}");
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: cannot print the summary: {e}");
                    ExitCode::FAILURE
                }
            },
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(EXIT_BAD_INPUT)
            }
        },
    }
}
