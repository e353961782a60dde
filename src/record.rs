//! Rerun recordings (`.rrd`): the arena, the robots, their maps growing, the search and the
//! result, laid out by a blueprint. The recorder only observes: nothing depends on it, and a
//! run without one costs nothing.
//!
//! Entity layout (all in metres, in the world frame where a world exists, else in map 1's):
//! - `world/walls` — obstacle outlines; `world/<robot>/true`, `world/<robot>/odometry` —
//!   trajectories; `world/<robot>/pose`, `world/<robot>/scan` — the pose and laser hits now;
//! - `maps/<robot>` — each partial map, as a `GridMap` placed by its true frame pose;
//! - `search/<pair>/candidate` (2D) and `search/<pair>/psi/{current,best}` (time series) on
//!   the `search_step` timeline (the paper's Fig. 6d);
//! - `result/merged`, `result/overlay`, `result/true_pose`, `result/found_pose`,
//!   `result/summary`.

use crate::geometry::Pose2;
use crate::grid::BeliefGrid;
use crate::grid::PALETTE;
use crate::metric::Evaluation;
use crate::search::{Scored, SearchObserver};
use rerun::blueprint::{
    Blueprint, ContainerLike, Horizontal, Spatial2DView, TextDocumentView, TimeSeriesView, Vertical,
};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Errors writing a recording.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum RecordError {
    /// The rerun SDK refused to create or write the file.
    #[error("cannot write recording {path}: {message}")]
    Rerun {
        /// The `.rrd` path.
        path: PathBuf,
        /// What rerun said.
        message: String,
    },
}

/// A recording being written; finish it with [`Recorder::finish`] so the footer is written.
pub struct Recorder {
    rec: rerun::RecordingStream,
    path: PathBuf,
    /// The temporary file rerun writes; renamed to `path` by `finish`.
    tmp: PathBuf,
}

impl Recorder {
    /// Starts a recording saved to `path` with mapmerge's blueprint. The file appears only
    /// when the recording is finished (written to a temporary name, then renamed).
    pub fn create(path: &Path) -> Result<Recorder, RecordError> {
        let tmp = path.with_extension("rrd.partial");
        let rec = rerun::RecordingStreamBuilder::new("mapmerge")
            .with_blueprint(blueprint())
            .save(&tmp)
            .map_err(|e| RecordError::Rerun {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        Ok(Recorder {
            rec,
            path: path.to_path_buf(),
            tmp,
        })
    }

    fn err(&self, e: impl std::fmt::Display) -> RecordError {
        RecordError::Rerun {
            path: self.path.clone(),
            message: e.to_string(),
        }
    }

    /// The underlying stream, for callers that log more.
    pub fn stream(&self) -> &rerun::RecordingStream {
        &self.rec
    }

    /// Sets the simulated time for what is logged next, seconds.
    pub fn set_sim_time(&self, t: f64) {
        self.rec.set_duration_secs("sim_time", t);
    }

    /// Logs obstacle outlines (closed or open polylines, metres) once, statically.
    pub fn log_walls(&self, outlines: &[Vec<[f64; 2]>]) -> Result<(), RecordError> {
        let strips: Vec<Vec<[f32; 2]>> = outlines.iter().map(|o| to_f32(o)).collect();
        self.rec
            .log_static(
                "world/walls",
                &rerun::LineStrips2D::new(strips)
                    .with_radii([0.02])
                    .with_colors([rerun::Color::from_rgb(90, 90, 90)]),
            )
            .map_err(|e| self.err(e))
    }

    /// Logs a robot at the current sim time: true pose, estimated pose (world frame), the laser
    /// hits (world frame).
    pub fn log_robot(
        &self,
        robot: usize,
        name: &str,
        true_pose: &Pose2,
        estimated_pose: &Pose2,
        scan_world: &[[f64; 2]],
    ) -> Result<(), RecordError> {
        let c = color(robot);
        let heading = |p: &Pose2| {
            let d = p.rotate([0.3, 0.0]);
            [d[0] as f32, d[1] as f32]
        };
        self.rec
            .log(
                format!("world/{name}/pose"),
                &rerun::Arrows2D::from_vectors([heading(true_pose), heading(estimated_pose)])
                    .with_origins([xy(true_pose), xy(estimated_pose)])
                    .with_colors([c, rerun::Color::from_rgb(120, 120, 120)])
                    .with_labels([format!("{name} (true)"), format!("{name} (odometry)")]),
            )
            .map_err(|e| self.err(e))?;
        self.rec
            .log(
                format!("world/{name}/scan"),
                &rerun::Points2D::new(to_f32(scan_world))
                    .with_radii([0.025])
                    .with_colors([c]),
            )
            .map_err(|e| self.err(e))
    }

    /// Logs a robot's true and odometry trajectories so far (world frame).
    pub fn log_trajectories(
        &self,
        robot: usize,
        name: &str,
        true_path: &[[f64; 2]],
        odometry_path: &[[f64; 2]],
    ) -> Result<(), RecordError> {
        let c = color(robot);
        for (leaf, path, col, r) in [
            ("true", true_path, c, 0.02),
            (
                "odometry",
                odometry_path,
                rerun::Color::from_rgb(130, 130, 130),
                0.015,
            ),
        ] {
            self.rec
                .log(
                    format!("world/{name}/{leaf}"),
                    &rerun::LineStrips2D::new([to_f32(path)])
                        .with_radii([r])
                        .with_colors([col]),
                )
                .map_err(|e| self.err(e))?;
        }
        Ok(())
    }

    /// Logs a belief grid as a `GridMap` at `entity`, its frame placed by `frame_pose`.
    pub fn log_grid(
        &self,
        entity: &str,
        grid: &BeliefGrid,
        frame_pose: &Pose2,
    ) -> Result<(), RecordError> {
        let corner = frame_pose.apply(grid.origin());
        let cells: Vec<u8> = grid.cells().iter().map(|&b| ros_occupancy(b)).collect();
        let format = rerun::components::ImageFormat::from_color_model(
            [grid.width() as u32, grid.height() as u32],
            rerun::ColorModel::L,
            rerun::ChannelDatatype::U8,
        );
        let map = rerun::GridMap::new(cells, format, grid.resolution() as f32)
            .with_translation([corner[0] as f32, corner[1] as f32, 0.0])
            .with_rotation_axis_angle(rerun::RotationAxisAngle::new(
                [0.0, 0.0, 1.0],
                rerun::Angle::from_radians(frame_pose.theta as f32),
            ))
            .with_colormap(rerun::components::Colormap::RvizMap);
        self.rec.log(entity, &map).map_err(|e| self.err(e))
    }

    /// Logs an RGB picture (e.g. an overlay PNG's pixels) at `entity`.
    pub fn log_image(&self, entity: &str, image: &image::RgbImage) -> Result<(), RecordError> {
        self.rec
            .log(
                entity,
                &rerun::Image::from_rgb24(image.as_raw().clone(), [image.width(), image.height()]),
            )
            .map_err(|e| self.err(e))
    }

    /// Logs poses as labelled arrows at `entity` (e.g. the true against the recovered pose).
    pub fn log_poses(
        &self,
        entity: &str,
        poses: &[(Pose2, String)],
        robot: usize,
    ) -> Result<(), RecordError> {
        let c = color(robot);
        let vectors: Vec<[f32; 2]> = poses
            .iter()
            .map(|(p, _)| {
                let d = p.rotate([0.5, 0.0]);
                [d[0] as f32, d[1] as f32]
            })
            .collect();
        self.rec
            .log(
                entity,
                &rerun::Arrows2D::from_vectors(vectors)
                    .with_origins(poses.iter().map(|(p, _)| xy(p)))
                    .with_labels(poses.iter().map(|(_, l)| l.clone()))
                    .with_colors([c]),
            )
            .map_err(|e| self.err(e))
    }

    /// Logs a Markdown text document at `entity`.
    pub fn log_markdown(&self, entity: &str, markdown: &str) -> Result<(), RecordError> {
        self.rec
            .log_static(entity, &rerun::TextDocument::from_markdown(markdown))
            .map_err(|e| self.err(e))
    }

    /// A search observer logging every candidate of the search of `pair` on the
    /// `search_step` timeline.
    pub fn search_observer(&self, pair: &str) -> SearchRecorder<'_> {
        let base = format!("search/{pair}");
        let _ = self.rec.log_static(
            format!("{base}/psi/current"),
            &rerun::SeriesLines::new().with_names(["ψ current"]),
        );
        let _ = self.rec.log_static(
            format!("{base}/psi/best"),
            &rerun::SeriesLines::new().with_names(["ψ best"]),
        );
        SearchRecorder {
            recorder: self,
            base,
            failed: None,
        }
    }

    /// A merge observer recording each pairwise search under `search/map<i>-map<j>`.
    pub fn merge_observer(&self) -> MergeRecorder<'_> {
        MergeRecorder { recorder: self }
    }

    /// Abandons the recording (e.g. when the job it records failed): closes it and removes
    /// its temporary file, so that nothing is left at the final path or beside it.
    pub fn discard(self) {
        let _ = self.rec.flush_blocking();
        let Recorder { rec, tmp, .. } = self;
        drop(rec);
        let _ = std::fs::remove_file(&tmp);
    }

    /// Flushes and closes the recording, then moves it to its final path.
    pub fn finish(self) -> Result<PathBuf, RecordError> {
        self.rec.flush_blocking().map_err(|e| self.err(e))?;
        let Recorder { rec, path, tmp } = self;
        drop(rec);
        std::fs::rename(&tmp, &path).map_err(|e| RecordError::Rerun {
            path: path.clone(),
            message: e.to_string(),
        })?;
        Ok(path)
    }
}

/// Records the pairwise searches of a merge: see [`Recorder::merge_observer`].
pub struct MergeRecorder<'a> {
    recorder: &'a Recorder,
}

impl crate::merge::MergeObserver for MergeRecorder<'_> {
    fn pair(&mut self, i: usize, j: usize) -> Option<Box<dyn SearchObserver + '_>> {
        Some(Box::new(
            self.recorder.search_observer(&format!("map{i}-map{j}")),
        ))
    }
}

/// Records a search: see [`Recorder::search_observer`].
pub struct SearchRecorder<'a> {
    recorder: &'a Recorder,
    base: String,
    failed: Option<RecordError>,
}

impl SearchRecorder<'_> {
    /// The first logging error, if any (observers cannot return errors).
    pub fn error(self) -> Option<RecordError> {
        self.failed
    }
}

impl SearchRecorder<'_> {
    /// Logs search step `k`: ψ of `pose` as the current value, its place, and the best so far
    /// with its place when there is one to show.
    fn log_step(&mut self, k: usize, pose: &Pose2, psi: f64, best: Option<(&Pose2, f64)>) {
        if self.failed.is_some() {
            return;
        }
        let rec = &self.recorder.rec;
        rec.set_time_sequence("search_step", k as i64);
        let mut points = vec![xy(pose)];
        let mut radii = vec![0.04];
        let mut colors = vec![rerun::Color::from_rgb(160, 160, 160)];
        let r = rec
            .log(
                format!("{}/psi/current", self.base),
                &rerun::Scalars::single(psi),
            )
            .and_then(|_| match best {
                Some((best_pose, best_psi)) => {
                    points.push(xy(best_pose));
                    radii.push(0.08);
                    colors.push(rerun::Color::from_rgb(230, 60, 40));
                    rec.log(
                        format!("{}/psi/best", self.base),
                        &rerun::Scalars::single(best_psi),
                    )
                }
                None => Ok(()),
            })
            .and_then(|_| {
                rec.log(
                    format!("{}/candidate", self.base),
                    &rerun::Points2D::new(points)
                        .with_radii(radii)
                        .with_colors(colors),
                )
            });
        if let Err(e) = r {
            self.failed = Some(self.recorder.err(e));
        }
    }
}

impl SearchObserver for SearchRecorder<'_> {
    fn candidate(&mut self, k: usize, pose: &Pose2, evaluation: &Evaluation, best: &Scored) {
        let best = (&best.pose, best.evaluation.psi);
        self.log_step(k, pose, evaluation.psi, Some(best));
    }

    /// A correlated pose: its ψ as the current value and its place, without a new best.
    fn correlated(&mut self, k: usize, pose: &Pose2, psi: f64) {
        self.log_step(k, pose, psi, None);
    }
}

/// Records a simulation as it runs: an observer for [`crate::sim::simulate`]. Robots' poses
/// and scans at laser rate, trajectories every `trajectory_period_s`, maps at the scenario's
/// snapshot rate, all on the `sim_time` timeline.
pub struct SimRecording<'a> {
    recorder: &'a Recorder,
    robots: Vec<RobotTrack>,
    trajectory_period_s: f64,
    failed: Option<RecordError>,
}

#[derive(Default)]
struct RobotTrack {
    name: String,
    frame_in_world: Option<Pose2>,
    true_path: Vec<[f64; 2]>,
    odometry_path: Vec<[f64; 2]>,
    last_logged: f64,
}

impl<'a> SimRecording<'a> {
    /// An observer writing into `recorder`.
    pub fn new(recorder: &'a Recorder) -> Self {
        SimRecording {
            recorder,
            robots: Vec::new(),
            trajectory_period_s: 1.0,
            failed: None,
        }
    }

    fn track(&mut self, robot: usize) -> &mut RobotTrack {
        if self.robots.len() <= robot {
            self.robots.resize_with(robot + 1, RobotTrack::default);
        }
        &mut self.robots[robot]
    }

    fn keep(&mut self, r: Result<(), RecordError>) {
        if let (Err(e), None) = (r, &self.failed) {
            self.failed = Some(e);
        }
    }

    /// Logs the final trajectories and returns the first logging error, if any.
    pub fn finish(mut self) -> Result<(), RecordError> {
        for k in 0..self.robots.len() {
            let t = &self.robots[k];
            let r = self
                .recorder
                .log_trajectories(k, &t.name, &t.true_path, &t.odometry_path);
            self.keep(r);
        }
        self.failed.map_or(Ok(()), Err)
    }
}

impl crate::sim::SimObserver for SimRecording<'_> {
    fn wants_scans(&self) -> bool {
        true
    }

    fn on_scan(&mut self, scan: &crate::sim::ScanFrame) {
        if self.failed.is_some() {
            return;
        }
        let estimate_world = scan.map_in_world.compose(&scan.estimate);
        let period = self.trajectory_period_s;
        let track = self.track(scan.robot);
        if track.name.is_empty() {
            track.name = scan.name.to_string();
        }
        track.frame_in_world = Some(scan.map_in_world);
        track.true_path.push([scan.truth.x, scan.truth.y]);
        track
            .odometry_path
            .push([estimate_world.x, estimate_world.y]);
        let due = scan.t - track.last_logged >= period;
        if due {
            track.last_logged = scan.t;
        }
        self.recorder.set_sim_time(scan.t);
        let r = self.recorder.log_robot(
            scan.robot,
            scan.name,
            &scan.truth,
            &estimate_world,
            scan.hits_world,
        );
        self.keep(r);
        if due {
            let t = &self.robots[scan.robot];
            let r =
                self.recorder
                    .log_trajectories(scan.robot, &t.name, &t.true_path, &t.odometry_path);
            self.keep(r);
        }
    }

    fn on_map(&mut self, robot: usize, t: f64, map: &BeliefGrid) {
        let track = self.track(robot);
        let (Some(frame), false) = (track.frame_in_world, track.name.is_empty()) else {
            return;
        };
        let entity = format!("maps/{}", track.name);
        self.recorder.set_sim_time(t);
        let r = self.recorder.log_grid(&entity, map, &frame);
        self.keep(r);
    }
}

/// The layout: world and maps side by side, the search's ψ below, the result and summary.
fn blueprint() -> Blueprint {
    let views: Vec<ContainerLike> = vec![
        Vertical::new([
            Spatial2DView::new("World: walls, robots, scans")
                .with_origin("/world")
                .into(),
            Spatial2DView::new("Partial maps (true frames)")
                .with_origin("/maps")
                .into(),
        ])
        .into(),
        Vertical::new([
            TimeSeriesView::new("ψ during the search (Fig. 6d)")
                .with_origin("/search")
                .into(),
            Spatial2DView::new("Search candidates")
                .with_origin("/search")
                .into(),
        ])
        .into(),
        Vertical::new([
            Spatial2DView::new("Result").with_origin("/result").into(),
            TextDocumentView::new("Summary")
                .with_origin("/result/summary")
                .into(),
        ])
        .into(),
    ];
    Blueprint::new(Horizontal::new(views))
}

/// ROS `OccupancyGrid` value of a belief: 0 free … 100 occupied, 255 (-1) unknown.
fn ros_occupancy(belief: i16) -> u8 {
    if belief == 0 {
        255
    } else {
        ((255 - belief as i32) * 100 / 510) as u8
    }
}

fn color(k: usize) -> rerun::Color {
    let [r, g, b] = PALETTE[k % PALETTE.len()];
    rerun::Color::from_rgb(r, g, b)
}

fn xy(p: &Pose2) -> [f32; 2] {
    [p.x as f32, p.y as f32]
}

fn to_f32(points: &[[f64; 2]]) -> Vec<[f32; 2]> {
    points.iter().map(|p| [p[0] as f32, p[1] as f32]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::SearchObserver;

    #[test]
    fn occupancy_values_follow_ros() {
        assert_eq!(ros_occupancy(0), 255);
        assert_eq!(ros_occupancy(255), 0);
        assert_eq!(ros_occupancy(-255), 100);
        assert_eq!(ros_occupancy(1), 49);
    }

    #[test]
    fn writes_a_recording_with_every_kind_of_entity() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.rrd");
        let rec = Recorder::create(&path).unwrap();
        assert!(!path.exists(), "the file appears only when finished");
        rec.log_walls(&[vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]])
            .unwrap();
        rec.set_sim_time(0.5);
        let p = Pose2::new(0.2, 0.3, 0.4);
        rec.log_robot(0, "r0", &p, &p, &[[0.5, 0.5]]).unwrap();
        rec.log_trajectories(0, "r0", &[[0.0, 0.0], [0.2, 0.3]], &[[0.0, 0.0]])
            .unwrap();
        let g = crate::synthetic::rooms(30, 20, 0.05, 1);
        rec.log_grid("maps/r0", &g, &p).unwrap();
        let mut obs = rec.search_observer("r0-r1");
        let e = Evaluation {
            psi: 1.0,
            omega: 0.5,
            overlap: 3,
        };
        obs.candidate(
            0,
            &p,
            &e,
            &Scored {
                pose: p,
                evaluation: e,
            },
        );
        assert!(obs.error().is_none());
        rec.log_markdown("result/summary", "# ok").unwrap();
        let out = rec.finish().unwrap();
        let bytes = std::fs::read(&out).unwrap();
        assert!(bytes.len() > 1000, "{} bytes", bytes.len());
        assert!(!dir.path().join("t.rrd.partial").exists());
        verify_with_rerun_cli(&out);
    }

    /// Runs `rerun rrd verify` on a recording when the rerun CLI is installed
    /// (`pip install rerun-sdk==0.36.3`); skips with a message otherwise.
    pub(crate) fn verify_with_rerun_cli(path: &Path) {
        match std::process::Command::new("rerun")
            .args(["rrd", "verify"])
            .arg(path)
            .output()
        {
            Ok(out) => {
                let said = format!(
                    "{}{}",
                    String::from_utf8_lossy(&out.stdout),
                    String::from_utf8_lossy(&out.stderr)
                );
                // A file it cannot read as a recording gives "0 files verified" and exit 0.
                assert!(
                    out.status.success() && said.contains("1 file verified without error"),
                    "rerun rrd verify {} failed: {said}",
                    path.display()
                );
            }
            Err(_) => eprintln!("skipping `rerun rrd verify`: the rerun CLI is not installed"),
        }
    }
}
