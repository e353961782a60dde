//! Shared by the tests of ψ: the two distances, pose lattices and their best pose.

use super::Objective;
use crate::geometry::Pose2;
use crate::metric::DistanceKind;

/// Both distances ψ can be computed with.
pub(super) const KINDS: [DistanceKind; 2] = [DistanceKind::Manhattan, DistanceKind::Euclidean];

/// A lattice of poses around `truth`: ±`n` cells by 1 cell, ±`r` steps of `step` rad.
pub(super) fn lattice(truth: &Pose2, res: f64, n: i32, r: i32, step: f64) -> Vec<Pose2> {
    let mut out = Vec::new();
    for a in -r..=r {
        for dx in -n..=n {
            for dy in -n..=n {
                out.push(Pose2::new(
                    truth.x + dx as f64 * res,
                    truth.y + dy as f64 * res,
                    truth.theta + a as f64 * step,
                ));
            }
        }
    }
    out
}

/// The pose of `poses` with the least ψ, and that ψ.
pub(super) fn argmin(o: &dyn Objective, poses: &[Pose2]) -> (Pose2, f64) {
    poses
        .iter()
        .map(|p| (*p, o.evaluate(p).psi))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap()
}
