//! The settings of the ψ a search minimises, in one type: merges, benchmarks and scenario
//! files all describe their objective with [`PsiSettings`].

use super::{
    DEFAULT_FREE_WEIGHT, DEFAULT_TRUNCATION_CELLS, DEFAULT_UNKNOWN_CAP_CELLS, DistanceKind,
    FastPsi, MetricError, PsiSide,
};
use crate::grid::BeliefGrid;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Which ψ: the distance, the truncation, overlap-awareness and the weight of free space.
/// The defaults are the ψ merges minimise; [`PsiSettings::paper`] is the paper's eq. 2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PsiSettings {
    /// Distance of ψ (default Euclidean).
    pub distance: DistanceKind,
    /// Per-cell distances are capped at this many cells (default
    /// [`DEFAULT_TRUNCATION_CELLS`]; `f32::INFINITY` is the paper's ψ). Plain ψ of partial
    /// maps favours more overlap than the truth has; the cap removes that pull.
    pub truncation: f32,
    /// Overlap-aware ψ (default `Some(`[`DEFAULT_UNKNOWN_CAP_CELLS`]`)`): a cell landing
    /// where the other map knows nothing costs at most this many cells, and every known cell
    /// counts (see [`super::psi`]); `None` is the truncated ψ with eq. 2's dropping of cells
    /// off map 1.
    pub unknown_cap: Option<f32>,
    /// Weight of ψ's free-space terms, the occupied terms weighing 1 (default
    /// [`DEFAULT_FREE_WEIGHT`]; the paper's ψ is 1).
    pub free_weight: f64,
}

impl Default for PsiSettings {
    fn default() -> Self {
        PsiSettings {
            distance: DistanceKind::Euclidean,
            truncation: DEFAULT_TRUNCATION_CELLS,
            unknown_cap: Some(DEFAULT_UNKNOWN_CAP_CELLS),
            free_weight: DEFAULT_FREE_WEIGHT,
        }
    }
}

impl PsiSettings {
    /// The paper's ψ (eq. 2): no truncation, cells off map 1 dropped, free and occupied
    /// terms weighing alike.
    pub fn paper(distance: DistanceKind) -> PsiSettings {
        PsiSettings {
            distance,
            truncation: f32::INFINITY,
            unknown_cap: None,
            free_weight: 1.0,
        }
    }

    /// The fast evaluator of this ψ for map 2 in map 1's frame. Fails when the maps cannot be
    /// compared (resolutions differ, a map knows nothing) or the free weight is not finite
    /// and ≥ 0.
    pub fn objective(&self, m1: &BeliefGrid, m2: &BeliefGrid) -> Result<FastPsi, MetricError> {
        FastPsi::build(m1, m2, self.distance, self.truncation, self.unknown_cap)?
            .with_class_weights([self.free_weight, 1.0])
    }

    /// One map prepared for these settings' fast ψ, to be paired with others
    /// ([`PsiSettings::objective_of`]); `which` (1 or 2) names it if it knows nothing.
    pub fn side(&self, m: &BeliefGrid, which: u8) -> Result<PsiSide, MetricError> {
        PsiSide::new(m, which, self.distance, self.truncation, self.unknown_cap)
    }

    /// [`PsiSettings::objective`] of two maps prepared apart by [`PsiSettings::side`]: the
    /// same evaluator, without preparing either map again.
    pub fn objective_of(
        &self,
        m1: &Arc<PsiSide>,
        m2: &Arc<PsiSide>,
    ) -> Result<FastPsi, MetricError> {
        FastPsi::of_sides(Arc::clone(m1), Arc::clone(m2))?
            .with_class_weights([self.free_weight, 1.0])
    }

    /// One line for reports: "Euclidean distance, distances capped at 6 cells, …".
    pub fn describe(&self) -> String {
        let mut s = format!("{:?} distance, ", self.distance);
        if self.truncation.is_finite() {
            s += &format!("distances capped at {} cells", self.truncation);
        } else {
            s += "untruncated (the paper's ψ)";
        }
        if let Some(u) = self.unknown_cap {
            s += &format!(", overlap-aware (at most {u} cells where the other map is unknown)");
        }
        if self.free_weight != 1.0 {
            s += &format!(", free-space terms weighted {}", self.free_weight);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose2;
    use crate::metric::Objective;

    #[test]
    fn the_settings_build_the_evaluator_they_describe() {
        let g = crate::synthetic::rooms(40, 30, 0.05, 3);
        let pose = Pose2::new(0.05, 0.0, 0.02);
        let d = PsiSettings::default().objective(&g, &g).unwrap();
        assert_eq!(d.cap(), DEFAULT_TRUNCATION_CELLS);
        assert_eq!(d.unknown_cap(), Some(DEFAULT_UNKNOWN_CAP_CELLS));
        assert_eq!(d.class_weights(), [DEFAULT_FREE_WEIGHT, 1.0]);
        let paper = PsiSettings::paper(DistanceKind::Euclidean)
            .objective(&g, &g)
            .unwrap();
        let plain = FastPsi::new(&g, &g, DistanceKind::Euclidean).unwrap();
        assert_eq!(paper.evaluate(&pose).psi, plain.evaluate(&pose).psi);
        let bad = PsiSettings {
            free_weight: -1.0,
            ..PsiSettings::default()
        };
        assert!(bad.objective(&g, &g).is_err());
    }
}
