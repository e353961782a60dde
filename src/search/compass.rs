//! Compass (pattern) search: the local search below a lattice (beyond the paper), shared by
//! the exact strategies' refinement and the merge's and the development set's polishing.
//!
//! From a point of `(cx, cy, θ)`-like coordinates, each round tries a step down and up each
//! axis in turn (x, y, θ), moving at once to every trial point that is taken; a round that
//! takes none halves every step; the search ends when the first step falls below its
//! minimum.

use super::lattice::Lattice;
use super::{Evaluator, Scored};

/// The compass search from `start` with steps `step`, until `step[0] < min_step`.
/// `try_point(q)` says whether trial point `q` is taken (`Some(true)`), not taken
/// (`Some(false)`), or whether the search stops there (`None`). Returns the last point taken
/// (`start` if none).
pub fn compass(
    start: [f64; 3],
    mut step: [f64; 3],
    min_step: f64,
    mut try_point: impl FnMut([f64; 3]) -> Option<bool>,
) -> [f64; 3] {
    let mut c = start;
    while step[0] >= min_step {
        let mut moved = false;
        for axis in 0..3 {
            for sign in [-1.0, 1.0] {
                let mut q = c;
                q[axis] += sign * step[axis];
                match try_point(q) {
                    None => return c,
                    Some(true) => {
                        c = q;
                        moved = true;
                    }
                    Some(false) => {}
                }
            }
        }
        if !moved {
            for s in &mut step {
                *s *= 0.5;
            }
        }
    }
    c
}

/// The refinement of a lattice winner `win` below `lattice`: the compass search of ψ in
/// candidate coordinates `(cx, cy, θ)` from ± half a cell and ± half a rotation step down to
/// 1/16 of a cell, every trial evaluated through `evaluator` (taken when it lowers ψ; the
/// search stops when the budget is spent).
pub fn refine(evaluator: &mut Evaluator, lattice: &Lattice, win: &Scored) {
    let space = &lattice.space;
    let res = space.resolution;
    let mut best = win.evaluation.psi;
    let step = [0.5 * res, 0.5 * res, 0.5 * lattice.dtheta];
    compass(space.candidate(&win.pose), step, res / 16.0, |q| {
        let e = evaluator.evaluate(space.pose(q[0], q[1], q[2]))?;
        let better = e.psi < best;
        if better {
            best = e.psi;
        }
        Some(better)
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a convex bowl the search walks to the minimum, trying x, y, θ in that order.
    #[test]
    fn walks_down_a_bowl_and_halves_its_steps() {
        let target = [0.3, -0.7, 0.1];
        let f = |q: [f64; 3]| (0..3).map(|a| (q[a] - target[a]).powi(2)).sum::<f64>();
        let mut best = f([0.0; 3]);
        let mut tried = Vec::new();
        let end = compass([0.0; 3], [0.5, 0.5, 0.5], 1e-4, |q| {
            tried.push(q);
            let v = f(q);
            let better = v < best;
            if better {
                best = v;
            }
            Some(better)
        });
        assert!((0..3).all(|a| (end[a] - target[a]).abs() < 1e-3), "{end:?}");
        assert_eq!(tried[0], [-0.5, 0.0, 0.0]);
        assert_eq!(tried[1], [0.5, 0.0, 0.0]);
        // Stopping at once keeps the start.
        assert_eq!(compass([1.0; 3], [0.5; 3], 0.1, |_| None), [1.0; 3]);
    }
}
