//! `mapmerge pictures`: the pictures of the documentation (`docs/img/`), made from the
//! built-in scenario (or a given one) by the same code as `mapmerge run`'s.

use super::run::{RunError, RunOptions, prepare, simulate_and_merge, write_pictures};
use crate::io::create_dir;
use crate::sim::SimObserver;
use std::path::PathBuf;

/// What `mapmerge pictures` is asked to do.
#[derive(Debug, Clone)]
pub struct PicturesOptions {
    /// Where to write the pictures (created if missing).
    pub out: PathBuf,
    /// The scenario file; `None`: the built-in default.
    pub scenario: Option<PathBuf>,
}

/// Runs `mapmerge pictures`: simulates the scenario, merges its maps and writes `arena.png`,
/// `merged.png`, `overlay.png` and `merged_over_truth.png` into `options.out` (see
/// `mapmerge::run`); returns the files written. The simulation is deterministic, so the same
/// code gives the same pictures.
pub fn pictures(
    options: &PicturesOptions,
    progress: &mut dyn SimObserver,
) -> Result<Vec<PathBuf>, RunError> {
    let run = RunOptions {
        scenario: options.scenario.clone(),
        ..RunOptions::default()
    };
    let prepared = prepare(&run)?;
    create_dir(&options.out)?;
    let job = simulate_and_merge(prepared, progress, None)?;
    write_pictures(&job.sim, &job.outcome, &options.out)
}
