//! The scale benchmark (`mapmerge scale`, and `cargo bench --bench scale` for the times
//! alone): the default merge and the exact branch-and-bound on pairs of growing size, one map
//! turned by an arbitrary angle, on 1 and on more threads; per pair the median wall time,
//! the peak resident memory and the error against the truth, the exponent of time against
//! known cells fitted on a log-log scale, a table and a log-log plot.
//!
//! The pairs ([`synthetic_pair`]) are two overlapping views of one [`crate::synthetic::rooms`]
//! world of `side × side` 5 cm cells: map 1 its lower-left 80 % × 80 %, map 2 its upper-right
//! 80 % × 80 % turned by 37° and shifted (64 % of each view shared); every cell of a view is
//! known. [`padded_pair`] is the same pair with map 2 on a canvas of unknown cells four times
//! its area: what a merge costs must not depend on it.

use crate::geometry::Pose2;
use crate::grid::BeliefGrid;
use crate::io::{OutputError, create_dir, write_bytes};
use crate::merge::{MergeError, MergeOptions, merge_maps};
use crate::search::Algorithm;
use crate::search::cases::{PairCase, views};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;
use thiserror::Error;

/// The seed of the benchmark's worlds.
pub const WORLD_SEED: u64 = 7;

/// The pair of side `side` (cells): see the module docs. The truth is map 2's pose in map 1.
pub fn synthetic_pair(side: usize) -> PairCase {
    let world = crate::synthetic::rooms(side, side, 0.05, WORLD_SEED);
    let (lo, hi) = (side / 5, side * 4 / 5);
    views(
        &world,
        [0, 0, hi, hi],
        [lo, lo, side, side],
        37f64.to_radians(),
        [side as f64 * 0.013, -(side as f64) * 0.021],
    )
}

/// [`synthetic_pair`] with map 2 in the middle of a canvas of unknown cells twice as wide and
/// high (the same known cells, four times the canvas).
pub fn padded_pair(side: usize) -> PairCase {
    let mut case = synthetic_pair(side);
    let margin = case.m2.width().max(case.m2.height()) / 2;
    case.m2 = crate::synthetic::padded(&case.m2, margin);
    case
}

/// What `mapmerge scale` measures.
#[derive(Debug, Clone, PartialEq)]
pub struct ScaleOptions {
    /// World sides, cells.
    pub sides: Vec<usize>,
    /// Thread counts (each run in its own rayon pool).
    pub threads: Vec<usize>,
    /// Runs per pair, strategy and thread count (the median is reported).
    pub runs: usize,
    /// The exact branch-and-bound runs only on sides up to this (and on the cases only when
    /// their larger map's side is within it).
    pub exact_max_side: usize,
    /// Case folders ([`crate::eval::load_case`]: a `truth.json` and the two maps it names)
    /// measured beside the synthetic pairs, named by their folders.
    pub cases: Vec<PathBuf>,
}

impl Default for ScaleOptions {
    fn default() -> Self {
        ScaleOptions {
            sides: vec![200, 400, 800, 1600, 3200],
            threads: vec![1, 2],
            runs: 3,
            exact_max_side: 400,
            cases: Vec::new(),
        }
    }
}

/// One measured pair, strategy and thread count.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScaleRow {
    /// `synthetic` or `padded` (or the name of a real pair).
    pub pair: String,
    /// The world's side, cells.
    pub side: usize,
    /// Known cells of both maps.
    pub known_cells: usize,
    /// Cells of both maps' canvases.
    pub canvas_cells: usize,
    /// The strategy.
    pub algorithm: String,
    /// Threads.
    pub threads: usize,
    /// Median wall time of the merge, seconds.
    pub median_seconds: f64,
    /// Peak resident memory of the process during the merge (inputs included), MB; `None`
    /// where the system does not report it.
    pub peak_mb: Option<f64>,
    /// Error of the found pose: translation of map 2's known centre, cells, and rotation,
    /// degrees.
    pub error: [f64; 2],
    /// Whether the merge accepted the match.
    pub accepted: bool,
}

/// Why the scale benchmark failed.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ScaleError {
    /// A merge failed.
    #[error("merging the {pair} pair of side {side}: {source}")]
    Merge {
        /// The pair.
        pair: String,
        /// Its side.
        side: usize,
        /// Why.
        source: MergeError,
    },
    /// A thread pool could not be built.
    #[error("a pool of {threads} threads: {message}")]
    Threads {
        /// Threads asked for.
        threads: usize,
        /// Why.
        message: String,
    },
    /// A case could not be read, or does not hold two maps with a truth for the second.
    #[error("{}: {message}", .dir.display())]
    Case {
        /// The case folder.
        dir: PathBuf,
        /// Why.
        message: String,
    },
    /// An output could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// The plot could not be drawn.
    #[error("{}: {message}", .path.display())]
    Plot {
        /// The plot's file.
        path: PathBuf,
        /// Why.
        message: String,
    },
}

/// Resets the process's peak resident memory (Linux: `/proc/self/clear_refs`); whether it could.
fn reset_peak_memory() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// The process's peak resident memory since the last reset, MB (Linux: `VmHWM`).
fn peak_memory_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// Merges `case` `runs` times with `algorithm` on `threads` threads: the row.
pub fn measure(
    (pair, side): (&str, usize),
    case: &PairCase,
    algorithm: Algorithm,
    threads: usize,
    runs: usize,
) -> Result<ScaleRow, ScaleError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| ScaleError::Threads {
            threads,
            message: e.to_string(),
        })?;
    let options = MergeOptions {
        algorithm,
        ..MergeOptions::default()
    };
    let maps = [case.m1.clone(), case.m2.clone()];
    let mut seconds = Vec::with_capacity(runs.max(1));
    let (mut peak, mut last) = (None, None);
    for _ in 0..runs.max(1) {
        let measured = reset_peak_memory();
        let t0 = Instant::now();
        let outcome = pool
            .install(|| merge_maps(&maps, &options, None))
            .map_err(|source| ScaleError::Merge {
                pair: pair.to_string(),
                side,
                source,
            })?;
        seconds.push(t0.elapsed().as_secs_f64());
        if measured {
            peak = peak_memory_mb().map(|p| peak.map_or(p, |q: f64| q.max(p)));
        }
        last = Some(outcome.maps[1].clone());
    }
    let found = last.expect("at least one run");
    let known = |m: &BeliefGrid| m.counts().known();
    let canvas = |m: &BeliefGrid| m.width() * m.height();
    Ok(ScaleRow {
        pair: pair.to_string(),
        side,
        known_cells: known(&case.m1) + known(&case.m2),
        canvas_cells: canvas(&case.m1) + canvas(&case.m2),
        algorithm: algorithm.name().to_string(),
        threads,
        median_seconds: crate::score::median(&seconds).expect("at least one run"),
        peak_mb: peak,
        error: pose_error(case, &found.transform),
        accepted: found.accepted,
    })
}

/// The error of `found` against the case's truth: map 2's known centre's displacement, cells,
/// and the rotation, degrees.
fn pose_error(case: &PairCase, found: &Pose2) -> [f64; 2] {
    let c = crate::search::cases::known_centre(&case.m2);
    [
        found.distance_at(&case.truth, c) / case.m2.resolution(),
        found.rotation_distance(&case.truth).to_degrees(),
    ]
}

/// Runs the benchmark: every side of [`synthetic_pair`] with the default merge and (up to
/// [`ScaleOptions::exact_max_side`]) the exact search, the largest side's [`padded_pair`]
/// with the default, each on every thread count; `progress` gets each row as it is measured.
pub fn run_scale(
    options: &ScaleOptions,
    progress: &mut dyn FnMut(&ScaleRow),
) -> Result<Vec<ScaleRow>, ScaleError> {
    // Every case is read before anything is measured: a bad folder fails at once.
    let cases: Vec<(String, PairCase)> = options
        .cases
        .iter()
        .map(|dir| read_case(dir))
        .collect::<Result<_, _>>()?;
    let mut rows = Vec::new();
    let mut push = |row: ScaleRow, rows: &mut Vec<ScaleRow>| {
        progress(&row);
        rows.push(row);
    };
    for &side in &options.sides {
        let case = synthetic_pair(side);
        for &threads in &options.threads {
            let row = measure(
                ("synthetic", side),
                &case,
                Algorithm::CoarseToFine,
                threads,
                options.runs,
            )?;
            push(row, &mut rows);
            if side <= options.exact_max_side {
                let row = measure(
                    ("synthetic", side),
                    &case,
                    Algorithm::BranchAndBound,
                    threads,
                    options.runs,
                )?;
                push(row, &mut rows);
            }
        }
    }
    for (name, case) in &cases {
        let side = case
            .m1
            .width()
            .max(case.m1.height())
            .max(case.m2.width())
            .max(case.m2.height());
        for &threads in &options.threads {
            let mut algorithms = vec![Algorithm::CoarseToFine];
            if side <= options.exact_max_side {
                algorithms.push(Algorithm::BranchAndBound);
            }
            for algorithm in algorithms {
                let row = measure((name, side), case, algorithm, threads, options.runs)?;
                push(row, &mut rows);
            }
        }
    }
    if let Some(&side) = options.sides.iter().max() {
        let case = padded_pair(side);
        for &threads in &options.threads {
            let row = measure(
                ("padded", side),
                &case,
                Algorithm::CoarseToFine,
                threads,
                options.runs,
            )?;
            push(row, &mut rows);
        }
    }
    Ok(rows)
}

/// The pair of a case folder, named `family/case` by its last two path components.
fn read_case(dir: &Path) -> Result<(String, PairCase), ScaleError> {
    let name: Vec<String> = dir
        .components()
        .rev()
        .take(2)
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    let name = name.into_iter().rev().collect::<Vec<_>>().join("/");
    let bad = |message: String| ScaleError::Case {
        dir: dir.to_path_buf(),
        message,
    };
    let case = crate::eval::load_case(dir, &name).map_err(|e| bad(e.to_string()))?;
    match (case.maps.as_slice(), case.truth.get(1)) {
        ([m1, m2], Some(Some(truth))) => Ok((
            name,
            PairCase {
                m1: m1.clone(),
                m2: m2.clone(),
                truth: *truth,
            },
        )),
        _ => Err(bad(
            "expected two maps and a truth for the second (a pair that must merge)".into(),
        )),
    }
}

/// The series of the synthetic rows: one per strategy and thread count, in the order they
/// first appear, each with its rows in order.
fn synthetic_series(rows: &[ScaleRow]) -> Vec<((&str, usize), Vec<&ScaleRow>)> {
    let mut series: Vec<((&str, usize), Vec<&ScaleRow>)> = Vec::new();
    for r in rows.iter().filter(|r| r.pair == "synthetic") {
        let key = (r.algorithm.as_str(), r.threads);
        match series.iter_mut().find(|s| s.0 == key) {
            Some(s) => s.1.push(r),
            None => series.push((key, vec![r])),
        }
    }
    series
}

/// "coarse-to-fine, 2 threads".
fn series_name((algorithm, threads): (&str, usize)) -> String {
    let plural = if threads == 1 { "" } else { "s" };
    format!("{algorithm}, {threads} thread{plural}")
}

/// The least-squares slope of ln(time) against ln(known cells) of `rows`; `None` with fewer
/// than two distinct sizes.
fn exponent(rows: &[&ScaleRow]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| ((r.known_cells as f64).ln(), r.median_seconds.ln()))
        .collect();
    let n = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (pts.len() >= 2 && sxx > 0.0).then(|| sxy / sxx)
}

/// The least-squares slope of ln(time) against ln(known cells) over the `synthetic` rows of
/// `algorithm` on `threads` threads: cost ∝ known cells^slope. `None` with fewer than two.
pub fn fitted_exponent(rows: &[ScaleRow], algorithm: &str, threads: usize) -> Option<f64> {
    synthetic_series(rows)
        .into_iter()
        .find(|s| s.0 == (algorithm, threads))
        .and_then(|s| exponent(&s.1))
}

/// The columns of the table and the CSV.
const COLUMNS: [&str; 11] = [
    "pair",
    "side",
    "known cells",
    "canvas cells",
    "strategy",
    "threads",
    "median s",
    "peak MB",
    "error cells",
    "error °",
    "accepted",
];

/// A row's [`COLUMNS`].
fn fields(r: &ScaleRow) -> [String; 11] {
    [
        r.pair.clone(),
        r.side.to_string(),
        r.known_cells.to_string(),
        r.canvas_cells.to_string(),
        r.algorithm.clone(),
        r.threads.to_string(),
        format!("{:.3}", r.median_seconds),
        r.peak_mb.map_or(String::new(), |m| format!("{m:.0}")),
        format!("{:.2}", r.error[0]),
        format!("{:.2}", r.error[1]),
        r.accepted.to_string(),
    ]
}

/// The table (Markdown): one line per row, then the fitted exponents.
pub fn table(rows: &[ScaleRow]) -> String {
    let line = |cells: &[String]| format!("| {} |\n", cells.join(" | "));
    let mut s = line(&COLUMNS.map(String::from));
    s += &line(&COLUMNS.map(|_| "---".to_string()));
    for r in rows {
        s += &line(&fields(r));
    }
    s += "\n";
    for (key, series) in synthetic_series(rows) {
        if let Some(e) = exponent(&series) {
            s += &format!("time ∝ known cells^{e:.2} ({})\n", series_name(key));
        }
    }
    s
}

/// The CSV: a header of the table's columns (lower snake case), one line per row.
pub fn csv(rows: &[ScaleRow]) -> String {
    let header = COLUMNS.map(|c| c.to_lowercase().replace(' ', "_").replace('°', "degrees"));
    let mut s = header.join(",") + "\n";
    for r in rows {
        s += &(fields(r).join(",") + "\n");
    }
    s
}

/// Writes `scale.md` ([`table`]), `scale.csv` ([`csv`]) and `scale.png` (median time against
/// known cells, log-log, one line per strategy and thread count) into `dir`; returns the files.
pub fn write(rows: &[ScaleRow], dir: &Path) -> Result<Vec<PathBuf>, ScaleError> {
    create_dir(dir)?;
    let (md, csv_path, png) = (
        dir.join("scale.md"),
        dir.join("scale.csv"),
        dir.join("scale.png"),
    );
    write_bytes(&md, table(rows).as_bytes())?;
    write_bytes(&csv_path, csv(rows).as_bytes())?;
    let series: Vec<(String, Vec<(f64, f64)>)> = synthetic_series(rows)
        .into_iter()
        .map(|(key, rows)| {
            let points = rows
                .iter()
                .map(|r| (r.known_cells as f64, r.median_seconds));
            (series_name(key), points.collect())
        })
        .collect();
    let lines: Vec<(&str, &[(f64, f64)])> = series
        .iter()
        .map(|(n, p)| (n.as_str(), p.as_slice()))
        .collect();
    crate::plot::log_log(
        &png,
        "merge time against map size (synthetic pairs, one map turned 37°)",
        ("known cells of both maps", "median wall time, s"),
        &lines,
    )
    .map_err(|message| ScaleError::Plot {
        path: png.clone(),
        message,
    })?;
    Ok(vec![md, csv_path, png])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pairs grow with the side, share the stated part, and padding adds only unknown
    /// cells.
    #[test]
    fn pairs_grow_with_the_side_and_padding_adds_only_unknown_cells() {
        let (small, large) = (synthetic_pair(100), synthetic_pair(200));
        let known = |c: &PairCase| c.m1.counts().known() + c.m2.counts().known();
        let ratio = known(&large) as f64 / known(&small) as f64;
        assert!((3.5..4.5).contains(&ratio), "{ratio}");
        let padded = padded_pair(100);
        assert_eq!(known(&padded), known(&small));
        let area = |m: &BeliefGrid| m.width() * m.height();
        assert!(area(&padded.m2) >= 3 * area(&small.m2));
    }

    /// The exponent of exact power laws is recovered.
    #[test]
    fn fitted_exponent_recovers_a_power_law() {
        let row = |known: usize, seconds: f64| ScaleRow {
            pair: "synthetic".into(),
            side: 0,
            known_cells: known,
            canvas_cells: known,
            algorithm: "coarse-to-fine".into(),
            threads: 1,
            median_seconds: seconds,
            peak_mb: None,
            error: [0.0; 2],
            accepted: true,
        };
        let rows: Vec<ScaleRow> = [1e4, 4e4, 1.6e5]
            .iter()
            .map(|&k: &f64| row(k as usize, 2e-6 * k.powf(1.1)))
            .collect();
        let e = fitted_exponent(&rows, "coarse-to-fine", 1).unwrap();
        assert!((e - 1.1).abs() < 1e-6, "{e}");
        assert!(fitted_exponent(&rows, "coarse-to-fine", 2).is_none());
    }

    /// A small pair is merged right on one and on two threads, with the same pose.
    #[test]
    fn a_small_pair_is_merged_right_on_one_and_two_threads() {
        let case = synthetic_pair(200);
        let one = measure(("synthetic", 200), &case, Algorithm::CoarseToFine, 1, 1).unwrap();
        let two = measure(("synthetic", 200), &case, Algorithm::CoarseToFine, 2, 1).unwrap();
        assert!(
            one.accepted && one.error[0] < 1.0 && one.error[1] < 0.5,
            "{one:?}"
        );
        assert_eq!(one.error, two.error);
    }
}
