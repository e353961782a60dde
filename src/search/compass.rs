//! Compass (pattern) search: the local search below a lattice (beyond the paper), shared by
//! the exact strategies' refinement and the merge's and the development set's polishing.
//!
//! From a point of `(cx, cy, θ)`-like coordinates, each round tries a step down and up each
//! axis in turn (x, y, θ), moving at once to every trial point that is taken; a round that
//! takes none halves every step; the search ends when the first step falls below its
//! minimum. A point already tried is not tried again: after a move, the way back is the
//! point the search came from, and a fifth to a third of a refinement's trials are such
//! returns.

use super::lattice::Lattice;
use super::{Evaluator, Scored};

/// The compass search from `start` with steps `step`, until `step[0] < min_step`.
/// `try_point(q)` says whether trial point `q` is taken (`Some(true)`), not taken
/// (`Some(false)`), or whether the search stops there (`None`). Returns the last point taken
/// (`start` if none).
///
/// `try_point` is asked once per point (`start` counts as tried): a point tried again is not
/// taken. That is what asking again would answer when a point is taken only if it is better
/// than every point taken before it, which is how every caller decides.
pub fn compass(
    start: [f64; 3],
    mut step: [f64; 3],
    min_step: f64,
    mut try_point: impl FnMut([f64; 3]) -> Option<bool>,
) -> [f64; 3] {
    let mut c = start;
    // A search tries a few dozen points: a list is the cheapest set.
    let mut tried = vec![start];
    while step[0] >= min_step {
        let mut moved = false;
        for axis in 0..3 {
            for sign in [-1.0, 1.0] {
                let mut q = c;
                q[axis] += sign * step[axis];
                if tried.contains(&q) {
                    continue;
                }
                tried.push(q);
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

    /// No point is asked twice, and the search ends where one that asks again ends, on a
    /// bumpy function whose walk moves back and forth.
    #[test]
    fn asks_each_point_once_and_ends_where_asking_again_ends() {
        let f = |q: [f64; 3]| {
            (q[0] - 0.3).powi(2)
                + (q[1] + 0.7).powi(2)
                + (q[2] - 0.1).powi(2)
                + 0.05 * (9.0 * q[0]).sin() * (7.0 * q[1]).cos()
        };
        // The same search asking every trial point, as a reference.
        let reference = |start: [f64; 3]| {
            let (mut c, mut step, mut best) = (start, [0.5; 3], f(start));
            let mut asked = 0;
            while step[0] >= 1e-3 {
                let mut moved = false;
                for axis in 0..3 {
                    for sign in [-1.0, 1.0] {
                        let mut q = c;
                        q[axis] += sign * step[axis];
                        asked += 1;
                        if f(q) < best {
                            (c, best, moved) = (q, f(q), true);
                        }
                    }
                }
                if !moved {
                    step.iter_mut().for_each(|s| *s *= 0.5);
                }
            }
            (c, asked)
        };
        for start in [[0.0; 3], [1.0, -1.0, 0.5], [-0.4, 0.2, -0.9]] {
            let mut best = f(start);
            let mut tried: Vec<[f64; 3]> = Vec::new();
            let end = compass(start, [0.5; 3], 1e-3, |q| {
                tried.push(q);
                let better = f(q) < best;
                if better {
                    best = f(q);
                }
                Some(better)
            });
            let (want, asked) = reference(start);
            assert_eq!(end, want);
            assert!(!tried.contains(&start));
            assert!(
                tried
                    .iter()
                    .enumerate()
                    .all(|(k, q)| !tried[..k].contains(q))
            );
            // The walk went back over its steps: asking again would cost more.
            assert!(tried.len() < asked, "{} of {asked}", tried.len());
        }
    }
}
