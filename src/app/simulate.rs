//! `mapmerge simulate`: load a scenario file, run it (with a progress bar), and write the
//! maps, the ground truth and `truth.json` into a folder ([`super::simulation_files`]).

use super::progress::SimProgress;
use super::simulation_files::{OutputsError, write_outputs};
use crate::scenario::{Scenario, ScenarioError};
use crate::sim::{SimError, simulate};
use std::path::PathBuf;
use thiserror::Error;

/// Errors of the `simulate` command.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SimulateError {
    /// The scenario file is bad.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The run failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The output directory could not be created.
    #[error("cannot create output directory {path}: {source}")]
    OutDir {
        /// The directory.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// Writing the maps, the ground truth or `truth.json` failed.
    #[error(transparent)]
    Outputs(#[from] OutputsError),
    /// The output folder is locked by another run, or its lock cannot be taken.
    #[error(transparent)]
    Output(#[from] crate::io::OutputError),
}

/// Options of `mapmerge simulate`.
#[derive(Debug, Clone)]
pub struct SimulateOptions {
    /// The scenario file.
    pub scenario: PathBuf,
    /// Output directory (created if missing).
    pub out: PathBuf,
    /// Overrides the scenario's seed.
    pub seed: Option<u64>,
    /// No progress bar.
    pub quiet: bool,
}

/// What `mapmerge simulate` did.
#[derive(Debug, Clone)]
pub struct SimulateReport {
    /// Files written.
    pub written: Vec<PathBuf>,
    /// The seed used.
    pub seed: u64,
    /// Simulated seconds.
    pub simulated_s: f64,
}

/// `mapmerge simulate`: loads the scenario, runs it (with a progress bar on stderr when it is
/// a terminal and not `quiet`) and writes the outputs.
pub fn run_simulate(opts: &SimulateOptions) -> Result<SimulateReport, SimulateError> {
    let mut scenario = Scenario::load(&opts.scenario)?;
    if let Some(seed) = opts.seed {
        scenario.sim.seed = seed;
    }
    std::fs::create_dir_all(&opts.out).map_err(|source| SimulateError::OutDir {
        path: opts.out.clone(),
        source,
    })?;
    // Locked for this run until it returns: a second run writing the folder is refused.
    let _lock = crate::io::lock_folder(&opts.out)?;
    let mut progress = SimProgress::new(opts.quiet);
    let output = simulate(&scenario.sim, &mut progress)?;
    progress.finish();
    let written = write_outputs(&scenario.name, &scenario.sim.world.name, &output, &opts.out)?;
    Ok(SimulateReport {
        written,
        seed: scenario.sim.seed,
        simulated_s: scenario.end_s(),
    })
}
