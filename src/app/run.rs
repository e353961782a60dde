//! The end-to-end job behind `mapmerge run`: simulate a scenario, merge the partial maps,
//! score every recovered pose against the truth, and write maps, pictures, a report and a
//! rerun recording (the command line writes them to [`DEFAULT_OUT_ROOT`]`/<scenario>/` unless
//! told otherwise; see [`RunOptions::with_default_outputs`]).

use super::simulation_files::{OutputsError, write_outputs};
use crate::geometry::Pose2;
use crate::grid::BeliefGrid;
use crate::io::{OutputError, create_dir, write_bytes};
use crate::merge::{MergeError, MergeOptions, MergeOutcome, merge_maps};
use crate::picture::{PngError, save_arena_png, save_overlay_png, save_png};
use crate::record::{RecordError, Recorder, SimRecording};
use crate::scenario::{Scenario, ScenarioError};
use crate::score::{PoseError, psi_at_truth};
use crate::search::Algorithm;
use crate::sim::{SimError, SimObserver, SimOutput, simulate};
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

/// The folder under which `mapmerge run` writes each scenario's outputs by default.
pub const DEFAULT_OUT_ROOT: &str = "mapmerge-out";

/// The recording's file name in the output folder.
pub const DEFAULT_RRD_NAME: &str = "run.rrd";

impl RunOptions {
    /// The short name of the scenario: the file's stem, or `default` for the built-in one.
    pub fn scenario_slug(&self) -> String {
        self.scenario
            .as_deref()
            .and_then(Path::file_stem)
            .map_or_else(
                || "default".to_string(),
                |s| s.to_string_lossy().into_owned(),
            )
    }

    /// These options with the outputs the command line writes unless told otherwise: `out`
    /// defaults to `mapmerge-out/<scenario>` (see [`Self::scenario_slug`]) and `rrd` to
    /// `run.rrd` in it.
    pub fn with_default_outputs(mut self) -> Self {
        let out = self
            .out
            .take()
            .unwrap_or_else(|| Path::new(DEFAULT_OUT_ROOT).join(self.scenario_slug()));
        if self.rrd.is_none() {
            self.rrd = Some(out.join(DEFAULT_RRD_NAME));
        }
        self.out = Some(out);
        self
    }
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
    /// The folder the maps, pictures and report were written to, if any.
    pub out: Option<PathBuf>,
    /// The rerun recording written, if any.
    pub recording: Option<PathBuf>,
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
        if let Some(a) = spec.algo {
            m.algorithm = a;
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
        if spec.time_limit_s.is_some() {
            m.time_limit = spec.time_limit_s;
        }
        if let Some(c) = spec.exact_min_confidence {
            m.exact_min_confidence = c;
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

/// A simulated scenario and its merge, before scoring.
pub(crate) struct Job {
    /// The scenario, overrides applied.
    pub scenario: Scenario,
    /// The merge options used.
    pub merge_options: MergeOptions,
    /// The simulation's result.
    pub sim: SimOutput,
    /// The merge's result.
    pub outcome: MergeOutcome,
    /// Simulation and merge seconds.
    pub times: StageTimes,
}

/// The scenario of `options` and its merge options, checked.
pub(crate) fn prepare(options: &RunOptions) -> Result<(Scenario, MergeOptions), RunError> {
    let scenario = load_scenario(options)?;
    let merge_options = merge_options(&scenario, options)?;
    Ok((scenario, merge_options))
}

/// Simulates `scenario` and merges its maps; both stages are recorded into `recorder` if
/// given.
pub(crate) fn simulate_and_merge(
    (scenario, merge_options): (Scenario, MergeOptions),
    progress: &mut dyn SimObserver,
    recorder: Option<&Recorder>,
) -> Result<Job, RunError> {
    if let Some(r) = recorder {
        r.log_walls(&scenario.sim.world.outlines())?;
    }
    let t0 = Instant::now();
    let sim = match recorder {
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
    let outcome = match recorder {
        Some(r) => merge_maps(&maps, &merge_options, Some(&mut r.merge_observer()))?,
        None => merge_maps(&maps, &merge_options, None)?,
    };
    let merge_s = t1.elapsed().as_secs_f64();
    Ok(Job {
        scenario,
        merge_options,
        sim,
        outcome,
        times: StageTimes {
            simulate_s,
            merge_s,
            score_s: 0.0,
        },
    })
}

/// Runs the whole job; `progress` (e.g. a progress bar) observes the simulation. The scenario
/// is read first (a bad one leaves no file behind); then the output folder is created and the
/// recording opened, before the simulation starts, so that a bad path fails at once.
pub fn run(options: &RunOptions, progress: &mut dyn SimObserver) -> Result<RunReport, RunError> {
    let prepared = prepare(options)?;
    // The output folder, locked for this run until it returns.
    let _lock = match &options.out {
        Some(dir) => {
            create_dir(dir)?;
            Some(crate::io::lock_folder(dir)?)
        }
        None => None,
    };
    let recorder = options.rrd.as_deref().map(Recorder::create).transpose()?;
    let job = match simulate_and_merge(prepared, progress, recorder.as_ref()) {
        Ok(job) => job,
        Err(e) => {
            if let Some(r) = recorder {
                r.discard();
            }
            return Err(e);
        }
    };
    let result = finish(options, job, recorder.as_ref());
    match (result, recorder) {
        (Ok(mut report), Some(r)) => {
            report.recording = Some(r.finish()?);
            Ok(report)
        }
        (Ok(report), None) => Ok(report),
        (Err(e), Some(r)) => {
            r.discard();
            Err(e)
        }
        (Err(e), None) => Err(e),
    }
}

/// Scores the job, writes the outputs of `options` and logs the result into `recorder`.
fn finish(
    options: &RunOptions,
    job: Job,
    recorder: Option<&Recorder>,
) -> Result<RunReport, RunError> {
    let Job {
        scenario,
        merge_options,
        sim,
        outcome,
        times,
    } = job;
    let t2 = Instant::now();
    let scores = score_maps(&sim, &outcome, &merge_options)?;
    let expectation = check_expectation(&scenario, &scores);
    let mut report = RunReport {
        scenario: scenario.name.clone(),
        seed: scenario.sim.seed,
        algorithm: merge_options.algorithm,
        maps: scores,
        evaluations: outcome.evaluations,
        times,
        expectation,
        out: options.out.clone(),
        recording: options.rrd.clone(),
    };
    if let Some(dir) = &options.out {
        write_run_outputs(&scenario, &sim, &outcome, &report, dir)?;
    }
    report.times.score_s = t2.elapsed().as_secs_f64();
    if let Some(r) = recorder {
        record_result(r, &sim, &outcome, &report)?;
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

/// Writes the partial maps and truth (as `mapmerge simulate` does), the merged map (ROS), the
/// pictures of [`write_pictures`], and `report.json`.
fn write_run_outputs(
    scenario: &Scenario,
    sim: &SimOutput,
    outcome: &MergeOutcome,
    report: &RunReport,
    dir: &Path,
) -> Result<(), RunError> {
    create_dir(dir)?;
    write_outputs(&scenario.name, &scenario.sim.world.name, sim, dir)?;
    crate::grid::ros::save_map(&outcome.merged, &dir.join("merged.yaml"))?;
    write_pictures(sim, outcome, dir)?;
    let path = dir.join("report.json");
    let text = serde_json::to_string_pretty(report).unwrap_or_default();
    write_bytes(&path, format!("{text}\n").as_bytes())?;
    Ok(())
}

/// Writes the pictures of a run into `dir` and returns their paths: `arena.png` (the world
/// with the robots' true paths), `merged.png` (the merged map), `overlay.png` (the accepted
/// maps placed by their recovered poses, one colour each) and `merged_over_truth.png` (the
/// merged map placed by map 0's true frame over the world).
pub(crate) fn write_pictures(
    sim: &SimOutput,
    outcome: &MergeOutcome,
    dir: &Path,
) -> Result<Vec<PathBuf>, RunError> {
    let paths: Vec<Vec<[f64; 2]>> = sim
        .robots
        .iter()
        .map(|r| {
            r.true_trajectory
                .iter()
                .map(|s| [s.pose.x, s.pose.y])
                .collect()
        })
        .collect();
    let tracks: Vec<(&str, &[[f64; 2]])> = sim
        .robots
        .iter()
        .zip(&paths)
        .map(|(r, p)| (r.name.as_str(), p.as_slice()))
        .collect();
    let arena = dir.join("arena.png");
    save_arena_png(&sim.truth, &tracks, &arena)?;
    let merged = dir.join("merged.png");
    save_png(&outcome.merged, &merged)?;
    let accepted: Vec<(&crate::sim::RobotOutput, Pose2)> = sim
        .robots
        .iter()
        .zip(&outcome.maps)
        .filter(|(_, m)| m.accepted)
        .map(|(r, m)| (r, m.transform))
        .collect();
    let layers: Vec<(&BeliefGrid, Pose2)> = accepted.iter().map(|(r, p)| (&r.map, *p)).collect();
    let labels: Vec<String> = accepted
        .iter()
        .map(|(r, _)| format!("{}'s map", r.name))
        .collect();
    let labels: Vec<&str> = labels.iter().map(String::as_str).collect();
    let overlay = dir.join("overlay.png");
    save_overlay_png(&layers, &labels, &overlay)?;
    // The merged map is in map 0's frame; map 0's frame sits at its true pose in the world.
    let frame0 = sim.robots[0].frame_in_world;
    let over_truth = dir.join("merged_over_truth.png");
    save_overlay_png(
        &[(&sim.truth, Pose2::IDENTITY), (&outcome.merged, frame0)],
        &["the true world", "the merged map"],
        &over_truth,
    )?;
    Ok(vec![arena, merged, overlay, over_truth])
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
    if let Ok(img) = crate::picture::overlay_image(&layers) {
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
    r.log_markdown("result/summary", &summary_markdown(report, false))?;
    Ok(())
}

/// The report as a short Markdown table (the recording's summary and the CLI's text output),
/// with the stages' wall times or without them (the recording's: a recording holds only what
/// the scenario and seed determine).
pub fn summary_markdown(report: &RunReport, with_times: bool) -> String {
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
    if with_times {
        s += &format!(
            "\nsimulate {:.2} s, merge {:.2} s, score {:.2} s\n",
            report.times.simulate_s, report.times.merge_s, report.times.score_s
        );
    }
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
