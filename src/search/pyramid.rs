//! The map pyramid of the coarse-to-fine searches (beyond the paper): both maps halved level
//! after level, each level with its own fast ψ, and the window a finer level searches around
//! a coarser level's winner.

use super::SearchSpace;
use crate::geometry::Pose2;
use crate::grid::BeliefGrid;
use crate::metric::{DistanceKind, FastPsi, Objective};

/// Translation half-width of a finer level's window, in cells of the coarser level.
pub const COARSE_WINDOW_CELLS: f64 = 2.0;
/// Rotation half-width of a finer level's window, in rotation steps of the coarser level.
pub const COARSE_WINDOW_STEPS: f64 = 2.0;

/// `grid` at half the resolution: coarse cell (i, j) covers fine cells (2i..2i+2, 2j..2j+2)
/// and is occupied if any of them is, else free if any is, else unknown (walls survive);
/// same origin, so the metric frame is unchanged.
pub fn halved(grid: &BeliefGrid) -> BeliefGrid {
    grid.resampled(grid.resolution() * 2.0)
}

/// How many halvings bring both maps to at most `max_known` known cells each.
pub fn levels_for(m1: &BeliefGrid, m2: &BeliefGrid, max_known: usize) -> u8 {
    let known = m1.counts().known().max(m2.counts().known()) as f64;
    let mut n = 0u8;
    while known / 4f64.powi(n as i32) > max_known as f64 && n < 6 {
        n += 1;
    }
    n
}

/// The pair at every level, finest first: `levels + 1` pairs, the first the maps themselves,
/// each next one the previous one [`halved`].
pub fn halvings(m1: &BeliefGrid, m2: &BeliefGrid, levels: u8) -> Vec<(BeliefGrid, BeliefGrid)> {
    let mut pyramid = vec![(m1.clone(), m2.clone())];
    for _ in 0..levels {
        let (a, b) = pyramid.last().expect("non-empty");
        let next = (halved(a), halved(b));
        pyramid.push(next);
    }
    pyramid
}

/// The fast ψ of level `level` (maps `a`, `b` halved `level` times): the caller's ψ with its
/// caps (in cells) scaled to the coarser cells ([`FastPsi::coarsened`]), or the paper's ψ of
/// distance `kind` when `objective` is not a fast ψ.
///
/// # Panics
/// If the maps cannot be compared (callers check the pair first, as every objective does).
pub fn level_objective(
    objective: &dyn Objective,
    a: &BeliefGrid,
    b: &BeliefGrid,
    level: u8,
    kind: DistanceKind,
) -> FastPsi {
    match objective.as_fast_psi() {
        Some(f) => f.coarsened(a, b, level),
        None => FastPsi::new(a, b, kind),
    }
    .expect("the pair was checked by the caller")
}

/// `space` at cell size `resolution`, narrowed to the window around the coarser level's
/// winner (and its rotation step) if there is one.
pub fn window(
    mut space: SearchSpace,
    resolution: f64,
    winner: Option<(Pose2, f64)>,
) -> SearchSpace {
    space.resolution = resolution;
    let Some((pose, coarse_step)) = winner else {
        return space;
    };
    let c = space.candidate(&pose);
    // The coarser level's cells are twice as large.
    let half = COARSE_WINDOW_CELLS * 2.0 * space.resolution;
    space.x = [c[0] - half, c[0] + half];
    space.y = [c[1] - half, c[1] + half];
    let a = COARSE_WINDOW_STEPS * coarse_step;
    space.theta = [c[2] - a, c[2] + a];
    space
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The coarsest level is set by what the maps hold, not by their cell size or canvas: one
    /// world drawn at 5, 10 and 20 cm is halved to the same coarsest cell size (and its known
    /// cells there are within the limit), and unknown border around a map changes nothing.
    #[test]
    fn the_coarsest_level_follows_the_maps_content_at_every_resolution() {
        let world = crate::synthetic::rooms(320, 240, 0.05, 11);
        let view = crate::synthetic::keep_window(&world, 0, 0, 200, 240);
        let mut coarsest = Vec::new();
        for res in [0.05, 0.1, 0.2] {
            let (a, b) = (world.resampled(res), view.resampled(res));
            let levels = levels_for(&a, &b, 1500);
            let top = halvings(&a, &b, levels);
            let (ca, cb) = top.last().unwrap();
            assert!(ca.counts().known().max(cb.counts().known()) <= 1500);
            coarsest.push(ca.resolution());
            let padded = crate::synthetic::padded(&b, 150);
            assert_eq!(levels_for(&a, &padded, 1500), levels, "at {res} m");
        }
        assert!(
            coarsest.iter().all(|&r| (r - coarsest[0]).abs() < 1e-9),
            "{coarsest:?}"
        );
        assert!(coarsest[0] >= 0.4, "{coarsest:?}");
    }
}
