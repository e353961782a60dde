//! `mapmerge bench`: the paper's Table 1 with ground truth. Every strategy runs every case at
//! the same evaluation budget (the stochastic ones with different seeds, in parallel); the
//! table gives, per case and strategy, the mean ψ of the optimum found (Table 1) and what the
//! paper could not measure: the success rate against the truth, median errors, median wall
//! time and the evaluations until the final best was found. One plot per case shows the best ψ
//! so far against the iteration for each strategy (like the paper's Fig. 6d).
//!
//! Cases come from scenarios (simulated, with ground truth), from `truth.json` files (the
//! format `mapmerge simulate` writes, listing ROS map files), or from the real maps through
//! [`real_cases`] (a run against a moved copy of itself or of another run, the move being the
//! truth), written to disk by [`write_case`] (`mapmerge cases`).

use crate::geometry::Pose2;
use crate::grid::{BeliefGrid, ros};
use crate::io::{OutputError, create_dir, write_bytes};
use crate::metric::{FastPsi, MetricError, PsiSettings};
use crate::scenario::{Scenario, ScenarioError};
use crate::score::{PoseError, median};
use crate::search::{self, Algorithm, Problem, SearchRequest, SearchSpace};
use crate::sim::{NoObserver, SimError, simulate};
use crate::synthetic::{moved_copy, padded};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;
use thiserror::Error;

/// Errors of the benchmark; each names the file it concerns.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum BenchError {
    /// A scenario is bad.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A simulation failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A map file is bad.
    #[error(transparent)]
    Map(#[from] ros::RosMapError),
    /// Two maps cannot be compared.
    #[error("case {case}: {source}")]
    Metric {
        /// The case.
        case: String,
        /// Why.
        source: MetricError,
    },
    /// A truth file or its maps cannot be read.
    #[error(transparent)]
    Eval(#[from] crate::eval::EvalError),
    /// A truth file is bad.
    #[error("{file}: {message}")]
    Truth {
        /// The truth file.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A case argument is neither a scenario, a truth file nor a directory holding one.
    #[error(
        "{0}: not a case (expected a scenario .toml, a truth.json, or a directory with truth.json)"
    )]
    NotACase(PathBuf),
    /// An output could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// A plot could not be drawn.
    #[error("{file}: cannot draw the plot: {message}")]
    Plot {
        /// The PNG file.
        file: PathBuf,
        /// What failed.
        message: String,
    },
}

/// One benchmark case: two maps and the true pose of map 2's frame in map 1's frame.
#[derive(Debug, Clone)]
pub struct Case {
    /// The case's name in tables.
    pub name: String,
    /// Map 1 (the reference frame).
    pub m1: BeliefGrid,
    /// Map 2 (moved).
    pub m2: BeliefGrid,
    /// The pose of map 2's frame in map 1's frame.
    pub truth: Pose2,
}

/// Simulates a scenario and makes a case of map 0 against every other map.
pub fn cases_from_scenario(path: &Path) -> Result<Vec<Case>, BenchError> {
    let scenario = Scenario::load(path)?;
    cases_of_simulation(&scenario, &stem(path))
}

/// The cases of a loaded scenario (map 0 against every other map).
pub fn cases_of_simulation(scenario: &Scenario, name: &str) -> Result<Vec<Case>, BenchError> {
    let sim = simulate(&scenario.sim, &mut NoObserver)?;
    Ok((1..sim.robots.len())
        .map(|k| Case {
            name: if sim.robots.len() > 2 {
                format!("{name}:0-{k}")
            } else {
                name.to_string()
            },
            m1: sim.robots[0].map.clone(),
            m2: sim.robots[k].map.clone(),
            truth: sim.relative_truth(k),
        })
        .collect())
}

fn stem(path: &Path) -> String {
    let p = if path.file_name().is_some_and(|f| f == "truth.json") {
        path.parent().unwrap_or(path)
    } else {
        path
    };
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

/// Reads a `truth.json` (the `mapmerge simulate` format: `maps[k].file` relative to it and
/// `relative[k]` = pose of map k's frame in map 0's frame) into cases of map 0 against every
/// other map.
pub fn cases_from_truth_file(path: &Path) -> Result<Vec<Case>, BenchError> {
    let name = stem(path);
    let case = crate::eval::load_truth_file(path, &name)?;
    let n = case.maps.len();
    let mut out = Vec::new();
    for (k, truth) in case.truth.iter().enumerate().skip(1) {
        let truth = truth.ok_or_else(|| BenchError::Truth {
            file: path.to_path_buf(),
            message: format!(
                "key `relative[{k}]`: null (a map to decline) has no pose to benchmark against"
            ),
        })?;
        out.push(Case {
            name: if n > 2 {
                format!("{name}:0-{k}")
            } else {
                name.clone()
            },
            m1: case.maps[0].clone(),
            m2: case.maps[k].clone(),
            truth,
        });
    }
    Ok(out)
}

/// Cases from a command-line argument: a scenario `.toml`, a `truth.json`, or a directory
/// holding a `truth.json`.
pub fn cases_from_path(path: &Path) -> Result<Vec<Case>, BenchError> {
    if path.is_dir() && path.join("truth.json").is_file() {
        cases_from_truth_file(&path.join("truth.json"))
    } else if path.extension().is_some_and(|e| e == "toml") {
        cases_from_scenario(path)
    } else if path.extension().is_some_and(|e| e == "json") {
        cases_from_truth_file(path)
    } else {
        Err(BenchError::NotACase(path.to_path_buf()))
    }
}

/// The real-map recipe: for the runs `robot*.yaml` in `dir` (four runs of one building stored
/// roughly in one common frame), each run against a moved copy of itself, and run 0 against
/// moved copies of the others; the move — a rotation anywhere on the circle and a shift of up
/// to 3 m, drawn from `seed` — composed with the runs' measured alignment
/// ([`crate::search::cases::REAL_ALIGNMENT`], measured on the carpin runs 0–3; other data
/// needs its own measured alignment) is the truth. The copies are padded first, so nothing is lost.
pub fn real_cases(dir: &Path, seed: u64) -> Result<Vec<Case>, BenchError> {
    let mut runs = Vec::new();
    for k in 0..10 {
        let p = dir.join(format!("robot{k}.yaml"));
        if p.is_file() {
            runs.push((k, ros::load_map(&p)?));
        }
    }
    if runs.is_empty() {
        return Err(BenchError::NotACase(dir.to_path_buf()));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut pairs: Vec<(usize, usize)> = runs.iter().map(|(k, _)| (*k, *k)).collect();
    pairs.extend(runs.iter().skip(1).map(|(k, _)| (runs[0].0, *k)));
    let get = |k: usize| &runs.iter().find(|(j, _)| *j == k).expect("listed run").1;
    let mut out = Vec::new();
    for (a, b) in pairs {
        let src = get(b);
        // Rotate about the centre of the grid so that the content stays on the padded grid.
        let e = src.extent();
        let o = src.origin();
        let c = [o[0] + e[0] / 2.0, o[1] + e[1] / 2.0];
        let theta = rng.random_range(0.0..std::f64::consts::TAU);
        let shift = [rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0)];
        let rc = Pose2::new(0.0, 0.0, theta).rotate(c);
        let truth = Pose2::new(c[0] - rc[0] + shift[0], c[1] - rc[1] + shift[1], theta);
        let margin = src.width().max(src.height()) / 2 + 40;
        let copy = moved_copy(&padded(src, margin), &truth)
            .crop_to_known(2)
            .expect("a moved copy of a map with known cells has known cells");
        // The runs are stored only roughly in one frame: the truth includes their measured
        // alignment (`search::cases::REAL_ALIGNMENT`, of the carpin runs 0–3).
        let b_in_a = crate::search::cases::real_alignment(a)
            .inverse()
            .compose(&crate::search::cases::real_alignment(b));
        out.push(Case {
            name: format!("real:robot{a}-robot{b}"),
            m1: get(a).clone(),
            m2: copy,
            truth: b_in_a.compose(&truth),
        });
    }
    Ok(out)
}

/// A case's name as a file or folder name: characters other than ASCII letters, digits and
/// `-` replaced by `_`.
pub fn file_stem_of(case: &str) -> String {
    case.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Writes a case as a directory `mapmerge bench` reads: `robot0.yaml`, `robot1.yaml` (ROS
/// files) and `truth.json` in the `mapmerge simulate` format.
pub fn write_case(case: &Case, dir: &Path) -> Result<(), BenchError> {
    create_dir(dir)?;
    ros::save_map(&case.m1, &dir.join("robot0.yaml"))?;
    ros::save_map(&case.m2, &dir.join("robot1.yaml"))?;
    let pose = |p: &Pose2| serde_json::json!({"x": p.x, "y": p.y, "theta": p.theta});
    let v = serde_json::json!({
        "scenario": case.name,
        "resolution": case.m1.resolution(),
        "maps": [{"name": "robot0", "file": "robot0.yaml"}, {"name": "robot1", "file": "robot1.yaml"}],
        "relative": [pose(&Pose2::IDENTITY), pose(&case.truth)],
    });
    let path = dir.join("truth.json");
    let text = serde_json::to_string_pretty(&v).unwrap_or_default();
    write_bytes(&path, text.as_bytes())?;
    Ok(())
}

/// What to run.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// The strategies (default: all of Table 1 and branch-and-bound).
    pub algorithms: Vec<Algorithm>,
    /// Runs of each stochastic strategy per case (the paper averaged 50).
    pub runs: usize,
    /// ψ evaluations per run (the paper's 2000).
    pub budget: usize,
    /// Seed of run 0; run r uses `seed + r`.
    pub seed: u64,
    /// The ψ every strategy minimises.
    pub psi: PsiSettings,
    /// A run succeeds within this many cells of the true translation …
    pub success_cells: f64,
    /// … and this many degrees of the true rotation.
    pub success_degrees: f64,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            algorithms: Algorithm::ALL.to_vec(),
            runs: 50,
            budget: 2000,
            seed: 0,
            psi: PsiSettings::default(),
            success_cells: 3.0,
            success_degrees: 2.0,
        }
    }
}

/// One run of one strategy on one case.
#[derive(Debug, Clone, Serialize)]
pub struct RunRecord {
    /// The case.
    pub case: String,
    /// The strategy.
    pub algorithm: Algorithm,
    /// The seed.
    pub seed: u64,
    /// ψ of the best pose found.
    pub psi: f64,
    /// Its error against the truth.
    pub error: PoseError,
    /// Within the success bounds.
    pub success: bool,
    /// Wall time of the search, seconds.
    pub seconds: f64,
    /// ψ evaluations used.
    pub evaluations: usize,
    /// The evaluation at which the final best was found.
    pub found_at: usize,
    /// Best ψ so far after each improvement.
    #[serde(skip)]
    pub trace: Vec<(usize, f64)>,
}

/// One row of the table: a case and a strategy over its runs.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// The case.
    pub case: String,
    /// The strategy.
    pub algorithm: Algorithm,
    /// Runs made.
    pub runs: usize,
    /// Mean ψ of the optimum found (the paper's Table 1).
    pub mean_psi: f64,
    /// ψ at the true pose, for comparison.
    pub psi_true: f64,
    /// Fraction of runs within the success bounds.
    pub success_rate: f64,
    /// Median translation error, metres.
    pub median_translation_m: f64,
    /// Median rotation error, degrees.
    pub median_rotation_deg: f64,
    /// Median wall time, seconds.
    pub median_seconds: f64,
    /// Median evaluations used.
    pub median_evaluations: f64,
    /// Median evaluations until the final best was found.
    pub median_found_at: f64,
}

/// Everything a benchmark produced.
#[derive(Debug, Clone)]
pub struct BenchResult {
    /// One row per case and strategy, in case order then strategy order.
    pub rows: Vec<Row>,
    /// Every run.
    pub runs: Vec<RunRecord>,
    /// The options used.
    pub options: BenchOptions,
}

/// Runs every strategy on every case; `progress` is called after each finished run with
/// (done, total).
pub fn run_bench(
    cases: &[Case],
    options: &BenchOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<BenchResult, BenchError> {
    let objectives: Vec<FastPsi> = cases
        .iter()
        .map(|c| {
            options
                .psi
                .objective(&c.m1, &c.m2)
                .map_err(|source| BenchError::Metric {
                    case: c.name.clone(),
                    source,
                })
        })
        .collect::<Result<_, _>>()?;
    let mut jobs = Vec::new();
    for (ci, _) in cases.iter().enumerate() {
        for &a in &options.algorithms {
            let n = if a.is_stochastic() {
                options.runs.max(1)
            } else {
                1
            };
            for r in 0..n {
                jobs.push((ci, a, options.seed + r as u64));
            }
        }
    }
    let total = jobs.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let runs: Vec<RunRecord> = jobs
        .par_iter()
        .map(|&(ci, algorithm, seed)| {
            let case = &cases[ci];
            let problem = Problem {
                m1: &case.m1,
                m2: &case.m2,
                objective: &objectives[ci],
            };
            let request = SearchRequest {
                space: SearchSpace::for_maps(&case.m1, &case.m2),
                budget: options.budget,
                seed,
                deadline: None,
            };
            let t = Instant::now();
            let result = search::search(algorithm, &problem, &request, None);
            let seconds = t.elapsed().as_secs_f64();
            // Errors where map 2's centre lands (as the search tests measure them): at the
            // frame origin, far from the map on real runs, a rotation error would swamp it.
            let (cells, rotation) = request.space.pose_error(&result.best.pose, &case.truth);
            let res = case.m1.resolution();
            let error = PoseError {
                translation_m: cells * res,
                rotation_deg: rotation.to_degrees(),
            };
            let record = RunRecord {
                case: case.name.clone(),
                algorithm,
                seed,
                psi: result.best.evaluation.psi,
                error,
                success: request.space.is_near(
                    &result.best.pose,
                    &case.truth,
                    options.success_cells,
                    options.success_degrees,
                ),
                seconds,
                evaluations: result.evaluations,
                found_at: result.found_at,
                trace: result.trace,
            };
            progress(
                done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1,
                total,
            );
            record
        })
        .collect();
    let mut rows = Vec::new();
    for (ci, case) in cases.iter().enumerate() {
        let psi_true = crate::metric::Objective::evaluate(&objectives[ci], &case.truth).psi;
        for &a in &options.algorithms {
            let rs: Vec<&RunRecord> = runs
                .iter()
                .filter(|r| r.case == case.name && r.algorithm == a)
                .collect();
            let n = rs.len();
            let med = |f: &dyn Fn(&RunRecord) -> f64| {
                let v: Vec<f64> = rs.iter().map(|r| f(r)).collect();
                median(&v).unwrap_or(f64::NAN)
            };
            rows.push(Row {
                case: case.name.clone(),
                algorithm: a,
                runs: n,
                mean_psi: rs.iter().map(|r| r.psi).sum::<f64>() / n.max(1) as f64,
                psi_true,
                success_rate: rs.iter().filter(|r| r.success).count() as f64 / n.max(1) as f64,
                median_translation_m: med(&|r| r.error.translation_m),
                median_rotation_deg: med(&|r| r.error.rotation_deg),
                median_seconds: med(&|r| r.seconds),
                median_evaluations: med(&|r| r.evaluations as f64),
                median_found_at: med(&|r| r.found_at as f64),
            });
        }
    }
    Ok(BenchResult {
        rows,
        runs,
        options: options.clone(),
    })
}

impl BenchResult {
    /// Table 1 (mean ψ per case and strategy) and the ground-truth columns, as Markdown.
    pub fn markdown(&self) -> String {
        let o = &self.options;
        let mut s = format!(
            "ψ: {}; budget {} evaluations; {} runs per stochastic strategy; \
             success = within {} cells (where map 2's centre lands) and {}° of the truth.\n\n\
             | case | strategy | mean ψ (Table 1) | ψ at truth | success | median transl. err. (m) | median rot. err. (°) | median time (s) | median evaluations | median evals to final best |\n\
             |---|---|---|---|---|---|---|---|---|---|\n",
            o.psi.describe(),
            o.budget,
            o.runs,
            o.success_cells,
            o.success_degrees
        );
        for r in &self.rows {
            s += &format!(
                "| {} | {} | {:.3} | {:.3} | {:.0} % | {:.3} | {:.2} | {:.3} | {:.0} | {:.0} |\n",
                r.case,
                r.algorithm,
                r.mean_psi,
                r.psi_true,
                100.0 * r.success_rate,
                r.median_translation_m,
                r.median_rotation_deg,
                r.median_seconds,
                r.median_evaluations,
                r.median_found_at
            );
        }
        s
    }

    /// The same table as CSV.
    pub fn csv(&self) -> String {
        let mut s = String::from(
            "case,strategy,runs,mean_psi,psi_true,success_rate,median_translation_m,median_rotation_deg,median_seconds,median_evaluations,median_found_at\n",
        );
        for r in &self.rows {
            s += &format!(
                "{},{},{},{},{},{},{},{},{},{},{}\n",
                r.case.replace(',', ";"),
                r.algorithm,
                r.runs,
                r.mean_psi,
                r.psi_true,
                r.success_rate,
                r.median_translation_m,
                r.median_rotation_deg,
                r.median_seconds,
                r.median_evaluations,
                r.median_found_at
            );
        }
        s
    }

    /// Writes `table.md`, `table.csv` and one `psi_<case>.png` per case into `dir`; returns
    /// the files written.
    pub fn write(&self, dir: &Path) -> Result<Vec<PathBuf>, BenchError> {
        create_dir(dir)?;
        let mut written = Vec::new();
        for (name, text) in [("table.md", self.markdown()), ("table.csv", self.csv())] {
            let path = dir.join(name);
            write_bytes(&path, text.as_bytes())?;
            written.push(path);
        }
        let mut cases: Vec<&str> = self.rows.iter().map(|r| r.case.as_str()).collect();
        cases.dedup();
        for case in cases {
            let path = dir.join(format!("psi_{}.png", file_stem_of(case)));
            crate::plot::psi_traces(
                &path,
                &format!("{case}: best ψ so far (first run of each strategy)"),
                &self
                    .options
                    .algorithms
                    .iter()
                    .filter_map(|a| {
                        self.runs
                            .iter()
                            .find(|r| r.case == case && r.algorithm == *a)
                            .map(|r| (a.name(), r.trace.as_slice(), r.evaluations))
                    })
                    .collect::<Vec<_>>(),
            )
            .map_err(|message| BenchError::Plot {
                file: path.clone(),
                message,
            })?;
            written.push(path);
        }
        Ok(written)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metric::Objective;

    fn real_dir() -> Option<PathBuf> {
        crate::real_data::carpin_dir()
    }

    #[test]
    fn real_cases_have_their_move_as_truth_and_survive_the_disk() {
        let Some(d) = real_dir() else { return };
        let cases = real_cases(&d, 5).unwrap();
        assert_eq!(cases.len(), 7);
        let c = &cases[0];
        assert_eq!(c.name, "real:robot0-robot0");
        let f =
            FastPsi::truncated(&c.m1, &c.m2, crate::metric::DistanceKind::Euclidean, 6.0).unwrap();
        let at_truth = f.evaluate(&c.truth);
        assert!(at_truth.psi < 0.6 && at_truth.omega > 0.97, "{at_truth:?}");
        let off = Pose2::new(c.truth.x + 0.5, c.truth.y, c.truth.theta);
        assert!(f.evaluate(&off).psi > at_truth.psi + 0.5);
        let dir = tempfile::tempdir().unwrap();
        write_case(c, dir.path()).unwrap();
        let back = cases_from_path(dir.path()).unwrap();
        assert_eq!(back.len(), 1);
        assert_eq!(back[0].truth, c.truth);
        assert_eq!(back[0].m2.cells(), c.m2.classified().cells());
    }

    #[test]
    fn table_has_a_row_per_case_and_strategy_and_the_files_are_written() {
        let world = crate::synthetic::rooms(60, 60, 0.05, 9);
        let truth = Pose2::new(0.1, -0.05, 0.4);
        let m2 = moved_copy(&padded(&world, 20), &truth)
            .crop_to_known(0)
            .unwrap();
        let cases = vec![
            Case {
                name: "a".into(),
                m1: world.clone(),
                m2: m2.clone(),
                truth,
            },
            Case {
                name: "b,c".into(),
                m1: world,
                m2,
                truth,
            },
        ];
        let options = BenchOptions {
            algorithms: vec![Algorithm::RandomWalk, Algorithm::HillClimb],
            runs: 3,
            budget: 50,
            ..BenchOptions::default()
        };
        let calls = std::sync::atomic::AtomicUsize::new(0);
        let r = run_bench(&cases, &options, &|_, total| {
            assert_eq!(total, 2 * 2 * 3);
            calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        })
        .unwrap();
        assert_eq!(calls.into_inner(), 12);
        assert_eq!(r.rows.len(), 4);
        assert_eq!(r.runs.len(), 12);
        assert!(r.runs.iter().all(|x| x.evaluations <= 50));
        assert!(r.rows.iter().all(|x| x.runs == 3 && x.psi_true < 1.0));
        assert_eq!(r.csv().lines().count(), 5);
        assert!(r.csv().contains("b;c,random-walk,3,"));
        assert!(r.markdown().contains("| a | hill-climb |"));
        let dir = tempfile::tempdir().unwrap();
        let files = r.write(dir.path()).unwrap();
        assert_eq!(files.len(), 4, "{files:?}");
        assert!(files.iter().all(|f| f.is_file()));
    }

    #[test]
    fn bad_truth_files_name_the_file_and_key() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("truth.json");
        std::fs::write(&p, r#"{"maps": [{"file": "a.yaml"}, {"file": "b.yaml"}]}"#).unwrap();
        let e = cases_from_truth_file(&p).unwrap_err().to_string();
        assert!(e.contains("truth.json") && e.contains("relative"), "{e}");
        std::fs::write(&p, "not json").unwrap();
        assert!(
            cases_from_truth_file(&p)
                .unwrap_err()
                .to_string()
                .contains("not JSON")
        );
        let e = cases_from_path(&dir.path().join("x.txt"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.txt") && e.contains("not a case"), "{e}");
    }
}
