//! The files of `mapmerge simulate`: each robot's map (ROS map_server YAML + image, and a
//! PNG), the ground-truth world grid, and `truth.json` with the true frame poses.
//!
//! `truth.json`:
//! ```json
//! {"scenario": "scenarios/default.toml", "seed": 42, "resolution": 0.05,
//!  "world": "arena10",
//!  "maps": [{"name": "papa", "type": "papa", "file": "robot0.yaml", "png": "robot0.png",
//!            "frame_in_world": {"x": 2.5, "y": 5.0, "theta": -0.209}}, ...],
//!  "truth": {"file": "world.yaml", "png": "world.png"},
//!  "relative": [{"x": 0, "y": 0, "theta": 0}, {"x": ..., "y": ..., "theta": ...}]}
//! ```
//! `relative[k]` is the pose of map k's frame in map 0's frame — `p_map0 = R(θ)·p_mapk +
//! (x, y)`, metres and radians — the convention of `mapmerge merge --json`.

use super::{NoObserver, SimError, SimObserver, SimOutput, simulate};
use crate::geometry::Pose2;
use crate::grid::png::{PngError, save_png};
use crate::grid::ros::{RosMapError, save_map};
use crate::io::{OutputError, write_atomically};
use crate::scenario::{Scenario, ScenarioError};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Errors of the `simulate` command.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SimulateError {
    /// The scenario file is bad.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The run failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The output directory could not be created.
    #[error("cannot create output directory {path}: {source}")]
    OutDir {
        /// The directory.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// Writing a ROS map failed.
    #[error(transparent)]
    Ros(#[from] RosMapError),
    /// Writing a PNG failed.
    #[error(transparent)]
    Png(#[from] PngError),
    /// Writing `truth.json` failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// Serialising `truth.json` failed.
    #[error("cannot write truth.json: {0}")]
    Json(String),
}

/// A pose as written in `truth.json` (metres, radians).
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct JsonPose {
    /// Translation x, metres.
    pub x: f64,
    /// Translation y, metres.
    pub y: f64,
    /// Rotation, radians.
    pub theta: f64,
}

impl From<Pose2> for JsonPose {
    fn from(p: Pose2) -> Self {
        JsonPose {
            x: p.x,
            y: p.y,
            theta: p.theta,
        }
    }
}

#[derive(Serialize)]
struct JsonMap {
    name: String,
    #[serde(rename = "type")]
    kind: &'static str,
    file: String,
    png: String,
    frame_in_world: JsonPose,
}

#[derive(Serialize)]
struct JsonFiles {
    file: String,
    png: String,
}

#[derive(Serialize)]
struct TruthJson {
    scenario: String,
    world: String,
    seed: u64,
    resolution: f64,
    maps: Vec<JsonMap>,
    truth: JsonFiles,
    relative: Vec<JsonPose>,
}

/// Writes the maps, the ground truth and `truth.json` of a run into `dir` (which must exist);
/// returns the paths written (the ROS image files next to the YAML are not listed).
pub fn write_outputs(
    scenario: &Scenario,
    out: &SimOutput,
    dir: &Path,
) -> Result<Vec<PathBuf>, SimulateError> {
    let mut written = Vec::new();
    let mut maps = Vec::new();
    for (k, r) in out.robots.iter().enumerate() {
        let yaml = format!("robot{k}.yaml");
        let png = format!("robot{k}.png");
        save_map(&r.map, &dir.join(&yaml))?;
        save_png(&r.map, &dir.join(&png))?;
        written.push(dir.join(&yaml));
        written.push(dir.join(&png));
        maps.push(JsonMap {
            name: r.name.clone(),
            kind: r.kind.name(),
            file: yaml,
            png,
            frame_in_world: r.frame_in_world.into(),
        });
    }
    save_map(&out.truth, &dir.join("world.yaml"))?;
    save_png(&out.truth, &dir.join("world.png"))?;
    written.push(dir.join("world.yaml"));
    written.push(dir.join("world.png"));
    let truth = TruthJson {
        scenario: scenario.name.clone(),
        world: scenario.world.name.clone(),
        seed: out.seed,
        resolution: out.resolution,
        maps,
        truth: JsonFiles {
            file: "world.yaml".into(),
            png: "world.png".into(),
        },
        relative: (0..out.robots.len())
            .map(|k| out.relative_truth(k).into())
            .collect(),
    };
    let text =
        serde_json::to_string_pretty(&truth).map_err(|e| SimulateError::Json(e.to_string()))?;
    let path = dir.join("truth.json");
    write_atomically::<SimulateError>(&path, |w| {
        w.write_all(text.as_bytes())
            .and_then(|_| w.write_all(b"\n"))
            .map_err(|source| {
                OutputError::Io {
                    path: path.clone(),
                    source,
                }
                .into()
            })
    })?;
    written.push(path);
    Ok(written)
}

/// Options of `mapmerge simulate`.
#[derive(Debug, Clone)]
pub struct SimulateOptions {
    /// The scenario file.
    pub scenario: PathBuf,
    /// Output directory (created if missing).
    pub out: PathBuf,
    /// Overrides the scenario's seed.
    pub seed: Option<u64>,
    /// No progress bar.
    pub quiet: bool,
}

/// What `mapmerge simulate` did.
#[derive(Debug, Clone)]
pub struct SimulateReport {
    /// Files written.
    pub written: Vec<PathBuf>,
    /// The seed used.
    pub seed: u64,
    /// Simulated seconds.
    pub simulated_s: f64,
}

struct Progress(ProgressBar);

impl SimObserver for Progress {
    fn on_progress(&mut self, t: f64, _total: f64) {
        self.0.set_position((t * 10.0) as u64);
    }
}

/// `mapmerge simulate`: loads the scenario, runs it (with a progress bar on stderr when it is
/// a terminal and not `quiet`) and writes the outputs.
pub fn run_simulate(opts: &SimulateOptions) -> Result<SimulateReport, SimulateError> {
    let mut scenario = Scenario::load(&opts.scenario)?;
    if let Some(seed) = opts.seed {
        scenario.seed = seed;
    }
    std::fs::create_dir_all(&opts.out).map_err(|source| SimulateError::OutDir {
        path: opts.out.clone(),
        source,
    })?;
    let total = scenario.end_s();
    let output = if opts.quiet || !std::io::stderr().is_terminal() {
        simulate(&scenario, &mut NoObserver)?
    } else {
        let bar = ProgressBar::with_draw_target(
            Some((total * 10.0) as u64),
            ProgressDrawTarget::stderr(),
        );
        if let Ok(style) =
            ProgressStyle::with_template("simulating {bar:40} {msg} [{elapsed_precise}, eta {eta}]")
        {
            bar.set_style(style);
        }
        bar.set_message(format!("{total:.0} s"));
        let mut p = Progress(bar);
        let out = simulate(&scenario, &mut p)?;
        p.0.finish_and_clear();
        out
    };
    let written = write_outputs(&scenario, &output, &opts.out)?;
    Ok(SimulateReport {
        written,
        seed: scenario.seed,
        simulated_s: total,
    })
}
