//! `mapmerge info` (describe a ROS map) and `mapmerge psi` (ψ, ω and the overlap of one map
//! at a given pose in another).

use crate::geometry::Pose2;
use crate::grid::{ClassCounts, ros};
use crate::metric::{self, DistanceKind, MetricError, PsiReport};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// What `mapmerge info` reports about a map.
#[derive(Debug, Clone)]
pub struct InfoReport {
    /// The map's YAML file.
    pub map: PathBuf,
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Metres per cell.
    pub resolution: f64,
    /// The lower-left corner of cell (0, 0) in the map's frame, metres.
    pub origin: [f64; 2],
    /// Width and height, metres.
    pub extent: [f64; 2],
    /// Free, occupied and unknown cells.
    pub counts: ClassCounts,
    /// The known cells' span `(i0, j0, i1, j1)`, inclusive, if any cell is known.
    pub known_bounds: Option<(usize, usize, usize, usize)>,
}

/// Runs `mapmerge info`: loads the map and counts its cells.
pub fn info(map: &Path) -> Result<InfoReport, ros::RosMapError> {
    let grid = ros::load_map(map)?;
    Ok(InfoReport {
        map: map.to_path_buf(),
        width: grid.width(),
        height: grid.height(),
        resolution: grid.resolution(),
        origin: grid.origin(),
        extent: grid.extent(),
        counts: grid.counts(),
        known_bounds: grid.known_bounds(),
    })
}

impl InfoReport {
    /// The `--json` object.
    pub fn json(&self) -> serde_json::Value {
        let c = &self.counts;
        serde_json::json!({
            "map": self.map,
            "width": self.width,
            "height": self.height,
            "resolution": self.resolution,
            "origin": self.origin,
            "free": c.free,
            "occupied": c.occupied,
            "unknown": c.unknown,
            "known_bounds": self.known_bounds.map(|(i0, j0, i1, j1)| [i0, j0, i1, j1]),
        })
    }

    /// The text report, one line per field.
    pub fn text(&self) -> String {
        let c = &self.counts;
        let mut s = format!("map:        {}\n", self.map.display());
        s += &format!(
            "size:       {} × {} cells ({:.2} m × {:.2} m)\n",
            self.width, self.height, self.extent[0], self.extent[1]
        );
        s += &format!("resolution: {} m/cell\n", self.resolution);
        s += &format!("origin:     ({}, {}) m\n", self.origin[0], self.origin[1]);
        s += &format!("free:       {}\n", c.free);
        s += &format!("occupied:   {}\n", c.occupied);
        s += &format!("unknown:    {}\n", c.unknown);
        if let Some((i0, j0, i1, j1)) = self.known_bounds {
            s += &format!("known cells span columns {i0}..={i1}, rows {j0}..={j1}\n");
        }
        s
    }
}

/// What `mapmerge psi` is asked to compare.
#[derive(Debug, Clone)]
pub struct PsiOptions {
    /// Map A (the reference frame).
    pub a: PathBuf,
    /// Map B (the map that is moved).
    pub b: PathBuf,
    /// The pose of B's frame in A's frame.
    pub pose: Pose2,
    /// The distance of ψ.
    pub distance: DistanceKind,
}

/// Errors of `mapmerge psi`.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum PsiCommandError {
    /// A map cannot be read (the message names the file).
    #[error(transparent)]
    Map(#[from] ros::RosMapError),
    /// The maps cannot be compared.
    #[error("{a} against {b}: {source}", a = .a.display(), b = .b.display())]
    Metric {
        /// Map A.
        a: PathBuf,
        /// Map B.
        b: PathBuf,
        /// Why.
        source: MetricError,
    },
}

/// What `mapmerge psi` found.
#[derive(Debug, Clone)]
pub struct PsiCommandReport(pub PsiReport);

/// Runs `mapmerge psi`: ψ with both evaluators, ω and the overlap.
pub fn psi(options: &PsiOptions) -> Result<PsiCommandReport, PsiCommandError> {
    let a = ros::load_map(&options.a)?;
    let b = ros::load_map(&options.b)?;
    metric::compare(&a, &b, &options.pose, options.distance)
        .map(PsiCommandReport)
        .map_err(|source| PsiCommandError::Metric {
            a: options.a.clone(),
            b: options.b.clone(),
            source,
        })
}

impl PsiCommandReport {
    /// The text report.
    pub fn text(&self) -> String {
        let (r, pose) = (&self.0, &self.0.pose);
        format!(
            "pose of B in A: x = {} m, y = {} m, θ = {} rad\nψ reference: {:.6}\n\
             ψ fast:      {:.6}\nω:           {:.4} over {} cells known in both\n",
            pose.x,
            pose.y,
            pose.theta,
            r.reference.psi,
            r.fast.psi,
            r.reference.omega,
            r.reference.overlap
        )
    }
}
