//! `mapmerge bench` (the paper's Table 1 with ground truth) and `mapmerge cases` (benchmark
//! cases from real runs).

use crate::bench::{self, BenchError, BenchOptions, BenchResult};
use crate::scenario::Scenario;
use std::path::PathBuf;

/// What `mapmerge bench` is asked to do.
#[derive(Debug, Clone)]
pub struct BenchCommandOptions {
    /// Scenario files, truth files or folders holding one; empty: the built-in scenario.
    pub cases: Vec<PathBuf>,
    /// Strategies, runs, budget and ψ.
    pub bench: BenchOptions,
    /// Write `table.md`, `table.csv` and the ψ plots here.
    pub out: Option<PathBuf>,
}

/// What `mapmerge bench` produced.
#[derive(Debug)]
pub struct BenchReport {
    /// The table.
    pub result: BenchResult,
    /// The files written.
    pub written: Vec<PathBuf>,
}

/// Runs `mapmerge bench`: loads the cases, runs every strategy on each, writes the table and
/// plots if asked; `progress` is called with (runs done, runs in all).
pub fn bench(
    options: &BenchCommandOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<BenchReport, BenchError> {
    let mut cases = Vec::new();
    if options.cases.is_empty() {
        cases.extend(bench::cases_of_simulation(
            &Scenario::builtin_default(),
            "default",
        )?);
    }
    for c in &options.cases {
        cases.extend(bench::cases_from_path(c)?);
    }
    let result = bench::run_bench(&cases, &options.bench, progress)?;
    let written = match &options.out {
        Some(dir) => result.write(dir)?,
        None => Vec::new(),
    };
    Ok(BenchReport { result, written })
}

/// What `mapmerge cases` is asked to do.
#[derive(Debug, Clone)]
pub struct CasesOptions {
    /// The folder of real runs `robot0.yaml`, `robot1.yaml`, ….
    pub real: PathBuf,
    /// Where to write one folder per case.
    pub out: PathBuf,
    /// Seed of the random moves.
    pub seed: u64,
}

/// Runs `mapmerge cases`: writes one folder per case (named by [`bench::file_stem_of`]) and
/// returns the folders.
pub fn cases(options: &CasesOptions) -> Result<Vec<PathBuf>, BenchError> {
    let mut dirs = Vec::new();
    for case in bench::real_cases(&options.real, options.seed)? {
        let dir = options.out.join(bench::file_stem_of(&case.name));
        bench::write_case(&case, &dir)?;
        dirs.push(dir);
    }
    Ok(dirs)
}
