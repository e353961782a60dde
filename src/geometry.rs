//! Rigid planar poses (`Pose2`) and the frame convention shared by every stage.
//!
//! A pose "of B in A" maps coordinates in frame B to coordinates in frame A:
//! `p_A = R(θ)·p_B + t`, with `t = (x, y)` in metres and `θ` in radians, counter-clockwise.
//! This is the transformation `TR_{tx,ty,θ}` of the paper's Definition 2 (eq. 1).

use nalgebra::{Isometry2, Point2, Vector2};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A rigid transformation of the plane: rotation by `theta` (radians, counter-clockwise)
/// followed by translation by `(x, y)` (metres). See the module docs for the convention.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose2 {
    /// Translation along x, metres.
    pub x: f64,
    /// Translation along y, metres.
    pub y: f64,
    /// Rotation, radians, counter-clockwise.
    pub theta: f64,
}

/// A [`Pose2`] with its sine and cosine computed once ([`Pose2::point_transform`]):
/// [`PointTransform::apply`] gives what [`Pose2::apply`] gives, bit for bit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointTransform {
    sin: f64,
    cos: f64,
    x: f64,
    y: f64,
}

impl PointTransform {
    /// `R(θ)·p + t` (eq. 1).
    #[inline]
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = (self.sin, self.cos);
        [c * p[0] - s * p[1] + self.x, s * p[0] + c * p[1] + self.y]
    }
}

impl Pose2 {
    /// The identity pose.
    pub const IDENTITY: Pose2 = Pose2 {
        x: 0.0,
        y: 0.0,
        theta: 0.0,
    };

    /// A pose from its translation (metres) and rotation (radians).
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        Pose2 { x, y, theta }
    }

    /// The same pose as a nalgebra isometry.
    pub fn to_isometry(&self) -> Isometry2<f64> {
        Isometry2::new(Vector2::new(self.x, self.y), self.theta)
    }

    /// The pose of a nalgebra isometry; θ is wrapped to (-π, π].
    pub fn from_isometry(iso: &Isometry2<f64>) -> Self {
        Pose2 {
            x: iso.translation.x,
            y: iso.translation.y,
            theta: wrap_angle(iso.rotation.angle()),
        }
    }

    /// Applies the pose to a point: `R(θ)·p + t` (eq. 1).
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        self.point_transform().apply(p)
    }

    /// The pose ready to move many points: its sine and cosine computed once.
    pub fn point_transform(&self) -> PointTransform {
        let (sin, cos) = self.theta.sin_cos();
        PointTransform {
            sin,
            cos,
            x: self.x,
            y: self.y,
        }
    }

    /// Rotates a vector by θ without translating it.
    pub fn rotate(&self, v: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.theta.sin_cos();
        [c * v[0] - s * v[1], s * v[0] + c * v[1]]
    }

    /// Composition `self ∘ other`: if `other` is the pose of C in B and `self` the pose of
    /// B in A, the result is the pose of C in A.
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        Pose2::from_isometry(&(self.to_isometry() * other.to_isometry()))
    }

    /// The inverse pose: if `self` is the pose of B in A, the result is the pose of A in B.
    pub fn inverse(&self) -> Pose2 {
        Pose2::from_isometry(&self.to_isometry().inverse())
    }

    /// Distance between the translations, metres.
    pub fn translation_distance(&self, other: &Pose2) -> f64 {
        (Point2::new(self.x, self.y) - Point2::new(other.x, other.y)).norm()
    }

    /// Distance between where the two poses put `point` (a point of the moved frame),
    /// metres.
    pub fn distance_at(&self, other: &Pose2, point: [f64; 2]) -> f64 {
        let (a, b) = (self.apply(point), other.apply(point));
        (a[0] - b[0]).hypot(a[1] - b[1])
    }

    /// Absolute difference of the rotations, wrapped to [0, π], radians.
    pub fn rotation_distance(&self, other: &Pose2) -> f64 {
        wrap_angle(self.theta - other.theta).abs()
    }

    /// This pose with θ wrapped to (-π, π].
    pub fn normalized(&self) -> Pose2 {
        Pose2::new(self.x, self.y, wrap_angle(self.theta))
    }
}

/// Wraps an angle to (-π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let mut r = a.rem_euclid(2.0 * PI);
    if r > PI {
        r -= 2.0 * PI;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 2], b: [f64; 2]) -> bool {
        (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9
    }

    #[test]
    fn apply_rotates_counter_clockwise_then_translates() {
        let p = Pose2::new(1.0, 2.0, PI / 2.0);
        assert!(close(p.apply([1.0, 0.0]), [1.0, 3.0]));
    }

    #[test]
    fn compose_and_inverse_agree_with_apply() {
        let a = Pose2::new(0.3, -1.2, 0.7);
        let b = Pose2::new(-2.0, 0.5, -2.9);
        let q = [0.25, -0.75];
        assert!(close(a.compose(&b).apply(q), a.apply(b.apply(q))));
        assert!(close(a.inverse().apply(a.apply(q)), q));
        let id = a.compose(&a.inverse());
        assert!(id.x.abs() < 1e-12 && id.y.abs() < 1e-12 && id.theta.abs() < 1e-12);
    }

    #[test]
    fn wrap_angle_range() {
        for k in -20..20 {
            let a = k as f64 * 0.9;
            let w = wrap_angle(a);
            assert!(w > -PI - 1e-12 && w <= PI + 1e-12);
            assert!(((a - w) / (2.0 * PI)).round() * 2.0 * PI - (a - w) < 1e-9);
        }
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
    }
}
