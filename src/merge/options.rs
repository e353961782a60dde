//! What a merge does and when it accepts a match: [`MergeOptions`] and [`AcceptanceOptions`].

use super::evidence::{self, Evidence};
use crate::grid::BeliefGrid;
use crate::metric::{FastPsi, MetricError, PsiSettings, PsiSide};
use crate::search::Algorithm;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Thresholds deciding whether a match is accepted (all must hold).
///
/// A pair's match is judged by its confidence ([`Evidence::confidence`]: a logistic model of
/// evidence measured against the pair's own alternatives, calibrated as `docs/acceptance.md`
/// describes) and by how much the maps share. The confidence's meaning does not depend on
/// the sensor: it was fitted on laser maps, Tango maps and simulated maps at 0.05–0.2 m, and
/// what it measures on the data kept out of the fit is reported beside it.
///
/// N maps: a map's confidence is the product of its chain's, and must reach
/// `min_confidence`; a map that merged maps accept at placements more than
/// [`AcceptanceOptions::max_disagreement_m`] or [`AcceptanceOptions::max_disagreement_deg`]
/// apart takes the most confident, at the probability that it is the right one of them, and
/// is declined as ambiguous when that is below `min_confidence`; a map must agree with every
/// merged map it overlaps, other than those whose matches with it were weighed, with
/// ω ≥ [`AcceptanceOptions::min_consistency_omega`]:
///
/// | placed map against another merged map (scenario library) | ω | overlap (cells) |
/// | --- | --- | --- |
/// | right (three_robots 1 against 0, four_robots 1 against 0) | 0.908–0.926 | 1930–7285 |
/// | wrong (four_robots 1 when it mapped one room, placed by map 3, against 0) | 0.885 | 863 |
///
/// `tests/scenario_library.rs` asserts that no wrong pose is accepted.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AcceptanceOptions {
    /// Smallest confidence accepted, in [0, 1]; default [`DEFAULT_MIN_CONFIDENCE`].
    pub min_confidence: f64,
    /// Smallest overlap, as a fraction of the smaller map's known cells; default 0.1.
    pub min_overlap: f64,
    /// Smallest overlap in cells (tiny overlaps agree by chance); default 200.
    pub min_overlap_cells: usize,
    /// N maps: when two merged maps both accept a map, the placements they imply must agree
    /// within this distance (metres, where the map's centre lands; default 0.5) …
    pub max_disagreement_m: f64,
    /// … and this rotation (degrees; default 5), else the map is declined as ambiguous.
    pub max_disagreement_deg: f64,
    /// N maps: a placed map must also agree with every other merged map it overlaps (by at
    /// least the minimum overlap) with at least this ω (default 0.9, see the table above).
    pub min_consistency_omega: f64,
    /// Where the best other mode of the pair's landscape puts more walls on walls than the
    /// winner (wall κ gap below 0), the winner must lead it in ω by at least this, else the
    /// match is declined as ambiguous (default [`DEFAULT_MIN_OMEGA_LEAD`]).
    pub min_omega_lead_over_wall_rival: f64,
}

/// The default [`AcceptanceOptions::min_omega_lead_over_wall_rival`]. On the calibration
/// data of `docs/acceptance.md` (2026-12-17: the development set without Carpin, and the
/// pairs of a 300-run sweep of arena seeds 1000–1099), no right match has a rival with more
/// wall agreement and an ω lead below 0.028 (an E5 pair; on the arenas none below the cap of
/// 0.1), while 25 of the 70 wrong matches the confidence accepts on the arenas lead by less
/// than 0.02.
pub const DEFAULT_MIN_OMEGA_LEAD: f64 = 0.02;

/// The default [`AcceptanceOptions::min_confidence`]: above the confidence of every wrong
/// match of the calibration set (`docs/acceptance.md`).
pub const DEFAULT_MIN_CONFIDENCE: f64 = 0.5;

impl Default for AcceptanceOptions {
    fn default() -> Self {
        AcceptanceOptions {
            min_confidence: DEFAULT_MIN_CONFIDENCE,
            min_overlap: 0.1,
            min_overlap_cells: 200,
            max_disagreement_m: 0.5,
            max_disagreement_deg: 5.0,
            min_consistency_omega: 0.9,
            min_omega_lead_over_wall_rival: DEFAULT_MIN_OMEGA_LEAD,
        }
    }
}

impl AcceptanceOptions {
    /// Whether a match with this evidence is accepted, its confidence, and why (or why not):
    /// the reason names the evidence that decided.
    pub fn judge(&self, evidence: &Evidence) -> (bool, f64, String) {
        let confidence = evidence.confidence();
        let (omega, cells, fraction) = (
            evidence.omega,
            evidence.overlap_cells,
            evidence.overlap_fraction,
        );
        let mut why_not = Vec::new();
        if fraction < self.min_overlap || cells < self.min_overlap_cells {
            why_not.push(format!(
                "overlap {cells} cells ({:.1} % of the smaller map) is below {} cells / {:.1} %",
                100.0 * fraction,
                self.min_overlap_cells,
                100.0 * self.min_overlap
            ));
        }
        if evidence.fewest_walls < evidence::MIN_WALL_CELLS {
            why_not.push(format!(
                "a map has {} occupied cells (fewer than {}): too few walls to place it by",
                evidence.fewest_walls,
                evidence::MIN_WALL_CELLS
            ));
        } else if evidence.searched.walls.walls == 0 {
            why_not.push("no walls land on the other map: nothing to judge the pose by".into());
        }
        let x = evidence.features();
        if x[2] < 0.0 && x[1] < self.min_omega_lead_over_wall_rival {
            why_not.push(format!(
                "ambiguous: another mode puts more walls on walls (wall κ gap {:.3}) and the match leads it in ω by only {:.3} (< {:.3})",
                x[2], x[1], self.min_omega_lead_over_wall_rival
            ));
        }
        if confidence < self.min_confidence {
            let (name, value) = evidence.weakest();
            why_not.push(format!(
                "confidence {confidence:.2} < {:.2}, weakest evidence: {name} {value:.3}",
                self.min_confidence
            ));
        }
        if why_not.is_empty() {
            (
                true,
                confidence,
                format!(
                    "accepted: confidence {confidence:.2} (ω {omega:.3}, ω gap {:.3}, wall κ gap {:.3}, worst tile ω {:.3}), overlap {cells} cells ({:.1} %)",
                    x[1],
                    x[2],
                    x[3],
                    100.0 * fraction
                ),
            )
        } else {
            (
                false,
                confidence,
                format!("declined: {}", why_not.join("; ")),
            )
        }
    }
}

/// How to merge.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MergeOptions {
    /// The search strategy (default coarse-to-fine: see [`DEFAULT_ALGORITHM`]).
    pub algorithm: Algorithm,
    /// ψ evaluations per pairwise search for the budgeted strategies (default 2000, the
    /// paper's); branch-and-bound ignores it (an exact search is not cut short).
    pub budget: usize,
    /// Seed of the stochastic strategies (default 0).
    pub seed: u64,
    /// Acceptance thresholds.
    pub acceptance: AcceptanceOptions,
    /// The ψ the pairwise searches minimise (default [`PsiSettings::default`]).
    pub psi: PsiSettings,
    /// Polish every pairwise pose by maximising ω nearby (default true; see the module docs).
    pub polish: bool,
    /// How far the polish may move the candidate centre, cells (default 4).
    pub polish_cells: f64,
    /// How far the polish may rotate, degrees (default 2).
    pub polish_degrees: f64,
    /// Whether the objective sees the maps without their isolated occupied cells (default
    /// true; [`BeliefGrid::without_isolated_occupied`]): a lone occupied cell is a spurious
    /// return or a passing robot, and as a "wall" it contradicts the other map's free space
    /// at the true pose (on the scenario library, despeckled maps are what lets every scenario
    /// meet its bounds: `mapmerge run` on `scenarios/`).
    pub despeckle: bool,
    /// Stop each pairwise search after this many seconds (default none). A strategy that
    /// stops there reports its best pose, marked unfinished ([`PairMatch::unfinished`]), with
    /// its proven gap for branch-and-bound; coarse-to-fine's work is set by the maps' sizes
    /// and it does not stop early.
    ///
    /// [`PairMatch::unfinished`]: crate::merge::PairMatch::unfinished
    pub time_limit: Option<f64>,
    /// Refuse a merge whose estimated peak memory ([`crate::merge::memory`]) passes this
    /// many MB (default [`DEFAULT_MAX_MEMORY_MB`]; `None`: no limit).
    pub max_memory_mb: Option<f64>,
    /// The exact strategy (branch-and-bound) first searches each pair as the default does and
    /// proves the optimum only where the default's best pose reaches this confidence (or
    /// [`AcceptanceOptions::min_confidence`], if lower); a pair below it is declined on that
    /// pose's evidence, in the default's time, marked unfinished
    /// ([`crate::search::StopCause::DeclinedBeforeProof`]). Default
    /// [`DEFAULT_EXACT_MIN_CONFIDENCE`]; 0 proves every pair.
    pub exact_min_confidence: f64,
}

/// The default [`MergeOptions::exact_min_confidence`]. Maps that share nothing leave the exact
/// search a flat landscape its bounds cannot prune (minutes to hours on building floors),
/// while their best default pose has a confidence far below acceptance. On the development
/// set without the Carpin source (calibration, 2026-12-18: `mapmerge eval` of the default),
/// the highest confidence of a pair that must be declined is 0.0033 (an E5 crop pair) and the
/// lowest of a right match 0.032; on the Carpin source, kept out, they are 5.2 × 10⁻⁶ and 0.99
/// (docs/reliability.md).
pub const DEFAULT_EXACT_MIN_CONFIDENCE: f64 = 0.01;

/// The default memory limit of a merge, MB: 8 GB.
pub const DEFAULT_MAX_MEMORY_MB: f64 = 8000.0;

/// A map prepared once for every pairwise search of a merge ([`MergeOptions::searched_map`]).
#[derive(Debug, Clone)]
pub struct SearchedMap {
    /// The map cropped to its known cells and [`MergeOptions::prepared`].
    pub grid: BeliefGrid,
    /// Its side of the fast ψ.
    pub side: Arc<PsiSide>,
}

/// The default strategy of [`MergeOptions`], `mapmerge merge` and `mapmerge run`:
/// coarse-to-fine ([`crate::search::coarse_to_fine`]). Measured on the scenario library
/// (`mapmerge run --algo …`, docs/results.md): it is deterministic, takes about 0.05 s per pair
/// of 200 × 200 maps (about 0.14 s for the real 450 × 300 runs), and recovers the poses the
/// adaptive walk recovers at the paper's budget of 2000 evaluations and more (the walk misses
/// the narrow basin of the overlap-aware ψ on most scenario maps); exact branch-and-bound finds
/// the same optimum on the built-in scenario but takes several times as long (the README's "How
/// fast", docs/results.md).
pub const DEFAULT_ALGORITHM: Algorithm = Algorithm::CoarseToFine;

impl Default for MergeOptions {
    fn default() -> Self {
        MergeOptions {
            algorithm: DEFAULT_ALGORITHM,
            budget: 2000,
            seed: 0,
            acceptance: AcceptanceOptions::default(),
            psi: PsiSettings::default(),
            polish: true,
            polish_cells: 4.0,
            polish_degrees: 2.0,
            despeckle: true,
            time_limit: None,
            max_memory_mb: Some(DEFAULT_MAX_MEMORY_MB),
            exact_min_confidence: DEFAULT_EXACT_MIN_CONFIDENCE,
        }
    }
}

impl MergeOptions {
    /// The confidence the default search's pose must reach for the exact strategy to run:
    /// [`MergeOptions::exact_min_confidence`], never above the acceptance's `min_confidence`
    /// (a pair whose default pose would be accepted is always searched exactly).
    pub fn exact_gate(&self) -> f64 {
        self.exact_min_confidence
            .min(self.acceptance.min_confidence)
    }

    /// A map as the pairwise searches see it: with [`MergeOptions::despeckle`], without its
    /// isolated occupied cells, else as it is.
    pub fn prepared(&self, map: &BeliefGrid) -> BeliefGrid {
        if self.despeckle {
            map.without_isolated_occupied()
        } else {
            map.clone()
        }
    }

    /// A map as every pairwise search of a merge sees it — cropped to its known cells and
    /// [`MergeOptions::prepared`] — with its side of the fast ψ, prepared once for all its
    /// pairs. Fails when the map knows nothing (`which` names it in the error).
    pub fn searched_map(&self, m: &BeliefGrid, which: u8) -> Result<SearchedMap, MetricError> {
        let grid = m
            .crop_to_known(0)
            .map(|c| self.prepared(&c))
            .ok_or(MetricError::NoKnownCells { which })?;
        let side = Arc::new(self.psi.side(&grid, which)?);
        Ok(SearchedMap { grid, side })
    }

    /// The objective of a pair of [`MergeOptions::searched_map`]s (map 2 in map 1's frame).
    pub fn objective_of(&self, m1: &SearchedMap, m2: &SearchedMap) -> Result<FastPsi, MetricError> {
        self.psi.objective_of(&m1.side, &m2.side)
    }

    /// Two maps as a pairwise search sees them — each cropped to its known cells and
    /// [`MergeOptions::prepared`] — with the [`MergeOptions::objective`] of the pair. The crops
    /// keep the maps' metric frames, so a pose of map 2 in map 1 means the same before and
    /// after. Fails when a map knows nothing (`which` = 1 or 2) or the resolutions differ.
    pub fn prepared_pair(
        &self,
        m1: &BeliefGrid,
        m2: &BeliefGrid,
    ) -> Result<(BeliefGrid, BeliefGrid, FastPsi), MetricError> {
        let (a, b) = rayon::join(|| self.searched_map(m1, 1), || self.searched_map(m2, 2));
        let (a, b) = (a?, b?);
        let fast = self.objective_of(&a, &b)?;
        Ok((a.grid, b.grid, fast))
    }

    /// The objective the pairwise searches minimise: the fast ψ of these options, of the maps
    /// as they are (a merge first prepares them: [`MergeOptions::prepared`]).
    pub fn objective(&self, m1: &BeliefGrid, m2: &BeliefGrid) -> Result<FastPsi, MetricError> {
        self.psi.objective(m1, m2)
    }
}
