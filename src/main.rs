//! The `mapmerge` command line: parses arguments and calls the library.

use clap::{Args, CommandFactory, Parser, Subcommand};
use mapmerge::bench;
use mapmerge::geometry::Pose2;
use mapmerge::grid::png::{PALETTE, overlay_image, save_overlay_png, save_png};
use mapmerge::grid::{BeliefGrid, ros};
use mapmerge::io::ensure_not_input;
use mapmerge::merge::{AcceptanceOptions, MergeError, MergeOptions, MergeOutcome, merge_maps};
use mapmerge::metric::{self, DistanceKind};
use mapmerge::record::{RecordError, Recorder};
use mapmerge::search::Algorithm;
use mapmerge::simulate_cmd::{SimulateOptions, run_simulate};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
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
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("mapmerge: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn eval(args: EvalArgs) -> CliResult {
    use mapmerge::eval;
    let mut found = Vec::new();
    for path in &args.cases {
        found.extend(eval::find_cases(path)?);
    }
    let options = MergeOptions {
        algorithm: args.algo,
        acceptance: AcceptanceOptions {
            min_confidence: args.min_confidence,
            ..AcceptanceOptions::default()
        },
        ..MergeOptions::default()
    };
    let mut results = Vec::new();
    for (dir, name) in &found {
        let case = eval::load_case(dir, name)?;
        let rows = eval::evaluate(&case, &options)?;
        if !args.json {
            for r in &rows {
                let error = match (r.error_m, r.error_deg) {
                    (Some(d), Some(a)) => format!("{d:.2} m {a:.1}°"),
                    _ => "no truth".to_string(),
                };
                println!(
                    "{}#{} {} {} ({error}) confidence {:.2}, {:.2} s: {}",
                    r.case,
                    r.map,
                    if r.right { "right" } else { "wrong" },
                    if r.accepted { "accepted" } else { "declined" },
                    r.confidence,
                    r.seconds,
                    r.reason
                );
            }
        }
        results.extend(rows);
    }
    let summary = eval::summarise(&results);
    if args.json {
        let v = serde_json::json!({"results": results, "families": summary});
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", eval::markdown(&summary));
    }
    Ok(())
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

/// `--free-weight`: a finite number ≥ 0.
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
        unknown_cap: args.unknown_cap.0,
        free_weight: args.free_weight,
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

/// Names of the overlay colours of [`PALETTE`], in order.
const COLOUR_NAMES: [&str; 8] = [
    "red", "blue", "green", "orange", "purple", "brown", "pink", "teal",
];
const _: () = assert!(COLOUR_NAMES.len() == PALETTE.len());

/// The overlay PNG written beside `--png FILE`: `<stem>.overlay.png`.
fn overlay_path_for(png: &Path) -> PathBuf {
    png.with_extension("overlay.png")
}

/// Fails unless `path` can be created: its directory exists and takes a new file (checked
/// by creating and removing a temporary file there), so that a long merge does not end in
/// an unwritable output.
fn check_writable(path: &Path) -> Result<(), String> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if path.is_dir() {
        return Err(format!(
            "cannot write {}: it is a directory",
            path.display()
        ));
    }
    if path.file_name().is_none() {
        return Err(format!(
            "cannot write {}: it is not a file name",
            path.display()
        ));
    }
    if !dir.is_dir() {
        return Err(format!(
            "cannot write {}: directory {} does not exist",
            path.display(),
            dir.display()
        ));
    }
    tempfile::Builder::new()
        .prefix(".mapmerge-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .map(drop)
        .map_err(|e| {
            format!(
                "cannot write {}: directory {} is not writable ({e})",
                path.display(),
                dir.display()
            )
        })
}

/// The same file, as far as can be told before it exists.
fn same_file(a: &Path, b: &Path) -> bool {
    let canon = |p: &Path| -> PathBuf {
        if let Ok(c) = std::fs::canonicalize(p) {
            return c;
        }
        match (p.parent(), p.file_name()) {
            (Some(d), Some(n)) => {
                let d = if d.as_os_str().is_empty() {
                    Path::new(".")
                } else {
                    d
                };
                std::fs::canonicalize(d).map_or_else(|_| p.to_path_buf(), |d| d.join(n))
            }
            _ => p.to_path_buf(),
        }
    };
    canon(a) == canon(b)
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

    // Inputs: every YAML and the image it names; each load error names its file.
    let mut maps: Vec<BeliefGrid> = Vec::with_capacity(args.maps.len());
    let mut inputs: Vec<PathBuf> = Vec::new();
    for path in &args.maps {
        maps.push(ros::load_map(path)?);
        inputs.push(path.clone());
        inputs.push(ros::read_map_yaml(path)?.image);
    }
    for (path, m) in args.maps.iter().zip(&maps) {
        if m.counts().known() == 0 {
            return Err(format!(
                "{}: the map has no free and no occupied cell, nothing to match",
                path.display()
            )
            .into());
        }
    }

    // Outputs: checked before the search, so that a bad path fails at once.
    let mut outputs: Vec<(&str, PathBuf)> = Vec::new();
    if let Some(out) = &args.out {
        outputs.push(("--out", out.clone()));
        outputs.push(("--out (its image)", ros::image_path_for(out)));
    }
    if let Some(png) = &args.png {
        outputs.push(("--png", png.clone()));
        outputs.push(("--png (its overlay)", overlay_path_for(png)));
    }
    if let Some(rrd) = &args.rrd {
        outputs.push(("--rrd", rrd.clone()));
    }
    let input_refs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    for (k, (flag, path)) in outputs.iter().enumerate() {
        ensure_not_input(path, &input_refs).map_err(|e| format!("{flag}: {e}"))?;
        if let Some((other, _)) = outputs[..k].iter().find(|(_, p)| same_file(p, path)) {
            return Err(format!(
                "{flag} and {other} both name {}: give them different files",
                path.display()
            )
            .into());
        }
        check_writable(path).map_err(|e| format!("{flag}: {e}"))?;
    }

    let options = MergeOptions {
        algorithm: args.algo,
        budget: args.budget as usize,
        seed: args.seed,
        acceptance: AcceptanceOptions {
            min_confidence: args.min_confidence,
            ..AcceptanceOptions::default()
        },
        ..MergeOptions::default()
    };
    let recorder = args.rrd.as_deref().map(Recorder::create).transpose()?;
    let result = merge_and_write(&args, &maps, &options, recorder.as_ref());
    let (outcome, written) = match result {
        Ok(r) => r,
        Err(e) => {
            if let Some(r) = recorder {
                r.discard();
            }
            return Err(e);
        }
    };
    let mut written = written;
    if let Some(r) = recorder {
        if let Err(e) = record_merge(&r, &args, &maps, &outcome) {
            r.discard();
            return Err(e.into());
        }
        written.push(r.finish()?);
    }

    let declined: Vec<usize> = (0..maps.len())
        .filter(|&k| !outcome.maps[k].accepted)
        .collect();
    if args.json {
        println!("{}", merge_json(&args, &outcome, &written));
        for &k in &declined {
            eprintln!(
                "mapmerge: map {k} ({}) was declined and not merged: {}",
                args.maps[k].display(),
                outcome.maps[k].reason
            );
        }
    } else {
        print!("{}", merge_summary(&args, &outcome));
        for f in &written {
            eprintln!("wrote {}", f.display());
        }
    }
    Ok(())
}

/// Runs the merge and writes `--out` and `--png`; returns the outcome and the files written.
fn merge_and_write(
    args: &MergeArgs,
    maps: &[BeliefGrid],
    options: &MergeOptions,
    recorder: Option<&Recorder>,
) -> Result<(MergeOutcome, Vec<PathBuf>), Box<dyn std::error::Error>> {
    let outcome = match recorder {
        Some(r) => merge_maps(maps, options, Some(&mut r.merge_observer())),
        None => merge_maps(maps, options, None),
    }
    .map_err(|e| match e {
        MergeError::Map { index, source } => format!("{}: {source}", args.maps[index].display()),
        other => format!("merging: {other}"),
    })?;
    let mut written = Vec::new();
    if let Some(out) = &args.out {
        ros::save_map(&outcome.merged, out)?;
        written.push(ros::image_path_for(out));
        written.push(out.clone());
    }
    if let Some(png) = &args.png {
        save_png(&outcome.merged, png)?;
        written.push(png.clone());
        let overlay = overlay_path_for(png);
        save_overlay_png(&merged_layers(maps, &outcome), &overlay)?;
        written.push(overlay);
    }
    Ok((outcome, written))
}

/// The accepted maps and their found poses, in input order (map 0 first).
fn merged_layers<'a>(
    maps: &'a [BeliefGrid],
    outcome: &MergeOutcome,
) -> Vec<(&'a BeliefGrid, Pose2)> {
    maps.iter()
        .zip(&outcome.maps)
        .filter(|(_, m)| m.accepted)
        .map(|(g, m)| (g, m.transform))
        .collect()
}

/// Logs the result into the recording: the merged map (in map 0's frame), the overlay of the
/// merged inputs, the found poses and the text summary.
fn record_merge(
    r: &Recorder,
    args: &MergeArgs,
    maps: &[BeliefGrid],
    outcome: &MergeOutcome,
) -> Result<(), RecordError> {
    r.log_grid("result/merged", &outcome.merged, &Pose2::IDENTITY)?;
    if let Ok(img) = overlay_image(&merged_layers(maps, outcome)) {
        r.log_image("result/overlay", &img)?;
    }
    for (k, m) in outcome.maps.iter().enumerate() {
        let state = if m.accepted { "found" } else { "declined" };
        r.log_poses(
            &format!("result/poses/map{k}"),
            &[(m.transform, format!("map{k} {state}"))],
            k,
        )?;
    }
    r.log_markdown(
        "result/summary",
        &format!(
            "# mapmerge merge\n\n```text\n{}```\n",
            merge_summary(args, outcome)
        ),
    )
}

/// The `--json` object (see the README).
fn merge_json(args: &MergeArgs, outcome: &MergeOutcome, written: &[PathBuf]) -> serde_json::Value {
    let pose = |p: &Pose2| serde_json::json!({"x": p.x, "y": p.y, "theta": p.theta});
    let m = &outcome.maps;
    serde_json::json!({
        "algorithm": args.algo.name(),
        "maps": args.maps.iter().map(|p| p.to_string_lossy()).collect::<Vec<_>>(),
        "transforms": m.iter().map(|o| pose(&o.transform)).collect::<Vec<_>>(),
        "accepted": m.iter().map(|o| o.accepted).collect::<Vec<_>>(),
        "acceptance": m.iter().map(|o| o.omega).collect::<Vec<_>>(),
        "confidence": m.iter().map(|o| o.confidence).collect::<Vec<_>>(),
        "psi": m.iter().map(|o| o.psi).collect::<Vec<_>>(),
        "evaluations": outcome.evaluations,
        "seconds": outcome.seconds,
        "overlap": m.iter().map(|o| o.overlap).collect::<Vec<_>>(),
        "matched_to": m.iter().map(|o| o.matched_to).collect::<Vec<_>>(),
        "reasons": m.iter().map(|o| o.reason.as_str()).collect::<Vec<_>>(),
        "order": outcome.order,
        "budget": args.budget,
        "seed": args.seed,
        "written": written.iter().map(|p| p.to_string_lossy()).collect::<Vec<_>>(),
    })
}

/// The text report: one line per map, then what was declined.
fn merge_summary(args: &MergeArgs, outcome: &MergeOutcome) -> String {
    let n = outcome.maps.len();
    let mut s = format!(
        "{n} maps, {} (budget {}, seed {}): {} ψ evaluations in {:.2} s\n",
        args.algo, args.budget, args.seed, outcome.evaluations, outcome.seconds
    );
    let mut colour = 0;
    for (k, m) in outcome.maps.iter().enumerate() {
        let file = args.maps[k].display();
        let t = &m.transform;
        let shade = if m.accepted {
            colour += 1;
            format!(
                ", {} in the overlay",
                COLOUR_NAMES[(colour - 1) % COLOUR_NAMES.len()]
            )
        } else {
            String::new()
        };
        if k == 0 {
            s += &format!("map 0 {file}: the reference frame{shade}\n");
            continue;
        }
        let pose = format!(
            "x = {:.3} m, y = {:.3} m, θ = {:.2}° ({:.4} rad)",
            t.x,
            t.y,
            t.theta.to_degrees(),
            t.theta
        );
        if m.accepted {
            let via = m
                .matched_to
                .map_or(String::new(), |j| format!(" via map {j}"));
            s += &format!(
                "map {k} {file}: merged at {pose}{via}{shade}; ψ {:.3}; {}\n",
                m.psi, m.reason
            );
        } else {
            s += &format!(
                "map {k} {file}: DECLINED, not merged (best guess {pose}): {}\n",
                m.reason
            );
        }
    }
    let declined = outcome.maps.iter().filter(|m| !m.accepted).count();
    if declined > 0 {
        s += &format!("{declined} of {n} maps declined, left out of the merged map\n");
    } else {
        s += &format!("all {n} maps merged\n");
    }
    s
}
