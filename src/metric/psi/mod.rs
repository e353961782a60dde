//! The dissimilarity ψ of the paper's section 3 and the acceptance index ω, in two
//! evaluators: [`psi_reference`] (the definition taken literally) and [`FastPsi`].
//!
//! ψ(m1, m2) = Σ_{c ∈ {free, occupied}} d(m1, m2, c) + d(m2, m1, c), where d(a, b, c) is the
//! mean, over the cells of class c in a, of the distance (in cells) to the nearest cell of
//! class c in b. Values are in cells of map 1, comparable with the paper's Table 1.
//!
//! **Empty classes.** d(a, b, c) = 0 when a has no cell of class c (there is nothing to
//! measure), and d(a, b, c) = `w + h` of map 1's grid (the largest Manhattan distance inside
//! it) when a has cells of class c but b has none. ψ is therefore always finite.
//!
//! **Truncation (beyond the paper).** ψ of two *partial* maps is dominated by the cells one
//! map has and the other does not: their distances to the other map's nearest cell are large
//! and shrink when the maps are pushed onto each other, so plain ψ favours more overlap than
//! the truth has. Truncated ψ caps every per-cell distance at `cap` cells: a cell further
//! than that from any match costs `cap`, whatever the pose, so unexplained cells stop pulling.
//! `cap = ∞` is the paper's ψ; the empty-class value is then `min(w + h, cap)`.
//!
//! **Overlap-aware truncation (beyond the paper; what merges minimise).** Truncated ψ still
//! cannot tell "this wall of m2 lies where m1 saw nothing" (no evidence either way) from
//! "this wall of m2 lies in m1's open free space" (a contradiction): both cost `cap`. And
//! eq. 2 drops the m2 cells that land off m1's grid, so a pose where a small corner of m2
//! overlaps m1 well gets a small mean: on partial maps of rectilinear arenas the optimum of
//! truncated ψ is often a 90° turn or a sliver of overlap. [`FastPsi::overlap_aware`] fixes
//! both: every known cell of either map counts (fixed denominators, so leaving the overlap
//! is not free), and a cell that lands on an *unknown* cell of the other map, or off its
//! grid, costs at most `unknown_cap` (< `cap`), while a cell that lands on *known* cells
//! of the other class costs up to `cap`. At the truth, shared cells cost about their noise
//! and the rest at most `unknown_cap`; a wrong pose pays `cap` for every contradiction,
//! and a pose with less overlap pays `unknown_cap` for cells that would have matched.
//!
//! **The two evaluators.** The reference moves m2 into m1's domain as in eq. 2 (nearest-cell
//! resampling, what falls outside m1's grid is dropped), computes four distance maps and
//! sums: O(N·M) per evaluation. The fast evaluator computes the distance maps of both maps
//! once; an evaluation transforms only known cells, m2's into m1's grid by the pose and m1's
//! into m2's grid by its inverse, and looks them up:
//! - an m2 cell that lands off m1's grid is dropped, exactly as in eq. 2;
//! - an m1 cell that lands off m2's grid is counted with its distance to m2's edge plus the
//!   distance map at the nearest edge cell ([`DistanceMap::get_extended`](crate::metric::DistanceMap::get_extended): exact for
//!   Manhattan distances). Unlike the reference, the fast evaluator lets m1's cells see m2
//!   cells that lie outside m1's domain, so the two agree (up to resampling) exactly when
//!   the moved m2 lies inside m1's grid; the tests bound the difference on real and built
//!   maps.

//!
//! One file per part: [`reference`](mod@reference) is the definition taken literally,
//! [`prepared`] the maps prepared once (runs of cells, distance maps) and the cell transform
//! between them, [`fast`] the evaluator that walks the prepared runs.

pub mod fast;
pub mod prepared;
pub mod reference;

#[cfg(test)]
mod fixtures;

pub(crate) mod walk;

pub use fast::{FastPsi, PsiSide};
pub use prepared::{CellTransform, ClassCells, PreparedMap, Run};
pub use reference::{ReferencePsi, move_into_domain, psi_reference, psi_reference_truncated};

use crate::geometry::Pose2;
use crate::grid::{BeliefGrid, CellClass};
use serde::{Deserialize, Serialize};

/// What one evaluation of a pose yields: ψ, and the acceptance index ω with the number of
/// cells it was computed from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// The dissimilarity ψ, in cells of map 1.
    pub psi: f64,
    /// ω = agr / (agr + dis) over the cells known in both maps (0 when there are none).
    pub omega: f64,
    /// The number of cells known in both maps, agr + dis.
    pub overlap: usize,
}

/// Anything that scores a pose of map 2 in map 1's frame; the search strategies minimise it.
pub trait Objective: Sync {
    /// ψ, ω and overlap at `pose` (the pose of map 2's frame in map 1's frame).
    fn evaluate(&self, pose: &Pose2) -> Evaluation;

    /// The objective as a [`FastPsi`], if it is one: branch-and-bound then bounds exactly
    /// this function (same distance, same truncation).
    fn as_fast_psi(&self) -> Option<&FastPsi> {
        None
    }
}

const CLASSES: [CellClass; 2] = [CellClass::Free, CellClass::Occupied];

/// The finite value d(a, b, c) takes when b has no cell of class c.
fn empty_class_penalty(m1: &BeliefGrid) -> f64 {
    (m1.width() + m1.height()) as f64
}

/// agree / overlap, or 0 when nothing overlaps.
fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 { 0.0 } else { a as f64 / b as f64 }
}

#[cfg(test)]
mod tests {
    use super::fixtures::*;
    use super::*;
    use crate::metric::{DistanceKind, MetricError};
    use crate::synthetic::{keep_window, moved_copy, padded, rooms};

    #[test]
    fn psi_of_a_map_with_itself_is_zero() {
        let m = rooms(60, 50, 0.05, 1);
        for kind in KINDS {
            let r = psi_reference(&m, &m, &Pose2::IDENTITY, kind).unwrap();
            assert_eq!(r.psi, 0.0);
            assert_eq!((r.omega, r.overlap), (1.0, 60 * 50));
            let f = FastPsi::new(&m, &m, kind)
                .unwrap()
                .evaluate(&Pose2::IDENTITY);
            assert_eq!(f.psi, 0.0);
            assert_eq!((f.omega, f.overlap), (1.0, 60 * 50));
        }
    }

    #[test]
    fn psi_is_symmetric() {
        let a = keep_window(&rooms(60, 60, 0.05, 2), 0, 0, 40, 60);
        let b = keep_window(&rooms(60, 60, 0.05, 3), 15, 5, 60, 55);
        for kind in KINDS {
            let ab = psi_reference(&a, &b, &Pose2::IDENTITY, kind).unwrap().psi;
            let ba = psi_reference(&b, &a, &Pose2::IDENTITY, kind).unwrap().psi;
            assert!(ab > 1.0);
            assert!((ab - ba).abs() < 1e-9, "{ab} vs {ba}");
            let fab = FastPsi::new(&a, &b, kind)
                .unwrap()
                .evaluate(&Pose2::IDENTITY)
                .psi;
            let fba = FastPsi::new(&b, &a, kind)
                .unwrap()
                .evaluate(&Pose2::IDENTITY)
                .psi;
            assert!((fab - fba).abs() < 1e-9, "{fab} vs {fba}");
        }
    }

    #[test]
    fn empty_class_gives_the_documented_finite_value() {
        let all_free = BeliefGrid::from_cells(4, 3, 0.1, [0.0, 0.0], vec![255; 12]).unwrap();
        let mut mixed = all_free.clone();
        mixed.set(1, 1, -255);
        for kind in KINDS {
            // d(mixed, all_free, occupied) is the penalty w + h = 7; d(all_free, mixed, free)
            // is 1/12 (one of 12 free cells is one cell from a free cell); the rest are 0.
            let expected = 7.0 + 1.0 / 12.0;
            let r = psi_reference(&mixed, &all_free, &Pose2::IDENTITY, kind).unwrap();
            assert!((r.psi - expected).abs() < 1e-12, "{}", r.psi);
            for (a, b) in [(&mixed, &all_free), (&all_free, &mixed)] {
                let f = FastPsi::new(a, b, kind).unwrap().evaluate(&Pose2::IDENTITY);
                assert!((f.psi - expected).abs() < 1e-12, "{}", f.psi);
            }
        }
        let unknown = BeliefGrid::new(4, 3, 0.1, [0.0, 0.0]).unwrap();
        assert_eq!(
            FastPsi::new(&mixed, &unknown, DistanceKind::Euclidean).unwrap_err(),
            MetricError::NoKnownCells { which: 2 }
        );
        let coarse = BeliefGrid::from_cells(4, 3, 0.2, [0.0, 0.0], vec![255; 12]).unwrap();
        assert!(matches!(
            psi_reference(&mixed, &coarse, &Pose2::IDENTITY, DistanceKind::Euclidean),
            Err(MetricError::ResolutionMismatch { .. })
        ));
    }

    #[test]
    fn psi_is_minimal_at_the_true_pose_of_a_moved_copy() {
        let res = 0.05;
        // Unknown all around, so that the moved copy keeps every known cell.
        let world = padded(&rooms(90, 80, res, 7), 30);
        let truth = Pose2::new(0.35, -0.2, 25f64.to_radians());
        let copy = moved_copy(&world, &truth).crop_to_known(0).unwrap();
        let poses = lattice(&truth, res, 3, 3, 2f64.to_radians());
        for kind in KINDS {
            let reference = ReferencePsi::new(&world, &copy, kind).unwrap();
            let fast = FastPsi::new(&world, &copy, kind).unwrap();
            for o in [&reference as &dyn Objective, &fast] {
                let (best, _) = argmin(o, &poses);
                assert!(
                    best.translation_distance(&truth) < 1e-9,
                    "{kind:?} {best:?}"
                );
                assert!(best.rotation_distance(&truth) < 1e-9, "{kind:?} {best:?}");
            }
        }
    }
}
