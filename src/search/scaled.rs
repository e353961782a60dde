//! Scaled search coordinates shared by the strategies of the paper's Table 1, and the
//! samples and Gaussian steps those strategies take in them.
//!
//! A candidate `(cx, cy, θ)` of a [`SearchSpace`] mixes metres and radians, so no single
//! step size or covariance suits both. The strategies work in *scaled* coordinates
//! `u = (ux, uy, uθ)` instead:
//! - `ux = (cx − x₀) / res`, `uy = (cy − y₀) / res`: cells of map 1 from the lower-left corner
//!   of the box;
//! - `uθ = (θ − θ₀) / ρ`: *rotation units*, where one unit `ρ = res / r` turns the farthest
//!   known cell of map 2 (at distance `r` from the pivot) by one cell.
//!
//! So a unit step along any axis moves some of map 2's known cells by about one cell, and one
//! isotropic Σ (the paper's definition 7) or one `Δs` (Algorithms 2–3) makes sense for
//! translation and rotation alike. For a 100-cell map one rotation unit is about 0.8°; for
//! the 450 × 300 real maps about 0.2°.
//!
//! **Staying in S.** [`Scaled::fold`] keeps candidates inside the box: θ wraps when the box
//! spans the whole circle (otherwise it is reflected like x and y), and x and y are
//! *reflected* at the walls (`x₀ − d ↦ x₀ + d`). Reflection rather than clamping keeps a
//! random walk's proposal density smooth near the walls instead of piling samples on them.

use super::{Problem, SearchSpace, known_box};
use crate::geometry::Pose2;
use rand::RngExt;
use rand_distr::StandardNormal;
use std::f64::consts::PI;

/// A [`SearchSpace`] in scaled coordinates; see the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scaled {
    space: SearchSpace,
    rotation_unit: f64,
    hi: [f64; 3],
    wraps: bool,
}

impl Scaled {
    /// The scaled coordinates of `space` for `problem`: the rotation unit is computed from
    /// map 2's known cells about `space.pivot`.
    pub fn new(problem: &Problem, space: &SearchSpace) -> Scaled {
        let (lo, hi) = known_box(problem.m2);
        let mut r = 0.0f64;
        for x in [lo[0], hi[0]] {
            for y in [lo[1], hi[1]] {
                r = r.max((x - space.pivot[0]).hypot(y - space.pivot[1]));
            }
        }
        Self::with_radius(space, r)
    }

    /// The scaled coordinates of `space` when the farthest known cell of map 2 lies `radius`
    /// metres from the pivot (a radius below one cell counts as one cell).
    pub fn with_radius(space: &SearchSpace, radius: f64) -> Scaled {
        let res = space.resolution;
        let rotation_unit = res / radius.max(res);
        let span = space.theta[1] - space.theta[0];
        Scaled {
            space: *space,
            rotation_unit,
            hi: [
                ((space.x[1] - space.x[0]) / res).max(0.0),
                ((space.y[1] - space.y[0]) / res).max(0.0),
                (span / rotation_unit).max(0.0),
            ],
            wraps: span >= 2.0 * PI - 1e-9,
        }
    }

    /// The space these coordinates describe.
    pub fn space(&self) -> &SearchSpace {
        &self.space
    }

    /// Radians per rotation unit.
    pub fn rotation_unit(&self) -> f64 {
        self.rotation_unit
    }

    /// The upper corner of the box in scaled coordinates (the lower corner is the origin).
    pub fn extent(&self) -> [f64; 3] {
        self.hi
    }

    /// Whether θ wraps around (the box spans the whole circle).
    pub fn wraps(&self) -> bool {
        self.wraps
    }

    /// The candidate `(cx, cy, θ)` of scaled coordinates `u`.
    pub fn candidate(&self, u: [f64; 3]) -> [f64; 3] {
        let s = &self.space;
        [
            s.x[0] + u[0] * s.resolution,
            s.y[0] + u[1] * s.resolution,
            s.theta[0] + u[2] * self.rotation_unit,
        ]
    }

    /// The scaled coordinates of a candidate `(cx, cy, θ)`, θ taken modulo 2π into the box
    /// when it wraps.
    pub fn scale(&self, c: [f64; 3]) -> [f64; 3] {
        let s = &self.space;
        let mut t = c[2] - s.theta[0];
        if self.wraps {
            t = t.rem_euclid(2.0 * PI);
        }
        [
            (c[0] - s.x[0]) / s.resolution,
            (c[1] - s.y[0]) / s.resolution,
            t / self.rotation_unit,
        ]
    }

    /// The pose of map 2 in map 1 at scaled coordinates `u` (θ wrapped to (−π, π]).
    pub fn pose(&self, u: [f64; 3]) -> Pose2 {
        let c = self.candidate(u);
        self.space.pose(c[0], c[1], c[2]).normalized()
    }

    /// The scaled coordinates of a pose of map 2 in map 1.
    pub fn of_pose(&self, pose: &Pose2) -> [f64; 3] {
        self.scale(self.space.candidate(pose))
    }

    /// `u` brought inside the box: θ wrapped (or reflected if the box does not span the
    /// circle), x and y reflected at the walls; see the module docs.
    pub fn fold(&self, u: [f64; 3]) -> [f64; 3] {
        let mut out = [0.0; 3];
        for a in 0..3 {
            out[a] = if a == 2 && self.wraps {
                let period = self.hi[2];
                if period > 0.0 {
                    u[2].rem_euclid(period)
                } else {
                    0.0
                }
            } else {
                reflect(u[a], self.hi[a])
            };
        }
        out
    }

    /// A point drawn uniformly in the box (the paper's "uniformly picked over S").
    pub fn uniform<R: RngExt + ?Sized>(&self, rng: &mut R) -> [f64; 3] {
        let mut u = [0.0; 3];
        for (a, v) in u.iter_mut().enumerate() {
            *v = rng.random::<f64>() * self.hi[a];
        }
        self.fold(u)
    }

    /// The distance between two scaled points, θ taken the short way round when it wraps.
    pub fn distance(&self, a: [f64; 3], b: [f64; 3]) -> f64 {
        let d = self.delta(a, b);
        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
    }

    /// `b − a`, with the θ component taken the short way round when θ wraps.
    pub fn delta(&self, a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
        let mut d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        if self.wraps && self.hi[2] > 0.0 {
            let p = self.hi[2];
            d[2] = (d[2] + p / 2.0).rem_euclid(p) - p / 2.0;
        }
        d
    }
}

/// `v` reflected into `[0, hi]` (any number of bounces).
fn reflect(v: f64, hi: f64) -> f64 {
    if hi <= 0.0 {
        return 0.0;
    }
    let m = v.rem_euclid(2.0 * hi);
    if m > hi { 2.0 * hi - m } else { m }
}

/// A point in scaled coordinates with its ψ (the samples of hill climbing and annealing).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sample {
    pub(crate) u: [f64; 3],
    pub(crate) psi: f64,
}

/// A hashable key of a scaled point (1e-6 units), to recognise a candidate seen before.
pub(crate) fn key(u: [f64; 3]) -> [i64; 3] {
    u.map(|v| (v * 1e6).round() as i64)
}

/// A draw of `N(μ, σ²·I)` in three dimensions (a step of the Gaussian random walks).
pub(crate) fn gaussian<R: RngExt + ?Sized>(rng: &mut R, mu: [f64; 3], sigma: f64) -> [f64; 3] {
    let mut v = mu;
    for x in &mut v {
        let z: f64 = rng.sample(StandardNormal);
        *x += sigma * z;
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn space() -> SearchSpace {
        SearchSpace {
            pivot: [1.0, 2.0],
            x: [-1.0, 4.0],
            y: [0.5, 3.0],
            theta: [0.0, 2.0 * PI],
            resolution: 0.05,
        }
    }

    #[test]
    fn scaling_round_trips_and_units_are_cells() {
        let s = Scaled::with_radius(&space(), 2.5);
        assert!((s.rotation_unit() - 0.02).abs() < 1e-12);
        assert!((s.extent()[0] - 100.0).abs() < 1e-9);
        assert!((s.extent()[1] - 50.0).abs() < 1e-9);
        let u = [12.5, 7.25, 100.0];
        let p = s.pose(u);
        let back = s.of_pose(&p);
        for a in 0..3 {
            assert!((back[a] - u[a]).abs() < 1e-9, "{back:?}");
        }
        // One unit of x moves the pivot by one cell.
        let q = s.pose([13.5, 7.25, 100.0]);
        let (c1, c2) = (s.candidate(u), s.candidate([13.5, 7.25, 100.0]));
        assert!((c2[0] - c1[0] - 0.05).abs() < 1e-12);
        assert!((q.theta - p.theta).abs() < 1e-12);
    }

    #[test]
    fn fold_reflects_translations_and_wraps_rotation() {
        let s = Scaled::with_radius(&space(), 2.5);
        let period = s.extent()[2];
        let f = s.fold([-3.0, 53.0, period + 4.0]);
        assert!((f[0] - 3.0).abs() < 1e-9);
        assert!((f[1] - 47.0).abs() < 1e-9);
        assert!((f[2] - 4.0).abs() < 1e-9);
        let f = s.fold([250.0, -120.0, -1.0]);
        assert!((f[0] - 50.0).abs() < 1e-9 && (f[1] - 20.0).abs() < 1e-9);
        assert!((f[2] - (period - 1.0)).abs() < 1e-9);
        // The short way round.
        let d = s.delta([0.0, 0.0, 1.0], [0.0, 0.0, period - 1.0]);
        assert!((d[2] + 2.0).abs() < 1e-9);
    }

    #[test]
    fn a_partial_circle_reflects_theta() {
        let mut sp = space();
        sp.theta = [0.5, 1.0];
        let s = Scaled::with_radius(&sp, 2.5);
        assert!(!s.wraps());
        let f = s.fold([0.0, 0.0, -2.0]);
        assert!((f[2] - 2.0).abs() < 1e-9);
    }
}
