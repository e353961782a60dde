//! The metric stage: distance maps (Algorithm 4 and exact Euclidean) and the dissimilarity ψ
//! with the acceptance index ω (section 3), as a reference and a fast evaluator.

pub mod distance;
pub mod psi;
pub mod settings;
mod simd;

pub use distance::{DistanceKind, DistanceMap};
pub(crate) use psi::walk::{FIX, floor_to_i64};
pub use psi::{Evaluation, FastPsi, Objective, PreparedMap, PsiSide, ReferencePsi, psi_reference};
pub use settings::PsiSettings;
pub use simd::simd_enabled;

use crate::grid::BeliefGrid;
use thiserror::Error;

/// Why two grids cannot be compared.
#[derive(Debug, Error, PartialEq)]
#[non_exhaustive]
pub enum MetricError {
    /// The two grids have different cell sizes.
    #[error(
        "the maps have different resolutions ({first} m and {second} m per cell); resample one first"
    )]
    ResolutionMismatch {
        /// Map 1's resolution, metres per cell.
        first: f64,
        /// Map 2's resolution, metres per cell.
        second: f64,
    },
    /// Class weights of ψ that are negative or not finite.
    #[error("class weights of ψ must be finite and ≥ 0, got free {free} and occupied {occupied}")]
    BadClassWeights {
        /// The free-space weight.
        free: f64,
        /// The occupied weight.
        occupied: f64,
    },
    /// A grid has no free and no occupied cell.
    #[error("map {which} has no known cell: there is nothing to match")]
    NoKnownCells {
        /// 1 or 2.
        which: u8,
    },
    /// Two maps prepared apart ([`PsiSide`]) with different distances or caps.
    #[error("the two maps were prepared for different ψ settings ({first} and {second})")]
    SettingsMismatch {
        /// Map 1's distance and caps.
        first: String,
        /// Map 2's.
        second: String,
    },
}

/// Fails unless cell sizes `first` and `second` (metres) are equal, up to rounding.
pub fn check_resolutions(first: f64, second: f64) -> Result<(), MetricError> {
    if ((first - second) / first).abs() > 1e-9 {
        return Err(MetricError::ResolutionMismatch { first, second });
    }
    Ok(())
}

/// Checks that two grids can be compared: equal resolution, something known in each.
pub fn check_pair(m1: &BeliefGrid, m2: &BeliefGrid) -> Result<(), MetricError> {
    check_resolutions(m1.resolution(), m2.resolution())?;
    for (which, m) in [(1, m1), (2, m2)] {
        if m.counts().known() == 0 {
            return Err(MetricError::NoKnownCells { which });
        }
    }
    Ok(())
}

/// ψ by both evaluators, with ω and overlap, at one pose: what `mapmerge psi` prints.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PsiReport {
    /// The pose of map B's frame in map A's frame.
    pub pose: crate::geometry::Pose2,
    /// The distance ψ was computed with.
    pub distance: DistanceKind,
    /// The reference evaluation (eq. 2 resampling).
    pub reference: Evaluation,
    /// The fast evaluation.
    pub fast: Evaluation,
}

/// Evaluates ψ, ω and overlap of `b` at `pose` in `a` with both evaluators.
pub fn compare(
    a: &BeliefGrid,
    b: &BeliefGrid,
    pose: &crate::geometry::Pose2,
    distance: DistanceKind,
) -> Result<PsiReport, MetricError> {
    Ok(PsiReport {
        pose: *pose,
        distance,
        reference: psi_reference(a, b, pose, distance)?,
        fast: FastPsi::new(a, b, distance)?.evaluate(pose),
    })
}

/// The truncation (cells) of the ψ that merges minimise by default: per-cell distances are
/// capped here so that the cells one partial map has and the other lacks stop pulling the maps
/// onto each other (see [`psi`]'s docs). The paper's ψ is `f32::INFINITY`.
pub const DEFAULT_TRUNCATION_CELLS: f32 = 6.0;

/// The cap (cells) of overlap-aware ψ on cells that land where the other map knows nothing
/// (see [`psi`]'s docs): half of [`DEFAULT_TRUNCATION_CELLS`], so that a contradiction costs
/// twice as much as an unexplained cell.
pub const DEFAULT_UNKNOWN_CAP_CELLS: f32 = 3.0;

/// The weight of ψ's free-space terms in merges (the occupied terms weigh 1; see [`psi`]'s
/// docs).
pub const DEFAULT_FREE_WEIGHT: f64 = 0.0;
