//! `mapmerge sweep`: merge reliability as a measured rate. Generates arenas, places robots,
//! simulates, merges and scores every run; one row per merged map; success and wrong-accept
//! rates with Wilson intervals by style, overlap and robot count; resumable, shardable over
//! many machines, and joined again by `--collect`.
//!
//! A sweep folder holds `sweep.json` (its plan), `runs/<id>/` per run (`world.toml` and
//! `scenario.toml`, which `mapmerge run` replays, and `rows.json` once the run is done: a run
//! with `rows.json` is skipped when the sweep is started again), and the summary of the runs
//! done so far: `rows.csv`, `summary.md`, `summary.json`, `success-vs-overlap.png`.

pub mod plan;
pub mod summary;

use super::run::{RunOptions, prepare, simulate_and_merge};
use crate::grid::BeliefGrid;
use crate::io::{OutputError, create_dir, write_bytes};
use crate::score::PoseError;
use crate::search::Algorithm;
use crate::sim::{NoObserver, SimOutput};
use indicatif::{ProgressBar, ProgressStyle};
use plan::{MergeSettings, RunPlan, SweepPlan, place, plan_runs, scenario_toml, world_toml};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;
use summary::{MapRow, RIGHT_DEGREES, RIGHT_METRES, Summary, csv, markdown, summarise};
use thiserror::Error;

/// Errors of a sweep (a single run's failure is not one: it is listed in the summary).
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SweepError {
    /// An argument is out of range.
    #[error("{key}: {message}")]
    Argument {
        /// The option, e.g. `--shard`.
        key: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The output folder holds a sweep of other settings.
    #[error(
        "{dir}: holds a sweep with other settings ({theirs}); these are {ours}: use another --out, or the same settings to resume"
    )]
    OtherSweep {
        /// The folder.
        dir: PathBuf,
        /// Its plan.
        theirs: String,
        /// The plan asked for.
        ours: String,
    },
    /// A file of a sweep folder cannot be read.
    #[error("{file}: {message}")]
    Read {
        /// The file.
        file: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// An output could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// The plot could not be drawn.
    #[error("{file}: {message}")]
    Plot {
        /// The plot's file.
        file: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// What `mapmerge sweep` is asked to do.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// The runs: arenas, seed, styles, robots, size, duration.
    pub plan: SweepPlan,
    /// The merge's strategy (`None`: the default).
    pub algorithm: Option<Algorithm>,
    /// The merge's smallest accepted confidence (`None`: the default,
    /// [`crate::merge::DEFAULT_MIN_CONFIDENCE`]); in [0, 1].
    pub min_confidence: Option<f64>,
    /// Run only the runs `index mod n == k` of the plan: `(k, n)`, `0 ≤ k < n`.
    pub shard: Option<(usize, usize)>,
    /// The sweep folder (created if missing; resumed if it holds this sweep).
    pub out: PathBuf,
    /// No progress bar.
    pub quiet: bool,
}

/// The plan and the merge settings, as `sweep.json` records them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct SweepFile {
    plan: SweepPlan,
    algorithm: Option<String>,
    /// Left out of the file when the default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    min_confidence: Option<f64>,
}

impl SweepFile {
    /// What every run's scenario says of its merge.
    fn merge(&self) -> MergeSettings<'_> {
        MergeSettings {
            algorithm: self.algorithm.as_deref(),
            min_confidence: self.min_confidence,
        }
    }
}

/// What a sweep (or a collection) did.
#[derive(Debug, Clone, Serialize)]
pub struct SweepReport {
    /// Where the summary was written.
    pub out: PathBuf,
    /// Runs of this shard (all runs without a shard).
    pub runs: usize,
    /// Of them, found done and skipped.
    pub skipped: usize,
    /// Of them, run by this call.
    pub ran: usize,
    /// The summary of every finished run in the folder(s).
    pub summary: Summary,
    /// Wall time, seconds.
    pub seconds: f64,
}

const SWEEP_FILE: &str = "sweep.json";
const ROWS_FILE: &str = "rows.json";
const FAILURE_FILE: &str = "failure.txt";

/// Parses `K/N` (`0 ≤ K < N`).
pub fn parse_shard(text: &str) -> Result<(usize, usize), SweepError> {
    let bad = |message: String| SweepError::Argument {
        key: "--shard".into(),
        message,
    };
    let (k, n) = text
        .split_once('/')
        .ok_or_else(|| bad(format!("expected K/N such as 0/8, got {text:?}")))?;
    let parse = |s: &str| {
        s.trim()
            .parse::<usize>()
            .map_err(|_| bad(format!("expected K/N with whole numbers, got {text:?}")))
    };
    let (k, n) = (parse(k)?, parse(n)?);
    if n == 0 || k >= n {
        return Err(bad(format!("needs 0 ≤ K < N, got {k}/{n}")));
    }
    Ok((k, n))
}

/// Parses a robot count or range: `3`, `2..4` (both ends included), `2-4`.
pub fn parse_robots(text: &str) -> Result<(usize, usize), SweepError> {
    let bad = || SweepError::Argument {
        key: "--robots".into(),
        message: format!("expected a count from 2 to 8 or a range such as 2..4, got {text:?}"),
    };
    let (a, b) = text
        .split_once("..")
        .or_else(|| text.split_once('-'))
        .unwrap_or((text, text));
    let a: usize = a.trim().parse().map_err(|_| bad())?;
    let b: usize = b
        .trim_start_matches('=')
        .trim()
        .parse()
        .map_err(|_| bad())?;
    if a < 2 || b < a || b > 8 {
        return Err(bad());
    }
    Ok((a, b))
}

fn check(options: &SweepOptions) -> Result<(), SweepError> {
    let bad = |key: &str, message: String| {
        Err(SweepError::Argument {
            key: key.into(),
            message,
        })
    };
    let p = &options.plan;
    if p.arenas == 0 {
        return bad("--arenas", "must be at least 1".into());
    }
    if p.styles.is_empty() {
        return bad("--style", "needs at least one style".into());
    }
    for s in &p.styles {
        if s.parse::<crate::arena::Style>().is_err() {
            return bad(
                "--style",
                format!("expected yellow, orange or red, got {s:?}"),
            );
        }
    }
    if let Some(c) = options.min_confidence
        && !(0.0..=1.0).contains(&c)
    {
        return bad("--min-confidence", format!("expected 0 to 1, got {c}"));
    }
    if !(p.duration_s.is_finite() && p.duration_s > 0.0) {
        return bad(
            "--duration",
            format!("must be positive seconds, got {}", p.duration_s),
        );
    }
    let (lo, hi) = p.robots;
    if lo < 2 || hi < lo || hi > 8 {
        return bad(
            "--robots",
            format!("expected a range within 2..8, got {lo}..{hi}"),
        );
    }
    crate::arena::check_size(p.size).map_err(|e| SweepError::Argument {
        key: "--size".into(),
        message: e.to_string(),
    })
}

/// Runs the sweep's runs of `options.shard` that are not done yet (in parallel, one run per
/// thread), then writes the summary of every finished run in the folder.
pub fn sweep(options: &SweepOptions) -> Result<SweepReport, SweepError> {
    check(options)?;
    let t0 = Instant::now();
    let file = SweepFile {
        plan: options.plan.clone(),
        algorithm: options.algorithm.map(|a| a.to_string()),
        min_confidence: options.min_confidence,
    };
    let sweep_file = options.out.join(SWEEP_FILE);
    if sweep_file.exists() {
        let theirs: SweepFile = read_json(&sweep_file)?;
        if theirs != file {
            return Err(SweepError::OtherSweep {
                dir: options.out.clone(),
                theirs: describe(&theirs),
                ours: describe(&file),
            });
        }
    }
    create_dir(&options.out.join("runs"))?;
    let json = serde_json::to_string_pretty(&file).unwrap_or_default();
    write_bytes(&sweep_file, json.as_bytes())?;

    let runs: Vec<RunPlan> = plan_runs(&options.plan)
        .into_iter()
        .filter(|r| options.shard.is_none_or(|(k, n)| r.index % n == k))
        .collect();
    let pending: Vec<&RunPlan> = runs
        .iter()
        .filter(|r| {
            !options
                .out
                .join("runs")
                .join(&r.id)
                .join(ROWS_FILE)
                .exists()
        })
        .collect();
    let bar = progress_bar(options.quiet, pending.len());
    pending.par_iter().for_each(|run| {
        let dir = options.out.join("runs").join(&run.id);
        if let Err(message) = execute(run, &dir, file.merge()) {
            // A failed run is reported in the summary, and run again on a resume.
            let _ = create_dir(&dir)
                .and_then(|_| write_bytes(&dir.join(FAILURE_FILE), message.as_bytes()));
        }
        bar.inc(1);
    });
    bar.finish_and_clear();
    let summary = write_summary(std::slice::from_ref(&options.out), &options.out, &file)?;
    Ok(SweepReport {
        out: options.out.clone(),
        runs: runs.len(),
        skipped: runs.len() - pending.len(),
        ran: pending.len(),
        summary,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// Joins the finished runs of several sweep folders (e.g. the shards of one sweep, each
/// written by another machine) into one summary in `out`.
pub fn collect(dirs: &[PathBuf], out: &Path) -> Result<SweepReport, SweepError> {
    let t0 = Instant::now();
    if dirs.is_empty() {
        return Err(SweepError::Argument {
            key: "--collect".into(),
            message: "needs at least one sweep folder".into(),
        });
    }
    let mut plans: Vec<(PathBuf, SweepFile)> = Vec::new();
    for d in dirs {
        let f: SweepFile = read_json(&d.join(SWEEP_FILE))?;
        if let Some((first, theirs)) = plans.first()
            && theirs != &f
        {
            return Err(SweepError::OtherSweep {
                dir: d.clone(),
                theirs: describe(&f),
                ours: format!("{} in {}", describe(theirs), first.display()),
            });
        }
        plans.push((d.clone(), f));
    }
    create_dir(out)?;
    let summary = write_summary(dirs, out, &plans[0].1)?;
    let runs = plan_runs(&plans[0].1.plan).len();
    Ok(SweepReport {
        out: out.to_path_buf(),
        runs,
        skipped: 0,
        ran: 0,
        summary,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

fn describe(f: &SweepFile) -> String {
    let p = &f.plan;
    format!(
        "{} arenas × {} from seed {}, {}–{} robots, {}×{} m, {} s, algo {}, min confidence {}",
        p.arenas,
        p.styles.join("/"),
        p.seed,
        p.robots.0,
        p.robots.1,
        p.size[0],
        p.size[1],
        p.duration_s,
        f.algorithm.as_deref().unwrap_or("default"),
        f.min_confidence
            .map_or_else(|| "default".to_string(), |c| c.to_string())
    )
}

fn read_json<T: serde::de::DeserializeOwned>(file: &Path) -> Result<T, SweepError> {
    let text = std::fs::read_to_string(file).map_err(|e| SweepError::Read {
        file: file.to_path_buf(),
        message: format!("cannot read: {e}"),
    })?;
    serde_json::from_str(&text).map_err(|e| SweepError::Read {
        file: file.to_path_buf(),
        message: format!("not a sweep file: {e}"),
    })
}

fn progress_bar(quiet: bool, runs: usize) -> ProgressBar {
    let bar = super::progress::bar(quiet);
    bar.set_length(runs as u64);
    if let Ok(style) = ProgressStyle::with_template(
        "sweep {bar:40} {pos}/{len} runs [{elapsed_precise}, eta {eta_precise}]",
    ) {
        bar.set_style(style);
    }
    bar
}

/// Generates, writes, simulates, merges and scores one run; its rows land in `rows.json`.
fn execute(run: &RunPlan, dir: &Path, merge: MergeSettings<'_>) -> Result<(), String> {
    let placed = place(run)?;
    create_dir(dir).map_err(|e| e.to_string())?;
    let _ = std::fs::remove_file(dir.join(FAILURE_FILE));
    let scenario = dir.join("scenario.toml");
    write_bytes(&dir.join("world.toml"), world_toml(&placed).as_bytes())
        .and_then(|_| write_bytes(&scenario, scenario_toml(run, &placed, merge).as_bytes()))
        .map_err(|e| e.to_string())?;
    let prepared = prepare(&RunOptions {
        scenario: Some(scenario),
        ..RunOptions::default()
    })
    .map_err(|e| e.to_string())?;
    let job = simulate_and_merge(prepared, &mut NoObserver, None).map_err(|e| e.to_string())?;
    let rows = rows_of(run, &job.sim, &job.outcome, job.times);
    let json = serde_json::to_string_pretty(&rows).map_err(|e| e.to_string())?;
    write_bytes(&dir.join(ROWS_FILE), json.as_bytes()).map_err(|e| e.to_string())
}

/// One row per map but map 0.
fn rows_of(
    run: &RunPlan,
    sim: &SimOutput,
    outcome: &crate::merge::MergeOutcome,
    times: super::run::StageTimes,
) -> Vec<MapRow> {
    let maps: Vec<&BeliefGrid> = sim.robots.iter().map(|r| &r.map).collect();
    let overlaps = overlap_fractions(sim);
    (1..maps.len())
        .map(|k| {
            let m = &outcome.maps[k];
            let truth = sim.relative_truth(k);
            let centre = crate::search::cases::known_centre(maps[k]);
            let error = PoseError::at(&m.transform, &truth, centre);
            let (error_m, error_deg) = (error.translation_m, error.rotation_deg);
            let evidence = outcome.deciding_pair(k).map(|p| p.evidence);
            MapRow {
                run: run.id.clone(),
                style: run.style.clone(),
                arena_seed: run.arena_seed,
                robots: run.robots,
                spread: run.spread,
                map: k,
                overlap: overlaps[k],
                found: m.transform,
                truth,
                error_m,
                error_deg,
                right: error_m <= RIGHT_METRES && error_deg <= RIGHT_DEGREES,
                accepted: m.accepted,
                confidence: m.confidence,
                reason: m.reason.clone(),
                features: evidence.map(|e| e.features()),
                simulate_s: times.simulate_s,
                merge_s: times.merge_s,
            }
        })
        .collect()
}

/// For every robot's map, the fraction of its known cells that some other robot's map also
/// knows, both placed in the world by their true frames (on a world grid of the maps' cell
/// size).
pub fn overlap_fractions(sim: &SimOutput) -> Vec<f64> {
    let r = sim.resolution;
    let (w, h) = (sim.truth.width(), sim.truth.height());
    let known_in_world = |k: usize| -> Vec<bool> {
        let robot = &sim.robots[k];
        let mut seen = vec![false; w * h];
        let map = &robot.map;
        let frame = robot.frame_in_world.point_transform();
        for j in 0..map.height() {
            for i in 0..map.width() {
                if map.get(i, j) == 0 {
                    continue;
                }
                let p = frame.apply(map.cell_center(i, j));
                let (x, y) = ((p[0] / r).floor(), (p[1] / r).floor());
                if x >= 0.0 && y >= 0.0 && (x as usize) < w && (y as usize) < h {
                    seen[y as usize * w + x as usize] = true;
                }
            }
        }
        seen
    };
    let known: Vec<Vec<bool>> = (0..sim.robots.len()).map(known_in_world).collect();
    (0..known.len())
        .map(|k| {
            let mine = known[k].iter().filter(|&&c| c).count();
            let shared = (0..w * h)
                .filter(|&c| known[k][c] && (0..known.len()).any(|o| o != k && known[o][c]))
                .count();
            if mine == 0 {
                0.0
            } else {
                shared as f64 / mine as f64
            }
        })
        .collect()
}

/// The colour of a style's series in the plot (black for all styles together).
fn style_colour(name: &str) -> Option<[u8; 3]> {
    Some(match name {
        "yellow" => [215, 170, 0],
        "orange" => [240, 120, 20],
        "red" => [200, 30, 30],
        _ => [40, 40, 40],
    })
}

/// Reads every finished run's rows (and failures) in `dirs`, in run order, each run once.
fn read_rows(dirs: &[PathBuf]) -> Result<(Vec<MapRow>, usize, Vec<String>), SweepError> {
    let mut runs: std::collections::BTreeMap<String, Vec<MapRow>> = Default::default();
    let mut failures = std::collections::BTreeMap::new();
    for d in dirs {
        let runs_dir = d.join("runs");
        let entries = match std::fs::read_dir(&runs_dir) {
            Ok(e) => e,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => {
                return Err(SweepError::Read {
                    file: runs_dir,
                    message: format!("cannot list: {e}"),
                });
            }
        };
        for entry in entries.flatten() {
            let id = entry.file_name().to_string_lossy().into_owned();
            let rows_file = entry.path().join(ROWS_FILE);
            if rows_file.exists() {
                let rows: Vec<MapRow> = read_json(&rows_file)?;
                failures.remove(&id);
                runs.insert(id, rows);
            } else if let Ok(why) = std::fs::read_to_string(entry.path().join(FAILURE_FILE))
                && !runs.contains_key(&id)
            {
                failures.insert(id.clone(), format!("{id}: {}", why.trim()));
            }
        }
    }
    let count = runs.len();
    let mut rows: Vec<MapRow> = runs.into_values().flatten().collect();
    rows.sort_by(|a, b| {
        (a.style.as_str(), a.arena_seed, a.map).cmp(&(b.style.as_str(), b.arena_seed, b.map))
    });
    Ok((rows, count, failures.into_values().collect()))
}

/// Writes `rows.csv`, `summary.md`, `summary.json` and `success-vs-overlap.png` of every
/// finished run in `dirs` into `out`.
fn write_summary(dirs: &[PathBuf], out: &Path, file: &SweepFile) -> Result<Summary, SweepError> {
    let (rows, runs, failures) = read_rows(dirs)?;
    let summary = summarise(&rows, runs, failures);
    write_bytes(&out.join("rows.csv"), csv(&rows).as_bytes())?;
    let md = format!("# Sweep\n\n{}.\n\n{}", describe(file), markdown(&summary));
    write_bytes(&out.join("summary.md"), md.as_bytes())?;
    let json = serde_json::to_string_pretty(&summary).unwrap_or_default();
    write_bytes(&out.join("summary.json"), json.as_bytes())?;
    let plot = out.join("success-vs-overlap.png");
    let series = summary::success_by_overlap(&rows);
    let refs: Vec<crate::plot::RateSeries> = series
        .iter()
        .map(|(name, points)| (name.as_str(), style_colour(name), points.as_slice()))
        .collect();
    crate::plot::rates(
        &plot,
        "merge success (accepted at the right pose) against overlap",
        (
            "overlap: fraction of a map's known cells another map knows",
            "success rate",
        ),
        (0.0, 1.0),
        &refs,
    )
    .map_err(|message| SweepError::Plot {
        file: plot.clone(),
        message,
    })?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Options built in code get the command line's checks: a bad size or robot range is an
    /// error naming the option, before anything is written.
    #[test]
    fn bad_options_fail_naming_the_option_and_write_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("s");
        let options = |size: [f64; 2], robots: (usize, usize)| SweepOptions {
            plan: SweepPlan {
                arenas: 1,
                seed: 1,
                styles: vec!["yellow".into()],
                robots,
                size,
                duration_s: 10.0,
            },
            algorithm: None,
            min_confidence: None,
            shard: None,
            out: out.clone(),
            quiet: true,
        };
        for (o, key) in [
            (options([100.0, 10.0], (2, 3)), "--size"),
            (options([12.0, f64::NAN], (2, 3)), "--size"),
            (options([12.0, 10.0], (3, 2)), "--robots"),
            (options([12.0, 10.0], (1, 2)), "--robots"),
        ] {
            let e = sweep(&o).unwrap_err().to_string();
            assert!(e.starts_with(key), "{e}");
            assert!(!out.exists());
        }
    }
}
