//! The `mapmerge` command line: parses arguments and calls the library.

use clap::{Args, CommandFactory, Parser, Subcommand};
use mapmerge::app;
use mapmerge::app::{SimulateOptions, run_simulate};
use mapmerge::bench;
use mapmerge::geometry::Pose2;
use mapmerge::merge::{AcceptanceOptions, MergeOptions};
use mapmerge::metric::{self, DistanceKind, PsiSettings};
use mapmerge::search::Algorithm;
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
    /// Merge ROS maps whose relative poses are unknown into the first map's frame: find each
    /// map's pose, accept or decline it, write the merged map.
    Merge(MergeArgs),
    /// The main job: simulate a scenario (default: the built-in Fig. 6 case), merge the
    /// partial maps, score every recovered pose against the truth.
    Run(RunArgs),
    /// Reproduce the paper's Table 1 with ground truth: every strategy on every case at the
    /// same budget; prints the table and writes table.md, table.csv and ψ plots.
    Bench(BenchArgs),
    /// Turn real maps into benchmark cases: each run against a moved copy of itself and of the
    /// other runs, the move being the truth (one directory per case, read by `bench`).
    Cases(CasesArgs),
    /// Evaluate the merge on cases with a known answer (folders holding a truth.json): per
    /// case the pose, its error, the decision, the confidence and the time; per family the
    /// confusion table of right and wrong matches against accepted and declined.
    Eval(EvalArgs),
    /// Build the development set of real map pairs with truth (carpin runs and Halmstad E5
    /// maps; see `mapmerge::devset`): one directory per case, index.json, e5-pairs.json/.md.
    Devset(DevsetArgs),
    /// Make the documentation's pictures (docs/img): the arena with the robots' paths, the
    /// merged map, the overlay of the merged maps and the merged map over the truth.
    Pictures(PicturesArgs),
    /// The scale benchmark: the default merge and the exact search on synthetic pairs of
    /// growing side (one map turned 37°), on 1 and 2 threads: median time, peak memory, error,
    /// the fitted exponent of time against known cells; scale.md, scale.csv and scale.png.
    Scale(ScaleArgs),
    /// Generate a RoboCup-Rescue-like arena (rooms off a corridor, doorways, clutter by style)
    /// as a world file, every free region reachable from the starts (one start per room);
    /// the same seed gives the same file on any machine.
    Arena(ArenaArgs),
    /// Merge reliability as a measured rate: generate arenas, place robots, simulate, merge
    /// and score every run; rows.csv (one row per map), summary.md/.json with success and
    /// wrong-accept rates (Wilson 95 % intervals) by style, overlap and robot count, and
    /// success-vs-overlap.png. Resumes a folder's unfinished runs; `--shard K/N` runs every
    /// N-th run; `--collect DIR...` joins the shards' folders into one summary.
    Sweep(SweepArgs),
}

#[derive(Args)]
struct ArenaArgs {
    /// Seed: the same seed, size and style give the same file.
    #[arg(long)]
    seed: u64,
    /// Width × height, metres: 12x10, 12×10, 12.5x8 (each side from 4 to 60 m).
    #[arg(long, default_value = "12x10", value_parser = parse_arena_size)]
    size: [f64; 2],
    /// Clutter: yellow (furniture), orange (slabs at odd angles, zig-zag walls), red (dense
    /// rubble).
    #[arg(long, value_enum, default_value_t = mapmerge::arena::Style::Yellow)]
    style: mapmerge::arena::Style,
    /// The world file to write.
    #[arg(long, value_name = "WORLD.toml")]
    out: PathBuf,
    /// Also write the world's truth grid as a ROS map: this YAML and `<stem>.pgm` beside it.
    #[arg(long, value_name = "MAP.yaml")]
    image: Option<PathBuf>,
    /// Resolution of the `--image` map, metres per cell.
    #[arg(long, default_value_t = 0.05, requires = "image")]
    resolution: f64,
}

/// `--size`: `WIDTHxHEIGHT` in metres.
fn parse_arena_size(s: &str) -> Result<[f64; 2], String> {
    mapmerge::arena::parse_size(s).map_err(|e| e.to_string())
}

fn arena(args: ArenaArgs) -> CliResult {
    let report = app::arena(&app::ArenaCommandOptions {
        arena: mapmerge::arena::ArenaOptions {
            seed: args.seed,
            size: args.size,
            style: args.style,
        },
        out: args.out,
        image: args.image,
        resolution: args.resolution,
    })?;
    print!("{}", report.summary());
    Ok(())
}

#[derive(Args)]
struct SweepArgs {
    /// Arenas per style.
    #[arg(long, default_value_t = 8)]
    arenas: usize,
    /// The sweep's seed: arena i of every style has seed SEED + i.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Arena styles (comma-separated): yellow, orange, red.
    #[arg(long, default_value = "yellow,orange,red", value_delimiter = ',')]
    style: Vec<String>,
    /// Robots per run: a count or a range such as 2..4 (run i takes the range's counts in turn).
    #[arg(long, default_value = "2..4")]
    robots: String,
    /// Arena size, metres (W×H or WxH).
    #[arg(long, default_value = "12x10")]
    size: String,
    /// Simulated seconds per robot.
    #[arg(long, default_value_t = 300.0, allow_hyphen_values = true)]
    duration: f64,
    /// Search strategy (default: coarse-to-fine).
    #[arg(long)]
    algo: Option<Algorithm>,
    /// Accept a match only with at least this confidence (0–1, as `merge --min-confidence`;
    /// default 0.5): the rates at a stricter or looser operating point.
    #[arg(long, value_parser = parse_probability)]
    min_confidence: Option<f64>,
    /// Run only every N-th run, starting with run K (0 ≤ K < N), e.g. a batch array's task.
    #[arg(long)]
    shard: Option<String>,
    /// The sweep folder (with --collect: where the joined summary goes; default the first
    /// folder).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Join the finished runs of these sweep folders into one summary instead of running.
    #[arg(long, num_args = 1..)]
    collect: Vec<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(Args)]
struct ScaleArgs {
    /// World sides, cells (comma-separated).
    #[arg(long, default_value = "200,400,800,1600,3200", value_delimiter = ',')]
    sides: Vec<usize>,
    /// Thread counts (comma-separated).
    #[arg(long, default_value = "1,2", value_delimiter = ',')]
    threads: Vec<usize>,
    /// Runs per pair, strategy and thread count (the median is reported).
    #[arg(long, default_value_t = 3)]
    runs: usize,
    /// Run the exact branch-and-bound only on sides up to this.
    #[arg(long, default_value_t = 400)]
    exact_max_side: usize,
    /// Write scale.md, scale.csv and scale.png here (created if missing).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Case folders (a truth.json and two maps, e.g. from `mapmerge devset`) measured beside
    /// the synthetic pairs.
    cases: Vec<PathBuf>,
}

#[derive(Args)]
struct PicturesArgs {
    /// Where to write the pictures (created if missing).
    #[arg(long, default_value = "docs/img")]
    out: PathBuf,
    /// Scenario file; default: the built-in scenario.
    scenario: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(Args)]
struct EvalArgs {
    /// Case folders (each holding a truth.json, see `mapmerge::eval`), or folders with such
    /// folders anywhere below them (e.g. the output of `mapmerge devset`).
    #[arg(required = true, value_name = "CASES")]
    cases: Vec<PathBuf>,
    /// Search strategy.
    #[arg(long, value_enum, default_value_t = mapmerge::merge::DEFAULT_ALGORITHM)]
    algo: Algorithm,
    /// Print one JSON object (every map's result and the per-family tables) instead of text.
    #[arg(long)]
    json: bool,
    /// Accept a match only with at least this confidence (0–1).
    #[arg(long, default_value_t = mapmerge::merge::DEFAULT_MIN_CONFIDENCE,
          value_parser = parse_probability)]
    min_confidence: f64,
}

#[derive(Args)]
struct DevsetArgs {
    /// The real data: a directory holding `carpin/` and `halmstad-e5/`
    /// (e.g. ../shared/data/real).
    #[arg(long)]
    data: PathBuf,
    /// Where to write the set (outside any repository: the maps must not be committed).
    #[arg(long)]
    out: PathBuf,
    /// Seed of the random moves.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Families to build, comma-separated (default: all).
    #[arg(long, value_delimiter = ',')]
    families: Vec<String>,
}

#[derive(Args)]
struct MergeArgs {
    /// The maps (ROS map_server YAML files), at least two. The first is the reference: every
    /// pose is given in its frame, and the merged map is drawn in it.
    #[arg(required = true, value_name = "MAP.yaml")]
    maps: Vec<PathBuf>,
    /// Search strategy.
    #[arg(long, value_enum, default_value_t = mapmerge::merge::DEFAULT_ALGORITHM)]
    algo: Algorithm,
    /// ψ evaluations per pairwise search (brute-force and branch-and-bound ignore it: they
    /// search their whole lattice).
    #[arg(long, default_value_t = MergeOptions::default().budget as u64,
          value_parser = clap::value_parser!(u64).range(1..))]
    budget: u64,
    /// Seed of the stochastic strategies.
    #[arg(long, default_value_t = MergeOptions::default().seed)]
    seed: u64,
    /// Write the merged map here as a ROS map: this YAML and the image `<stem>.pgm` beside it.
    #[arg(long, value_name = "MERGED.yaml")]
    out: Option<PathBuf>,
    /// Write the merged map here as a PNG, and beside it `<stem>.overlay.png`: the merged
    /// input maps placed by their found poses, each in its colour (map 0 red, then blue,
    /// green, orange, purple, … for the next accepted maps in input order).
    #[arg(long, value_name = "MERGED.png")]
    png: Option<PathBuf>,
    /// Write a rerun recording of the searches and the result here (view it with `rerun FILE`).
    #[arg(long, value_name = "FILE.rrd")]
    rrd: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Accept a match only with at least this confidence (0–1; the same meaning for every
    /// sensor: see docs/acceptance.md). Higher is stricter.
    #[arg(long, default_value_t = mapmerge::merge::DEFAULT_MIN_CONFIDENCE,
          value_parser = parse_probability)]
    min_confidence: f64,
    /// Stop each pairwise search after this many seconds: its best pose so far is used and
    /// reported as unfinished (branch-and-bound: not proven optimal, with its gap);
    /// coarse-to-fine does not stop early (its work is set by the maps' sizes).
    #[arg(long, value_name = "SECONDS", value_parser = parse_seconds)]
    time_limit: Option<f64>,
    /// Refuse a merge whose peak memory, estimated from the maps' sizes before it starts,
    /// passes this many MB (`none`: no limit).
    #[arg(long, value_name = "MB", default_value = "8000", value_parser = parse_megabytes)]
    max_memory: MaxMemory,
    /// `--algo branch-and-bound`: prove the optimum only where the default search's best pose
    /// reaches this confidence (0–1; 0 proves every pair); a pair below it is declined on that
    /// pose, in the default's time (maps that share nothing leave the exact search a flat
    /// landscape that takes minutes to hours).
    #[arg(long, default_value_t = mapmerge::merge::DEFAULT_EXACT_MIN_CONFIDENCE,
          value_parser = parse_probability)]
    exact_min_confidence: f64,
}

/// `--max-memory`: a limit in MB, or none.
#[derive(Debug, Clone, Copy)]
struct MaxMemory(Option<f64>);

/// `--max-memory`: a positive number of MB or `none`.
fn parse_megabytes(s: &str) -> Result<MaxMemory, String> {
    if s == "none" {
        return Ok(MaxMemory(None));
    }
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(MaxMemory(Some(v))),
        Ok(v) => Err(format!("{v} is not a positive number of MB")),
        Err(e) => Err(format!("{s:?} is neither a number of MB nor `none`: {e}")),
    }
}

#[derive(Args)]
struct RunArgs {
    /// Scenario file (schema in scenarios/README.md); default: the built-in scenario.
    scenario: Option<PathBuf>,
    /// Search strategy (default: the scenario's [merge] algo, else coarse-to-fine).
    #[arg(long, value_enum)]
    algo: Option<Algorithm>,
    /// Override the scenario's seed (simulation and search).
    #[arg(long)]
    seed: Option<u64>,
    /// Write the rerun recording here (view it with `rerun FILE`); default: run.rrd in the
    /// output folder.
    #[arg(long, value_name = "FILE.rrd")]
    rrd: Option<PathBuf>,
    /// Write the maps, pictures and report.json into this folder; default:
    /// mapmerge-out/<scenario>/ (the scenario file's stem, `default` for the built-in one).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Write no file: print the report only.
    #[arg(long, conflicts_with_all = ["out", "rrd"])]
    no_output: bool,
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
    /// annealing,brute-force,branch-and-bound,coarse-to-fine).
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
    /// Overlap-aware ψ: cap, cells, on cells landing where the other map knows nothing;
    /// `none` for the truncated ψ that drops cells off map 1 (eq. 2).
    #[arg(long, default_value = "3", value_parser = parse_unknown_cap)]
    unknown_cap: UnknownCap,
    /// Weight of ψ's free-space terms (the occupied ones weigh 1; 1 is the paper's ψ).
    #[arg(long, default_value_t = metric::DEFAULT_FREE_WEIGHT, value_parser = parse_weight)]
    free_weight: f64,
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
        Command::Merge(a) => merge(a),
        Command::Run(a) => return run(a),
        Command::Bench(a) => bench(a),
        Command::Cases(a) => cases(a),
        Command::Eval(a) => eval(a),
        Command::Devset(a) => devset(a),
        Command::Pictures(a) => pictures(a),
        Command::Scale(a) => scale(a),
        Command::Arena(a) => arena(a),
        Command::Sweep(a) => sweep(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("mapmerge: error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The merge options of `--algo` and `--min-confidence` over the defaults.
fn merge_options(algorithm: Algorithm, min_confidence: f64) -> MergeOptions {
    MergeOptions {
        algorithm,
        acceptance: AcceptanceOptions {
            min_confidence,
            ..AcceptanceOptions::default()
        },
        ..MergeOptions::default()
    }
}

fn eval(args: EvalArgs) -> CliResult {
    let options = app::EvalOptions {
        cases: args.cases,
        merge: merge_options(args.algo, args.min_confidence),
    };
    let json = args.json;
    let report = app::eval(&options, &mut |r| {
        if !json {
            println!("{}", app::evaluate::result_line(r));
        }
    })?;
    if json {
        println!("{}", serde_json::to_string_pretty(&report.json())?);
    } else {
        print!("{}", report.markdown());
    }
    Ok(())
}

fn info(args: InfoArgs) -> CliResult {
    let report = app::info(&args.map)?;
    if args.json {
        println!("{}", report.json());
    } else {
        print!("{}", report.text());
    }
    Ok(())
}

fn psi(args: PsiArgs) -> CliResult {
    let report = app::psi(&app::PsiOptions {
        a: args.a,
        b: args.b,
        pose: Pose2::new(args.x, args.y, args.theta),
        distance: args.distance.into(),
    })?;
    if args.json {
        println!("{}", serde_json::to_string(&report.0)?);
    } else {
        print!("{}", report.text());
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

/// `--min-confidence`: a number in [0, 1].
fn parse_probability(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .parse()
        .map_err(|e| format!("{s:?} is not a number: {e}"))?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v} is not in [0, 1]"))
    }
}

/// `--time-limit`: a positive number of seconds (at most a year).
fn parse_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 3.2e7 => Ok(v),
        Ok(v) => Err(format!(
            "{v} is not a positive number of seconds (at most 3.2e7)"
        )),
        Err(e) => Err(format!("{s:?} is not a number: {e}")),
    }
}

/// `--free-weight`: a finite number ≥ 0.
fn parse_weight(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("expected a finite weight ≥ 0, got `{s}`")),
    }
}

/// `--unknown-cap`: a number of cells, or `none`.
#[derive(Clone, Copy)]
struct UnknownCap(Option<f32>);

fn parse_unknown_cap(s: &str) -> Result<UnknownCap, String> {
    if s == "none" {
        return Ok(UnknownCap(None));
    }
    match s.parse::<f32>() {
        Ok(v) if v >= 0.0 => Ok(UnknownCap(Some(v))),
        _ => Err(format!(
            "expected a number of cells ≥ 0 or `none`, got `{s}`"
        )),
    }
}

/// `--algos`: `all` or a comma-separated list.
fn parse_algorithms(list: &str) -> Result<Vec<Algorithm>, String> {
    if list == "all" {
        return Ok(Algorithm::ALL.to_vec());
    }
    list.split(',').map(|a| a.trim().parse()).collect()
}

fn bench(args: BenchArgs) -> CliResult {
    let algorithms = parse_algorithms(&args.algos).map_err(|e| format!("--algos: {e}"))?;
    let options = app::BenchCommandOptions {
        cases: args.cases,
        bench: bench::BenchOptions {
            algorithms,
            runs: args.runs,
            budget: args.budget,
            seed: args.seed,
            psi: PsiSettings {
                truncation: args.truncation,
                unknown_cap: args.unknown_cap.0,
                free_weight: args.free_weight,
                ..PsiSettings::default()
            },
            ..bench::BenchOptions::default()
        },
        out: args.out,
    };
    let bar = app::progress::bar(args.quiet);
    let report = app::bench(&options, &|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    println!("{}", report.result.markdown());
    for f in &report.written {
        eprintln!("wrote {}", f.display());
    }
    Ok(())
}

fn scale(args: ScaleArgs) -> CliResult {
    if args.sides.iter().any(|&s| s < 50) || args.threads.contains(&0) || args.runs == 0 {
        return Err("--sides must be at least 50 cells, --threads and --runs at least 1".into());
    }
    let options = mapmerge::scale::ScaleOptions {
        sides: args.sides,
        threads: args.threads,
        runs: args.runs,
        exact_max_side: args.exact_max_side,
        cases: args.cases,
    };
    let rows = mapmerge::scale::run_scale(&options, &mut |r| {
        eprintln!(
            "{} {} {} on {} thread(s): {:.3} s",
            r.pair, r.side, r.algorithm, r.threads, r.median_seconds
        )
    })?;
    print!("{}", mapmerge::scale::table(&rows));
    if let Some(dir) = &args.out {
        for f in mapmerge::scale::write(&rows, dir)? {
            eprintln!("wrote {}", f.display());
        }
    }
    Ok(())
}

fn sweep(args: SweepArgs) -> CliResult {
    use app::sweep;
    let report = if args.collect.is_empty() {
        let options = sweep::SweepOptions {
            plan: sweep::plan::SweepPlan {
                arenas: args.arenas,
                seed: args.seed,
                styles: args.style,
                robots: sweep::parse_robots(&args.robots)?,
                size: mapmerge::arena::parse_size(&args.size)?,
                duration_s: args.duration,
            },
            algorithm: args.algo,
            min_confidence: args.min_confidence,
            shard: args.shard.as_deref().map(sweep::parse_shard).transpose()?,
            out: args
                .out
                .unwrap_or_else(|| PathBuf::from("mapmerge-out/sweep")),
            quiet: args.quiet,
        };
        sweep::sweep(&options)?
    } else {
        let out = args.out.unwrap_or_else(|| args.collect[0].clone());
        sweep::collect(&args.collect, &out)?
    };
    let s = &report.summary;
    println!(
        "{} runs ({} skipped as done, {} run, {} failed) in {:.1} s",
        report.runs, report.skipped, report.ran, s.failed_runs, report.seconds
    );
    println!("success:       {}", s.all.success.describe());
    println!("wrong accepts: {}", s.all.wrong_accept.describe());
    println!("wrote {}", report.out.join("summary.md").display());
    Ok(())
}

fn devset(args: DevsetArgs) -> CliResult {
    let options = mapmerge::devset::DevsetOptions {
        seed: args.seed,
        families: args.families,
    };
    let summary = mapmerge::devset::build(&args.data, &args.out, &options)?;
    for (family, n) in &summary.families {
        println!("{family}: {n} cases");
    }
    Ok(())
}

fn cases(args: CasesArgs) -> CliResult {
    let dirs = app::cases(&app::CasesOptions {
        real: args.real,
        out: args.out,
        seed: args.seed,
    })?;
    for dir in dirs {
        println!("{}", dir.display());
    }
    Ok(())
}

fn pictures(args: PicturesArgs) -> CliResult {
    let mut progress = app::progress::SimProgress::new(args.quiet);
    let written = app::pictures(
        &app::PicturesOptions {
            out: args.out,
            scenario: args.scenario,
        },
        &mut progress,
    )?;
    progress.finish();
    for f in written {
        println!("wrote {}", f.display());
    }
    Ok(())
}

fn run(args: RunArgs) -> ExitCode {
    let options = mapmerge::app::run::RunOptions {
        scenario: args.scenario,
        algorithm: args.algo,
        seed: args.seed,
        rrd: args.rrd,
        out: args.out,
    };
    let options = if args.no_output {
        options
    } else {
        options.with_default_outputs()
    };
    let mut progress = app::progress::SimProgress::new(args.quiet);
    let report = match mapmerge::app::run::run(&options, &mut progress) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("mapmerge: error: {e}");
            return ExitCode::FAILURE;
        }
    };
    progress.finish();
    if args.json {
        match serde_json::to_string(&report) {
            Ok(s) => println!("{s}"),
            Err(e) => {
                eprintln!("mapmerge: error: {e}");
                return ExitCode::FAILURE;
            }
        }
    } else {
        println!("{}", mapmerge::app::run::summary_markdown(&report, true));
        if let Some(dir) = &report.out {
            println!("maps, pictures and report.json in {}/", dir.display());
        }
        if let Some(rrd) = &report.recording {
            println!("recording: {0} (open it with `rerun {0}`)", rrd.display());
        }
    }
    let met = report.expectation.as_ref().is_none_or(|e| e.met);
    if args.check && !met {
        ExitCode::from(3)
    } else {
        ExitCode::SUCCESS
    }
}

fn merge(args: MergeArgs) -> CliResult {
    if args.maps.len() < 2 {
        let given: Vec<String> = args.maps.iter().map(|p| p.display().to_string()).collect();
        // A usage error, as clap reports them (exit code 2), with `merge`'s usage line.
        let mut cli = Cli::command();
        cli.build();
        cli.find_subcommand_mut("merge")
            .expect("the merge subcommand")
            .error(
                clap::error::ErrorKind::TooFewValues,
                format!(
                    "`mapmerge merge` needs at least two maps, got {} ({})",
                    given.len(),
                    given.join(", ")
                ),
            )
            .exit();
    }
    let options = app::MergeFilesOptions {
        maps: args.maps,
        merge: MergeOptions {
            budget: args.budget as usize,
            seed: args.seed,
            time_limit: args.time_limit,
            max_memory_mb: args.max_memory.0,
            exact_min_confidence: args.exact_min_confidence,
            ..merge_options(args.algo, args.min_confidence)
        },
        out: args.out,
        png: args.png,
        rrd: args.rrd,
    };
    let report = app::merge_files(&options)?;
    if args.json {
        println!("{}", report.json());
        eprint!("{}", report.unfinished_notes());
        for k in report.declined() {
            eprintln!(
                "mapmerge: map {k} ({}) was declined and not merged: {}",
                report.maps[k].display(),
                report.outcome.maps[k].reason
            );
        }
    } else {
        print!("{}", report.summary());
        for f in &report.written {
            eprintln!("wrote {}", f.display());
        }
    }
    Ok(())
}
