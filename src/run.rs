//! The end-to-end job behind `mapmerge run`: simulate a scenario, merge the partial maps,
//! score every recovered pose against the truth, and write pictures, a report and (if asked)
//! a rerun recording.

use crate::geometry::Pose2;
use crate::grid::BeliefGrid;
use crate::grid::png::{PngError, save_overlay_png, save_png};
use crate::io::{OutputError, write_atomically};
use crate::merge::{MergeError, MergeOptions, MergeOutcome, merge_maps};
use crate::record::{RecordError, Recorder, SimRecording};
use crate::scenario::{Scenario, ScenarioError};
use crate::score::{PoseError, psi_at_truth};
use crate::search::Algorithm;
use crate::sim::{OutputsError, SimError, SimObserver, SimOutput, simulate, write_outputs};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;
use thiserror::Error;

/// Errors of an end-to-end run; each names the file or stage that failed.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum RunError {
    /// The scenario file is bad.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The simulation failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// Writing the simulated maps failed.
    #[error(transparent)]
    Outputs(#[from] OutputsError),
    /// The merge failed.
    #[error("merging the simulated maps: {0}")]
    Merge(#[from] MergeError),
    /// ψ could not be evaluated for scoring.
    #[error("scoring: {0}")]
    Metric(#[from] crate::metric::MetricError),
    /// The merged map could not be saved.
    #[error(transparent)]
    Map(#[from] crate::grid::ros::RosMapError),
    /// The recording failed.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A picture could not be written.
    #[error(transparent)]
    Png(#[from] PngError),
    /// An output file could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// The `[merge]` section names an unknown algorithm.
    #[error("{file}: merge.algo: {message}")]
    Algorithm {
        /// The scenario file.
        file: String,
        /// What is wrong.
        message: String,
    },
}

/// What `mapmerge run` is asked to do.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// The scenario file; `None` runs the built-in default (the paper's Fig. 6 case).
    pub scenario: Option<PathBuf>,
    /// Overrides the scenario's `[merge] algo`.
    pub algorithm: Option<Algorithm>,
    /// Overrides the scenario's seed (simulation and search).
    pub seed: Option<u64>,
    /// Write a rerun recording here.
    pub rrd: Option<PathBuf>,
    /// Write maps, pictures and `report.json` into this directory.
    pub out: Option<PathBuf>,
}

/// The score of one map of the run.
#[derive(Debug, Clone, Serialize)]
pub struct MapScore {
    /// The robot's name.
    pub name: String,
    /// Whether the merge accepted the map.
    pub accepted: bool,
    /// Why it was declined, if it was.
    pub reason: Option<String>,
    /// The recovered pose of this map's frame in map 0's frame.
    pub found: Pose2,
    /// The true pose of this map's frame in map 0's frame.
    pub truth: Pose2,
    /// Recovered against true pose.
    pub error: PoseError,
    /// The acceptance index ω at the recovered pose.
    pub omega: f64,
    /// ψ (the merge's objective) at the recovered pose.
    pub psi_found: f64,
    /// ψ at the true pose: lower than `psi_found` means the search missed the optimum,
    /// higher means the metric's optimum is not at the truth.
    pub psi_true: f64,
    /// ω at the true pose (with map 0): how well the two maps agree where they truly overlap,
    /// i.e. how good the maps are. Below the acceptance threshold, even the truth would be
    /// declined.
    pub omega_true: f64,
}

/// Seconds spent in each stage.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct StageTimes {
    /// Simulation.
    pub simulate_s: f64,
    /// Merge (search, acceptance, fusion).
    pub merge_s: f64,
    /// Scoring and outputs.
    pub score_s: f64,
}

/// What an end-to-end run found.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    /// The scenario's name (its path or `builtin:default`).
    pub scenario: String,
    /// The seed used.
    pub seed: u64,
    /// The search strategy.
    pub algorithm: Algorithm,
    /// One entry per robot; entry 0 is the reference frame.
    pub maps: Vec<MapScore>,
    /// ψ evaluations of the whole merge.
    pub evaluations: usize,
    /// Stage times.
    pub times: StageTimes,
    /// The scenario's `[expect]` bounds, checked; `None` if it states none.
    pub expectation: Option<ExpectationCheck>,
}

/// The scenario's `[expect]` section against what the run achieved.
#[derive(Debug, Clone, Serialize)]
pub struct ExpectationCheck {
    /// Largest translation error allowed, metres.
    pub max_translation_error_m: Option<f64>,
    /// Largest rotation error allowed, degrees.
    pub max_rotation_error_deg: Option<f64>,
    /// Whether the merge had to be declined.
    pub declined: bool,
    /// Whether the run met every bound.
    pub met: bool,
    /// What was not met, one line each.
    pub failures: Vec<String>,
}

/// Fans simulation events out to several observers.
struct Tee<'a>(Vec<&'a mut dyn SimObserver>);

impl SimObserver for Tee<'_> {
    fn wants_scans(&self) -> bool {
        self.0.iter().any(|o| o.wants_scans())
    }
    fn on_scan(&mut self, scan: &crate::sim::ScanFrame) {
        self.0.iter_mut().for_each(|o| o.on_scan(scan));
    }
    fn on_map(&mut self, robot: usize, t: f64, map: &BeliefGrid) {
        self.0.iter_mut().for_each(|o| o.on_map(robot, t, map));
    }
    fn on_physics_step(&mut self, t: f64, poses: &[Pose2]) {
        self.0.iter_mut().for_each(|o| o.on_physics_step(t, poses));
    }
    fn on_progress(&mut self, t: f64, total: f64) {
        self.0.iter_mut().for_each(|o| o.on_progress(t, total));
    }
}

/// Loads the scenario named by `options` (or the built-in default) with overrides applied.
pub fn load_scenario(options: &RunOptions) -> Result<Scenario, RunError> {
    let mut scenario = match &options.scenario {
        Some(path) => Scenario::load(path)?,
        None => Scenario::builtin_default(),
    };
    if let Some(seed) = options.seed {
        scenario.sim.seed = seed;
    }
    Ok(scenario)
}

/// The merge options of a scenario: its `[merge]` section over the defaults, then `options`.
pub fn merge_options(scenario: &Scenario, options: &RunOptions) -> Result<MergeOptions, RunError> {
    let mut m = MergeOptions::default();
    if let Some(spec) = &scenario.merge {
        if let Some(name) = &spec.algo {
            m.algorithm = name.parse().map_err(|message| RunError::Algorithm {
                file: scenario.name.clone(),
                message,
            })?;
        }
        if let Some(b) = spec.budget {
            m.budget = b as usize;
        }
        if let Some(s) = spec.seed {
            m.seed = s;
        }
        if let Some(a) = spec.acceptance {
            m.acceptance = a;
        }
    }
    if let Some(a) = options.algorithm {
        m.algorithm = a;
    }
    if let Some(s) = options.seed {
        m.seed = s;
    }
    Ok(m)
}

/// Runs the whole job; `progress` (e.g. a progress bar) observes the simulation.
pub fn run(options: &RunOptions, progress: &mut dyn SimObserver) -> Result<RunReport, RunError> {
    let scenario = load_scenario(options)?;
    let merge_opts = merge_options(&scenario, options)?;
    let recorder = options.rrd.as_deref().map(Recorder::create).transpose()?;
    if let Some(r) = &recorder {
        r.log_walls(&scenario.sim.world.outlines())?;
    }

    let t0 = Instant::now();
    let sim = match &recorder {
        Some(r) => {
            let mut rec = SimRecording::new(r);
            let out = simulate(&scenario.sim, &mut Tee(vec![progress, &mut rec]))?;
            rec.finish()?;
            out
        }
        None => simulate(&scenario.sim, progress)?,
    };
    let simulate_s = t0.elapsed().as_secs_f64();

    let t1 = Instant::now();
    let maps: Vec<BeliefGrid> = sim.robots.iter().map(|r| r.map.clone()).collect();
    let outcome = match &recorder {
        Some(r) => merge_maps(&maps, &merge_opts, Some(&mut r.merge_observer()))?,
        None => merge_maps(&maps, &merge_opts, None)?,
    };
    let merge_s = t1.elapsed().as_secs_f64();

    let t2 = Instant::now();
    let scores = score_maps(&sim, &outcome, &merge_opts)?;
    let expectation = check_expectation(&scenario, &scores);
    let mut report = RunReport {
        scenario: scenario.name.clone(),
        seed: scenario.sim.seed,
        algorithm: merge_opts.algorithm,
        maps: scores,
        evaluations: outcome.evaluations,
        times: StageTimes {
            simulate_s,
            merge_s,
            score_s: 0.0,
        },
        expectation,
    };
    if let Some(dir) = &options.out {
        write_run_outputs(&scenario, &sim, &outcome, &report, dir)?;
    }
    report.times.score_s = t2.elapsed().as_secs_f64();
    if let Some(r) = recorder {
        record_result(&r, &sim, &outcome, &report)?;
        r.finish()?;
    }
    Ok(report)
}

/// Scores every map's recovered pose against the truth.
fn score_maps(
    sim: &SimOutput,
    outcome: &MergeOutcome,
    options: &MergeOptions,
) -> Result<Vec<MapScore>, RunError> {
    // The maps as the merge's searches saw them (map 0's once).
    let m0 = options.prepared(&sim.robots[0].map);
    let mut out = Vec::new();
    for (k, (robot, m)) in sim.robots.iter().zip(&outcome.maps).enumerate() {
        let truth = sim.relative_truth(k);
        let (psi_found, psi_true, omega_true) = if k == 0 {
            (0.0, 0.0, 1.0)
        } else {
            let mk = options.prepared(&robot.map);
            let p = psi_at_truth(&options.objective(&m0, &mk)?, &m.transform, &truth);
            (p.psi_found, p.psi_true, p.omega_true)
        };
        out.push(MapScore {
            name: robot.name.clone(),
            accepted: m.accepted,
            reason: (!m.accepted).then(|| m.reason.clone()),
            found: m.transform,
            truth,
            error: PoseError::of(&m.transform, &truth),
            omega: m.omega,
            psi_found,
            psi_true,
            omega_true,
        });
    }
    Ok(out)
}

/// Checks the scenario's `[expect]` section against the scores.
fn check_expectation(scenario: &Scenario, scores: &[MapScore]) -> Option<ExpectationCheck> {
    let spec = scenario.expect.as_ref()?;
    let declined = spec.declined.unwrap_or(false);
    let mut failures = Vec::new();
    for s in scores.iter().skip(1) {
        if declined {
            if s.accepted {
                failures.push(format!(
                    "{}: accepted, but the scenario must be declined",
                    s.name
                ));
            }
            continue;
        }
        if !s.accepted {
            failures.push(format!(
                "{}: declined ({})",
                s.name,
                s.reason.as_deref().unwrap_or("no reason given")
            ));
        }
        if let Some(m) = spec.max_translation_error_m
            && s.error.translation_m > m
        {
            failures.push(format!(
                "{}: translation error {:.3} m > {m} m",
                s.name, s.error.translation_m
            ));
        }
        if let Some(m) = spec.max_rotation_error_deg
            && s.error.rotation_deg > m
        {
            failures.push(format!(
                "{}: rotation error {:.2}° > {m}°",
                s.name, s.error.rotation_deg
            ));
        }
    }
    Some(ExpectationCheck {
        max_translation_error_m: spec.max_translation_error_m,
        max_rotation_error_deg: spec.max_rotation_error_deg,
        declined,
        met: failures.is_empty(),
        failures,
    })
}

/// Writes the partial maps and truth (as `mapmerge simulate` does), the merged map (ROS and
/// PNG), an overlay of the inputs by the recovered poses, the merged map over the ground
/// truth, and `report.json`.
fn write_run_outputs(
    scenario: &Scenario,
    sim: &SimOutput,
    outcome: &MergeOutcome,
    report: &RunReport,
    dir: &Path,
) -> Result<(), RunError> {
    std::fs::create_dir_all(dir).map_err(|source| OutputError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    write_outputs(&scenario.name, &scenario.sim.world.name, sim, dir)?;
    crate::grid::ros::save_map(&outcome.merged, &dir.join("merged.yaml"))?;
    save_png(&outcome.merged, &dir.join("merged.png"))?;
    let layers: Vec<(&BeliefGrid, Pose2)> = sim
        .robots
        .iter()
        .zip(&outcome.maps)
        .filter(|(_, m)| m.accepted)
        .map(|(r, m)| (&r.map, m.transform))
        .collect();
    save_overlay_png(&layers, &dir.join("overlay.png"))?;
    // The merged map is in map 0's frame; map 0's frame sits at its true pose in the world.
    let frame0 = sim.robots[0].frame_in_world;
    save_overlay_png(
        &[(&sim.truth, Pose2::IDENTITY), (&outcome.merged, frame0)],
        &dir.join("merged_over_truth.png"),
    )?;
    let path = dir.join("report.json");
    let text = serde_json::to_string_pretty(report).unwrap_or_default();
    write_atomically::<OutputError>(&path, |w| {
        w.write_all(text.as_bytes())
            .and_then(|_| w.write_all(b"\n"))
            .map_err(|source| OutputError::Io {
                path: path.clone(),
                source,
            })
    })?;
    Ok(())
}

/// Logs the result: the merged map in the world, the inputs overlaid, true against recovered
/// poses, and a summary.
fn record_result(
    r: &Recorder,
    sim: &SimOutput,
    outcome: &MergeOutcome,
    report: &RunReport,
) -> Result<(), RunError> {
    let frame0 = sim.robots[0].frame_in_world;
    r.log_grid("result/merged", &outcome.merged, &frame0)?;
    let layers: Vec<(&BeliefGrid, Pose2)> = sim
        .robots
        .iter()
        .zip(&outcome.maps)
        .map(|(rb, m)| (&rb.map, m.transform))
        .collect();
    if let Ok(img) = crate::grid::png::overlay_image(&layers) {
        r.log_image("result/overlay", &img)?;
    }
    for (k, s) in report.maps.iter().enumerate() {
        r.log_poses(
            &format!("result/poses/{}", s.name),
            &[
                (frame0.compose(&s.truth), format!("{} true", s.name)),
                (frame0.compose(&s.found), format!("{} found", s.name)),
            ],
            k,
        )?;
    }
    r.log_markdown("result/summary", &summary_markdown(report))?;
    Ok(())
}

/// The report as a short Markdown table (the recording's summary and the CLI's text output).
pub fn summary_markdown(report: &RunReport) -> String {
    let mut s = format!(
        "# mapmerge run\n\nscenario `{}`, seed {}, algorithm `{}`, {} ψ evaluations\n\n\
         | map | accepted | translation error (m) | rotation error (°) | ω | ψ found | ψ true | ω true |\n\
         |---|---|---|---|---|---|---|---|\n",
        report.scenario, report.seed, report.algorithm, report.evaluations
    );
    for m in report.maps.iter().skip(1) {
        s += &format!(
            "| {} | {} | {:.3} | {:.2} | {:.3} | {:.3} | {:.3} | {:.3} |\n",
            m.name,
            if m.accepted { "yes" } else { "no" },
            m.error.translation_m,
            m.error.rotation_deg,
            m.omega,
            m.psi_found,
            m.psi_true,
            m.omega_true
        );
    }
    s += &format!(
        "\nsimulate {:.2} s, merge {:.2} s, score {:.2} s\n",
        report.times.simulate_s, report.times.merge_s, report.times.score_s
    );
    if let Some(e) = &report.expectation {
        if e.met {
            s += "\nexpectations met\n";
        } else {
            s += "\nexpectations NOT met:\n";
            for f in &e.failures {
                s += &format!("- {f}\n");
            }
        }
    }
    s
}
