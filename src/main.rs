//! The `mapmerge` command line: parses arguments and calls the library.

use clap::{Args, Parser, Subcommand};
use mapmerge::bench;
use mapmerge::geometry::Pose2;
use mapmerge::grid::ros;
use mapmerge::metric::{self, DistanceKind};
use mapmerge::search::Algorithm;
use mapmerge::sim::{SimulateOptions, run_simulate};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

/// Merge partial occupancy-grid maps whose relative pose is unknown (Birk & Carpin,
/// "On Map Merging"), and test the merge in a simulated rescue arena.
#[derive(Parser)]
#[command(name = "mapmerge", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Describe a ROS map (map.yaml + image): size, resolution, origin, cell counts.
    Info(InfoArgs),
    /// Compute ψ (reference and fast), ω and the overlap of map B at a given pose in map A.
    Psi(PsiArgs),
    /// Run a simulated rescue-arena scenario; write the robots' maps and the ground truth.
    Simulate(SimulateArgs),
    /// The main job: simulate a scenario (default: the built-in Fig. 6 case), merge the
    /// partial maps, score every recovered pose against the truth.
    Run(RunArgs),
    /// Reproduce the paper's Table 1 with ground truth: every strategy on every case at the
    /// same budget; prints the table and writes table.md, table.csv and ψ plots.
    Bench(BenchArgs),
    /// Turn real maps into benchmark cases: each run against a moved copy of itself and of the
    /// other runs, the move being the truth (one directory per case, read by `bench`).
    Cases(CasesArgs),
}

#[derive(Args)]
struct RunArgs {
    /// Scenario file (schema in scenarios/README.md); default: the built-in scenario.
    scenario: Option<PathBuf>,
    /// Search strategy (default: the scenario's [merge] algo, else adaptive-walk).
    #[arg(long, value_enum)]
    algo: Option<Algorithm>,
    /// Override the scenario's seed (simulation and search).
    #[arg(long)]
    seed: Option<u64>,
    /// Write a rerun recording here (view it with `rerun FILE`).
    #[arg(long)]
    rrd: Option<PathBuf>,
    /// Write the maps, pictures and report.json into this directory.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
    /// Exit with status 3 when the scenario's [expect] bounds are not met.
    #[arg(long)]
    check: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(Args)]
struct BenchArgs {
    /// Cases: scenario .toml files (simulated), truth.json files in the `simulate` format, or
    /// directories holding one (e.g. written by `mapmerge cases`). Default: the built-in
    /// scenario.
    cases: Vec<PathBuf>,
    /// Strategies: `all` or a comma-separated list (adaptive-walk,random-walk,hill-climb,
    /// annealing,brute-force,branch-and-bound).
    #[arg(long, default_value = "all")]
    algos: String,
    /// Runs per stochastic strategy and case (the paper averaged 50).
    #[arg(long, default_value_t = 50)]
    runs: usize,
    /// ψ evaluations per run (the paper's 2000).
    #[arg(long, default_value_t = 2000)]
    budget: usize,
    /// Seed of the first run; run r uses seed + r.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Cap of the per-cell distances of ψ, cells; `inf` for the paper's untruncated ψ.
    #[arg(long, default_value_t = metric::DEFAULT_TRUNCATION_CELLS)]
    truncation: f32,
    /// Write table.md, table.csv and psi_<case>.png here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(Args)]
struct CasesArgs {
    /// Directory of real runs robot0.yaml, robot1.yaml, … (e.g. ../shared/data/real/carpin).
    #[arg(long)]
    real: PathBuf,
    /// Where to write one directory per case.
    #[arg(long)]
    out: PathBuf,
    /// Seed of the random moves.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

#[derive(Args)]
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

#[derive(Args)]
struct InfoArgs {
    /// The map's YAML file (ROS map_server format).
    map: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct PsiArgs {
    /// Map A (ROS map_server YAML): the reference frame.
    a: PathBuf,
    /// Map B (ROS map_server YAML): the map that is moved.
    b: PathBuf,
    /// x of the pose of B's frame in A's frame, metres.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    x: f64,
    /// y of the pose of B's frame in A's frame, metres.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    y: f64,
    /// Rotation of the pose of B's frame in A's frame, radians (counter-clockwise).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    theta: f64,
    /// Distance used by ψ: euclidean (default) or manhattan (the paper's md).
    #[arg(long, value_enum, default_value_t = DistanceArg::Euclidean)]
    distance: DistanceArg,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum DistanceArg {
    Euclidean,
    Manhattan,
}

impl From<DistanceArg> for DistanceKind {
    fn from(d: DistanceArg) -> Self {
        match d {
            DistanceArg::Euclidean => DistanceKind::Euclidean,
            DistanceArg::Manhattan => DistanceKind::Manhattan,
        }
    }
}

type CliResult = Result<(), Box<dyn std::error::Error>>;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Info(a) => info(a),
        Command::Psi(a) => psi(a),
        Command::Simulate(a) => simulate(a),
        Command::Run(a) => return run(a),
        Command::Bench(a) => bench(a),
        Command::Cases(a) => cases(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("mapmerge: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn info(args: InfoArgs) -> CliResult {
    let grid = ros::load_map(&args.map)?;
    let c = grid.counts();
    let known = grid.known_bounds();
    if args.json {
        let v = serde_json::json!({
            "map": args.map,
            "width": grid.width(),
            "height": grid.height(),
            "resolution": grid.resolution(),
            "origin": grid.origin(),
            "free": c.free,
            "occupied": c.occupied,
            "unknown": c.unknown,
            "known_bounds": known.map(|(i0, j0, i1, j1)| [i0, j0, i1, j1]),
        });
        println!("{v}");
    } else {
        println!("map:        {}", args.map.display());
        println!(
            "size:       {} × {} cells ({:.2} m × {:.2} m)",
            grid.width(),
            grid.height(),
            grid.extent()[0],
            grid.extent()[1]
        );
        println!("resolution: {} m/cell", grid.resolution());
        println!("origin:     ({}, {}) m", grid.origin()[0], grid.origin()[1]);
        println!("free:       {}", c.free);
        println!("occupied:   {}", c.occupied);
        println!("unknown:    {}", c.unknown);
        if let Some((i0, j0, i1, j1)) = known {
            println!("known cells span columns {i0}..={i1}, rows {j0}..={j1}");
        }
    }
    Ok(())
}

fn psi(args: PsiArgs) -> CliResult {
    let a = ros::load_map(&args.a)?;
    let b = ros::load_map(&args.b)?;
    let pose = Pose2::new(args.x, args.y, args.theta);
    let report = metric::compare(&a, &b, &pose, args.distance.into())?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "pose of B in A: x = {} m, y = {} m, θ = {} rad",
            pose.x, pose.y, pose.theta
        );
        println!("ψ reference: {:.6}", report.reference.psi);
        println!("ψ fast:      {:.6}", report.fast.psi);
        println!(
            "ω:           {:.4} over {} cells known in both",
            report.reference.omega, report.reference.overlap
        );
    }
    Ok(())
}

fn simulate(args: SimulateArgs) -> CliResult {
    let report = run_simulate(&SimulateOptions {
        scenario: args.scenario,
        out: args.out,
        seed: args.seed,
        quiet: args.quiet,
    })?;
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

fn parse_algorithms(list: &str) -> Result<Vec<Algorithm>, String> {
    if list == "all" {
        return Ok(Algorithm::ALL.to_vec());
    }
    list.split(',').map(|a| a.trim().parse()).collect()
}

fn bench(args: BenchArgs) -> CliResult {
    let algorithms = parse_algorithms(&args.algos).map_err(|e| format!("--algos: {e}"))?;
    let mut cases = Vec::new();
    if args.cases.is_empty() {
        cases.extend(bench::cases_of_simulation(
            &mapmerge::scenario::Scenario::builtin_default(),
            "default",
        )?);
    }
    for c in &args.cases {
        cases.extend(bench::cases_from_path(c)?);
    }
    let options = bench::BenchOptions {
        algorithms,
        runs: args.runs,
        budget: args.budget,
        seed: args.seed,
        truncation: args.truncation,
        ..bench::BenchOptions::default()
    };
    let bar = if args.quiet || !std::io::stderr().is_terminal() {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(0)
    };
    let result = bench::run_bench(&cases, &options, &|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    println!("{}", result.markdown());
    if let Some(dir) = &args.out {
        for f in result.write(dir)? {
            eprintln!("wrote {}", f.display());
        }
    }
    Ok(())
}

fn cases(args: CasesArgs) -> CliResult {
    for case in bench::real_cases(&args.real, args.seed)? {
        let name: String = case
            .name
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        let dir = args.out.join(name);
        bench::write_case(&case, &dir)?;
        println!("{}", dir.display());
    }
    Ok(())
}

struct Progress(indicatif::ProgressBar);

impl mapmerge::sim::SimObserver for Progress {
    fn on_progress(&mut self, t: f64, total: f64) {
        self.0.set_length(total as u64);
        self.0.set_position(t as u64);
    }
}

fn run(args: RunArgs) -> ExitCode {
    let options = mapmerge::run::RunOptions {
        scenario: args.scenario,
        algorithm: args.algo,
        seed: args.seed,
        rrd: args.rrd,
        out: args.out,
    };
    let bar = if args.quiet || !std::io::stderr().is_terminal() {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(0)
    };
    let mut progress = Progress(bar);
    let report = match mapmerge::run::run(&options, &mut progress) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("mapmerge: error: {e}");
            return ExitCode::FAILURE;
        }
    };
    progress.0.finish_and_clear();
    if args.json {
        match serde_json::to_string(&report) {
            Ok(s) => println!("{s}"),
            Err(e) => {
                eprintln!("mapmerge: error: {e}");
                return ExitCode::FAILURE;
            }
        }
    } else {
        println!("{}", mapmerge::run::summary_markdown(&report));
    }
    let met = report.expectation.as_ref().is_none_or(|e| e.met);
    if args.check && !met {
        ExitCode::from(3)
    } else {
        ExitCode::SUCCESS
    }
}
