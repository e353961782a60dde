//! The neighbourhood of the lattice winner that the runner-up search skips: candidate centre
//! within [`Options::far_cells`] cells **and** rotation within [`Options::far_degrees`].

use super::Options;
use crate::geometry::{Pose2, wrap_angle};
use crate::search::lattice::Lattice;

/// The neighbourhood of the winner the runner-up search skips.
pub(super) struct Near {
    /// The winner's candidate centre, metres.
    c: [f64; 2],
    /// The winner's rotation, radians.
    theta: f64,
    /// "Near" in translation: at most this far from `c`, metres.
    radius: f64,
    /// "Near" in rotation: at most this far from `theta`, radians.
    pub(super) angle: f64,
}

impl Near {
    /// The poses near `winner` by `o`'s `far_cells` and `far_degrees`.
    pub(super) fn new(lattice: &Lattice, winner: &Pose2, o: &Options) -> Near {
        let c = lattice.space.candidate(winner);
        Near {
            c: [c[0], c[1]],
            theta: c[2],
            radius: o.far_cells * lattice.space.resolution,
            angle: o.far_degrees.to_radians(),
        }
    }

    /// Whether lattice pose `pose` is near: centre within the radius, rotation within the
    /// angle.
    pub(super) fn pose_near(&self, lattice: &Lattice, pose: &Pose2) -> bool {
        let c = lattice.space.candidate(pose);
        self.rotation_near(c[2]) && (c[0] - self.c[0]).hypot(c[1] - self.c[1]) <= self.radius
    }

    /// Whether rotation `theta` is within the angle.
    pub(super) fn rotation_near(&self, theta: f64) -> bool {
        wrap_angle(theta - self.theta).abs() <= self.angle
    }

    /// Whether every translation of the box is near (the rotation being near).
    pub(super) fn box_near(
        &self,
        lattice: &Lattice,
        a0: usize,
        a1: usize,
        b0: usize,
        b1: usize,
    ) -> bool {
        let dx = (lattice.cx(a0) - self.c[0])
            .abs()
            .max((lattice.cx(a1) - self.c[0]).abs());
        let dy = (lattice.cy(b0) - self.c[1])
            .abs()
            .max((lattice.cy(b1) - self.c[1]).abs());
        dx.hypot(dy) <= self.radius
    }
}
