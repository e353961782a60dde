//! Scoring recovered poses against ground truth: translation and rotation error, and whether
//! ψ's optimum sits at the truth (ψ at the found pose against ψ at the true pose); and the
//! median that the reports (benchmark, evaluation, scale, sweep) summarise by.

use crate::geometry::Pose2;
use crate::metric::{FastPsi, Objective};
use serde::{Deserialize, Serialize};

/// The median of `values` (the mean of the two middle ones for an even count); `None` when
/// there is none.
pub fn median(values: &[f64]) -> Option<f64> {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(v[n / 2]),
        _ => Some((v[n / 2 - 1] + v[n / 2]) / 2.0),
    }
}

/// How far one recovered pose is from the truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseError {
    /// Distance between the recovered and the true translation, metres.
    pub translation_m: f64,
    /// Absolute rotation difference, degrees, in [0, 180].
    pub rotation_deg: f64,
}

impl PoseError {
    /// The error of `found` against `truth` (both poses of the same frame in the same frame).
    pub fn of(found: &Pose2, truth: &Pose2) -> PoseError {
        PoseError {
            translation_m: found.translation_distance(truth),
            rotation_deg: found.rotation_distance(truth).to_degrees(),
        }
    }

    /// The error of `found` against `truth` where each puts `point` (a point of the moved
    /// frame, e.g. its map's known centre, so that a turn about a far-away origin does not
    /// count as a shift), and their rotation difference.
    pub fn at(found: &Pose2, truth: &Pose2, point: [f64; 2]) -> PoseError {
        PoseError {
            translation_m: found.distance_at(truth, point),
            rotation_deg: found.rotation_distance(truth).to_degrees(),
        }
    }

    /// Whether both errors are within the bounds.
    pub fn within(&self, max_translation_m: f64, max_rotation_deg: f64) -> bool {
        self.translation_m <= max_translation_m && self.rotation_deg <= max_rotation_deg
    }
}

/// ψ at the recovered pose against ψ at the true pose (fast evaluator): a negative
/// `psi_found - psi_true` means the metric prefers the recovered pose to the truth, i.e. the
/// metric's optimum does not sit at the truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PsiAtTruth {
    /// ψ at the recovered pose.
    pub psi_found: f64,
    /// ψ at the true pose.
    pub psi_true: f64,
    /// ω at the true pose.
    pub omega_true: f64,
}

/// Evaluates `objective` (ψ of some `m2` in some `m1`) at the found and at the true pose.
pub fn psi_at_truth(objective: &FastPsi, found: &Pose2, truth: &Pose2) -> PsiAtTruth {
    let fast = objective;
    let t = fast.evaluate(truth);
    PsiAtTruth {
        psi_found: fast.evaluate(found).psi,
        psi_true: t.psi,
        omega_true: t.omega,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metric::DistanceKind;

    #[test]
    fn median_of_odd_even_and_no_values() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&[]), None);
    }

    /// Measured at a point, a turn about that point is no shift there, and a shift is the
    /// same everywhere.
    #[test]
    fn errors_at_a_point() {
        let p = [10.0, -4.0];
        // 180° about p: p stays, the origin moves 2|p|.
        let turned = Pose2::new(2.0 * p[0], 2.0 * p[1], std::f64::consts::PI);
        let e = PoseError::at(&turned, &Pose2::IDENTITY, p);
        assert!(
            e.translation_m < 1e-9 && (e.rotation_deg - 180.0).abs() < 1e-9,
            "{e:?}"
        );
        let far = PoseError::of(&turned, &Pose2::IDENTITY).translation_m;
        assert!((far - 2.0 * p[0].hypot(p[1])).abs() < 1e-9);
        let shifted = Pose2::new(0.3, 0.4, 0.0);
        let e = PoseError::at(&shifted, &Pose2::IDENTITY, p);
        assert!(
            (e.translation_m - 0.5).abs() < 1e-12 && e.rotation_deg == 0.0,
            "{e:?}"
        );
    }

    #[test]
    fn errors_wrap_and_measure() {
        let a = Pose2::new(1.0, 2.0, 179f64.to_radians());
        let b = Pose2::new(1.3, 2.4, -179f64.to_radians());
        let e = PoseError::of(&a, &b);
        assert!((e.translation_m - 0.5).abs() < 1e-12);
        assert!((e.rotation_deg - 2.0).abs() < 1e-9);
        assert!(e.within(0.5, 2.0 + 1e-9));
        assert!(!e.within(0.49, 3.0));
    }

    #[test]
    fn psi_at_truth_is_lower_at_the_truth_of_a_moved_copy() {
        let world = crate::synthetic::padded(&crate::synthetic::rooms(60, 60, 0.05, 3), 20);
        let truth = Pose2::new(0.2, 0.1, 0.3);
        let copy = crate::synthetic::moved_copy(&world, &truth);
        let off = Pose2::new(0.5, 0.1, 0.3);
        let fast =
            FastPsi::overlap_aware(&world, &copy, DistanceKind::Euclidean, 6.0, 3.0).unwrap();
        let r = psi_at_truth(&fast, &off, &truth);
        assert!(r.psi_true < r.psi_found);
        assert!(r.omega_true > 0.95);
    }
}
