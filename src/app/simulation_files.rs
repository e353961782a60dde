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

use crate::geometry::Pose2;
use crate::grid::ros::{RosMapError, save_map};
use crate::io::{OutputError, write_bytes};
use crate::picture::{PngError, save_png};
use crate::sim::SimOutput;
use serde::Serialize;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Errors writing the files of a run.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum OutputsError {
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
/// `truth.json` names the run's scenario and world as `scenario` and `world`.
pub fn write_outputs(
    scenario: &str,
    world: &str,
    out: &SimOutput,
    dir: &Path,
) -> Result<Vec<PathBuf>, OutputsError> {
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
        scenario: scenario.to_string(),
        world: world.to_string(),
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
        serde_json::to_string_pretty(&truth).map_err(|e| OutputsError::Json(e.to_string()))?;
    let path = dir.join("truth.json");
    write_bytes(&path, format!("{text}\n").as_bytes())?;
    written.push(path);
    Ok(written)
}
