//! The pose lattice of the exact searches (branch-and-bound, coarse-to-fine, the correlation):
//! candidates `(cx, cy, θ)` of a [`SearchSpace`] one cell apart in translation, anchored on
//! the cell centres of map 1, and a rotation step that moves no known cell of map 2 by more
//! than one cell (beyond the paper; Cartographer's choice).
//!
//! `cx`, `cy` step by one cell, anchored so that at θ = 0 the centres of map 2's cells land
//! exactly on centres of map 1's cells (maps stored in one common frame are matched without
//! resampling); θ steps by `δθ = acos(1 − 1/(2r²))` (rounded down so that it divides the
//! range), `r` the distance in cells from the pivot to the farthest known cell of map 2.

use super::SearchSpace;
use crate::geometry::{Pose2, wrap_angle};
use crate::grid::BeliefGrid;
use std::f64::consts::PI;

/// The pose lattice of the exact searches; see the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lattice {
    /// The space the lattice covers.
    pub space: SearchSpace,
    /// `cx` of translation index 0, metres.
    pub x0: f64,
    /// `cy` of translation index 0, metres.
    pub y0: f64,
    /// Translations along x.
    pub nx: usize,
    /// Translations along y.
    pub ny: usize,
    /// θ of rotation index 0, radians.
    pub theta0: f64,
    /// The rotation step, radians.
    pub dtheta: f64,
    /// Rotations.
    pub ntheta: usize,
}

impl Lattice {
    /// The lattice over `space` for the pair (`m2` moved into `m1`); see the module docs.
    pub fn new(space: &SearchSpace, m1: &BeliefGrid, m2: &BeliefGrid) -> Lattice {
        let res = space.resolution;
        // θ = 0 aligns cell centres when (o2 + c − pivot − o1)/res is an integer.
        let (o1, o2) = (m1.origin(), m2.origin());
        let anchor = [
            o1[0] - o2[0] + space.pivot[0],
            o1[1] - o2[1] + space.pivot[1],
        ];
        let start = |lo: f64, a: f64| a + res * ((lo - a) / res + 1e-9).floor();
        let count = |lo: f64, hi: f64| (((hi - lo) / res + 1e-9).floor().max(0.0)) as usize + 1;
        let x0 = start(space.x[0], anchor[0]);
        let y0 = start(space.y[0], anchor[1]);
        let r = farthest_known_cell(m2, space.pivot).max(1.0);
        let step_max = (1.0 - 1.0 / (2.0 * r * r)).clamp(-1.0, 1.0).acos();
        let span = space.theta[1] - space.theta[0];
        let (ntheta, dtheta) = if span >= 2.0 * PI - 1e-9 {
            let n = (2.0 * PI / step_max).ceil().max(1.0) as usize;
            (n, 2.0 * PI / n as f64)
        } else if span <= 0.0 {
            (1, step_max)
        } else {
            let n = (span / step_max).ceil() as usize;
            (n + 1, span / n as f64)
        };
        Lattice {
            space: *space,
            x0,
            y0,
            nx: count(x0, space.x[1]),
            ny: count(y0, space.y[1]),
            theta0: space.theta[0],
            dtheta,
            ntheta,
        }
    }

    /// Number of poses.
    pub fn len(&self) -> u64 {
        self.nx as u64 * self.ny as u64 * self.ntheta as u64
    }

    /// Whether the lattice has no pose (never: every dimension has at least one step).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `cx` of translation index `a`, metres.
    pub fn cx(&self, a: usize) -> f64 {
        self.x0 + a as f64 * self.space.resolution
    }

    /// `cy` of translation index `b`, metres.
    pub fn cy(&self, b: usize) -> f64 {
        self.y0 + b as f64 * self.space.resolution
    }

    /// θ of rotation index `k`, radians.
    pub fn theta(&self, k: usize) -> f64 {
        self.theta0 + k as f64 * self.dtheta
    }

    /// Whether the rotations cover the whole circle (index `ntheta` is index 0 again).
    pub fn wraps(&self) -> bool {
        self.space.theta[1] - self.space.theta[0] >= 2.0 * PI - 1e-9
    }

    /// The rotation index nearest θ: in `0..ntheta` when the lattice wraps, else possibly
    /// outside it.
    pub fn nearest_rotation(&self, theta: f64) -> i64 {
        let steps = if self.wraps() {
            wrap_angle(theta - self.theta0).rem_euclid(2.0 * PI) / self.dtheta
        } else {
            (theta - self.theta0) / self.dtheta
        };
        let k = steps.round() as i64;
        if self.wraps() {
            k.rem_euclid(self.ntheta as i64)
        } else {
            k
        }
    }

    /// The pose (θ wrapped to (−π, π]) of lattice point `(k, a, b)`.
    pub fn pose(&self, k: usize, a: usize, b: usize) -> Pose2 {
        self.space
            .pose(self.cx(a), self.cy(b), self.theta(k))
            .normalized()
    }
}

/// Distance in cells from `pivot` (metres, m2's frame) to the farthest known cell centre.
fn farthest_known_cell(m: &BeliefGrid, pivot: [f64; 2]) -> f64 {
    let mut best = 0.0f64;
    // Along a row the distance from the pivot is convex in the column: a row's farthest known
    // cell is its first or its last.
    for (j, row) in m.cells().chunks_exact(m.width().max(1)).enumerate() {
        let (Some(first), Some(last)) = (
            row.iter().position(|&v| v != 0),
            row.iter().rposition(|&v| v != 0),
        ) else {
            continue;
        };
        for i in [first, last] {
            let c = m.cell_center(i, j);
            best = best.max((c[0] - pivot[0]).hypot(c[1] - pivot[1]));
        }
    }
    best / m.resolution()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The farthest known cell, from each row's first and last known cells, is the farthest of
    /// all of them, bit for bit, from pivots inside and outside the map.
    #[test]
    fn the_farthest_known_cell_is_the_farthest_of_all() {
        let world = crate::synthetic::rooms(40, 30, 0.1, 5);
        let view = crate::synthetic::keep_window(&world, 5, 3, 30, 20);
        for m in [&world, &view] {
            for pivot in [[0.0, 0.0], [1.7, 1.1], [-3.0, 8.0], [9.0, -2.0]] {
                let mut best = 0.0f64;
                for j in 0..m.height() {
                    for i in 0..m.width() {
                        if m.get(i, j) != 0 {
                            let c = m.cell_center(i, j);
                            best = best.max((c[0] - pivot[0]).hypot(c[1] - pivot[1]));
                        }
                    }
                }
                let want = best / m.resolution();
                assert_eq!(farthest_known_cell(m, pivot).to_bits(), want.to_bits());
            }
        }
    }
}
