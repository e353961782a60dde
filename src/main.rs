//! The `mapmerge` command line: parses arguments and calls the library.

use clap::{Args, Parser, Subcommand};
use mapmerge::sim::{SimulateOptions, run_simulate};
use std::path::PathBuf;
use std::process::ExitCode;

/// Merge partial occupancy-grid maps with unknown relative pose (Birk & Carpin).
#[derive(Debug, Parser)]
#[command(name = "mapmerge", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a simulated rescue-arena scenario and write the robots' maps and the ground truth.
    Simulate(SimulateArgs),
}

/// Arguments of `mapmerge simulate`.
#[derive(Debug, Args)]
struct SimulateArgs {
    /// Scenario file (schema in scenarios/README.md).
    scenario: PathBuf,
    /// Output directory (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Override the scenario's seed.
    #[arg(long)]
    seed: Option<u64>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

fn simulate(args: SimulateArgs) -> Result<(), String> {
    let report = run_simulate(&SimulateOptions {
        scenario: args.scenario,
        out: args.out,
        seed: args.seed,
        quiet: args.quiet,
    })
    .map_err(|e| e.to_string())?;
    if !args.quiet {
        eprintln!(
            "simulated {:.0} s (seed {}), wrote {} files",
            report.simulated_s,
            report.seed,
            report.written.len()
        );
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(args) => simulate(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("mapmerge: {e}");
            ExitCode::FAILURE
        }
    }
}
