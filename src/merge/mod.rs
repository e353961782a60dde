//! Merging maps: a pairwise search, a local polish, acceptance, fusion, and N maps merged one
//! after another in the order of the most confident match (the paper's section 4.2: "if
//! more maps are available, the method can be iterated").
//!
//! **Pairwise.** For maps `i < j` the chosen strategy ([`crate::search::search`]) finds the
//! pose of map `j` in map `i`'s frame minimising the fast ψ, both maps cropped to their known
//! cells (so that ψ does not depend on how much unknown border a map file carries). ψ of
//! partial maps favours poses with more overlap than the truth (its m1 → m2 term charges
//! every cell of map 1 its distance to map 2's known cells, so it pulls the smaller map
//! towards the middle of the larger); the acceptance index ω (section 3: agreement over the
//! cells known in both) peaks sharply at the truth. So the search's pose is then
//! **polished**: a compass search maximising ω in a small neighbourhood of it (at most
//! [`MergeOptions::polish_cells`] cells and [`MergeOptions::polish_degrees`] away), that may
//! not shrink the overlap below 80 % of its start. On the real maps this takes a 2-cell,
//! 0.8° ψ optimum to within 0.3 cells and 0.05° of the truth.
//!
//! **Acceptance.** The search's winner and its other distinct modes are compared by their
//! wall agreement ([`evidence`]); the mode taken is judged by a confidence in [0, 1] computed
//! from evidence measured against the pair's own other modes, and by the overlap (cells known
//! in both, relative to the smaller map's known cells); see [`AcceptanceOptions`] and
//! `docs/acceptance.md` for the calibration. A declined match carries a `reason` naming the
//! evidence that decided, and is never fused.
//!
//! **Fusion** ([`fuse`]): every accepted map is resampled (nearest cell) into map 0's frame
//! on a canvas that is map 0's grid grown to hold the others' known cells; the beliefs of a
//! cell are added over the maps and clamped to ±255 once (so the order does not matter).
//!
//! **N maps.** Every pair is searched; starting from map 0, the not-yet-merged map whose
//! accepted match to a merged map is the most confident (most agreeing cells, `ω ·
//! overlap`) is added next, its transform composed into map 0's frame. A map no merged map
//! accepts is reported, not forced in; so is a map that two merged maps accept at different
//! places (their placements more than the acceptance's disagreement bounds apart): one of
//! the two matches is wrong, and which is not known.
//!
//! **Despeckling.** The searches see each map without its isolated occupied cells
//! ([`MergeOptions::despeckle`]); fusion uses the maps as given.

pub mod evidence;

use crate::geometry::Pose2;
use crate::grid::{BeliefGrid, MAX_BELIEF};
use crate::metric::{Evaluation, FastPsi, MetricError, Objective, PsiSettings, check_pair};
use crate::search::{Algorithm, Problem, SearchObserver, SearchRequest, SearchSpace, search};
use evidence::{Evidence, Mode, WallView};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Thresholds deciding whether a match is accepted (all must hold).
///
/// A pair's match is judged by its confidence ([`Evidence::confidence`]: a logistic model of
/// evidence measured against the pair's own alternatives, calibrated as `docs/acceptance.md`
/// describes) and by how much the maps share. The confidence's meaning does not depend on
/// the sensor: it was fitted on laser maps, Tango maps and simulated maps at 0.05–0.2 m, and
/// what it measures on the data kept out of the fit is reported beside it.
///
/// N maps: a map that two merged maps accept at placements more than
/// [`AcceptanceOptions::max_disagreement_m`] or [`AcceptanceOptions::max_disagreement_deg`]
/// apart is declined as ambiguous unless exactly one of the placements agrees with every
/// merged map; a map must agree with every merged map it overlaps, not only the one that
/// placed it, with ω ≥ [`AcceptanceOptions::min_consistency_omega`]:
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
}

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
        if confidence < self.min_confidence {
            let (name, value) = evidence.weakest();
            why_not.push(format!(
                "confidence {confidence:.2} < {:.2}, weakest evidence: {name} {value:.3}",
                self.min_confidence
            ));
        }
        if why_not.is_empty() {
            let x = evidence.features();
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
}

/// The default strategy of [`MergeOptions`], `mapmerge merge` and `mapmerge run`:
/// coarse-to-fine ([`crate::search::coarse_to_fine`]). Measured on the scenario library
/// (`mapmerge run --algo …`, docs/results.md): it is deterministic, takes about
/// 0.05 s per pair of 200 × 200 maps (0.22 s for the real 450 × 300 runs), and recovers the
/// poses the adaptive walk recovers at the paper's budget of 2000 evaluations and more (the
/// walk misses the narrow basin of the overlap-aware ψ on most scenario maps); exact
/// branch-and-bound finds the same optimum on the built-in scenario but takes eight times as
/// long (0.40 s; 1.0–1.2 s on the real runs, against the 0.3 s target of the default merge).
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
        }
    }
}

impl MergeOptions {
    /// A map as the pairwise searches see it: with [`MergeOptions::despeckle`], without its
    /// isolated occupied cells, else as it is.
    pub fn prepared(&self, map: &BeliefGrid) -> BeliefGrid {
        if self.despeckle {
            map.without_isolated_occupied()
        } else {
            map.clone()
        }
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
        let crop = |m: &BeliefGrid, which: u8| {
            m.crop_to_known(0)
                .map(|c| self.prepared(&c))
                .ok_or(MetricError::NoKnownCells { which })
        };
        let (a, b) = (crop(m1, 1)?, crop(m2, 2)?);
        let fast = self.objective(&a, &b)?;
        Ok((a, b, fast))
    }

    /// The objective the pairwise searches minimise: the fast ψ of these options, of the maps
    /// as they are (a merge first prepares them: [`MergeOptions::prepared`]).
    pub fn objective(&self, m1: &BeliefGrid, m2: &BeliefGrid) -> Result<FastPsi, MetricError> {
        self.psi.objective(m1, m2)
    }
}

/// Sees the pairwise searches of a merge (for plots and rerun recordings).
pub trait MergeObserver {
    /// Called before map `j` is searched in map `i`'s frame; the returned observer, if any,
    /// sees every candidate of that search.
    fn pair(&mut self, i: usize, j: usize) -> Option<Box<dyn SearchObserver + '_>>;
}

/// One pairwise match: map `j` in map `i`'s frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairMatch {
    /// Index of the reference map.
    pub i: usize,
    /// Index of the moved map.
    pub j: usize,
    /// Pose of map `j`'s frame in map `i`'s frame.
    pub pose: Pose2,
    /// ψ, ω and overlap (cells known in both) at `pose`.
    pub evaluation: Evaluation,
    /// The overlap as a fraction of the smaller map's known cells.
    pub overlap_fraction: f64,
    /// The runner-up margin, when the strategy reports one.
    pub runner_up_margin: Option<f64>,
    /// The evidence the acceptance judged.
    pub evidence: Evidence,
    /// The acceptance's confidence that the match is right, in [0, 1].
    pub confidence: f64,
    /// Whether the acceptance thresholds hold.
    pub accepted: bool,
    /// Why it was accepted or declined.
    pub reason: String,
    /// ψ evaluations used (search and polish).
    pub evaluations: usize,
}

impl PairMatch {
    /// How many cells agree: ω · overlap (the N-map merge adds the map with the most first).
    pub fn agreeing_cells(&self) -> f64 {
        self.evaluation.omega * self.evaluation.overlap as f64
    }
}

/// What the merge says about one input map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapOutcome {
    /// Pose of this map's frame in map 0's frame (identity for map 0; for a map that was
    /// not accepted, its best match composed into map 0's frame where that is defined, else
    /// identity).
    pub transform: Pose2,
    /// Whether the map was merged (always true for map 0).
    pub accepted: bool,
    /// ω of the match that placed it (1 for map 0).
    pub omega: f64,
    /// ψ of that match (0 for map 0).
    pub psi: f64,
    /// Overlap of that match as a fraction of the smaller map's known cells (1 for map 0).
    pub overlap: f64,
    /// The map it was matched against (`None` for map 0 and for maps no match placed).
    pub matched_to: Option<usize>,
    /// The runner-up margin of that match, when known.
    pub runner_up_margin: Option<f64>,
    /// The acceptance's confidence that the match is right, in [0, 1] (1 for map 0).
    pub confidence: f64,
    /// Why it was accepted or declined.
    pub reason: String,
}

/// The result of [`merge_maps`].
#[derive(Debug, Clone, PartialEq)]
pub struct MergeOutcome {
    /// Per input map, in input order.
    pub maps: Vec<MapOutcome>,
    /// Every pairwise match searched.
    pub pairs: Vec<PairMatch>,
    /// The order in which maps were merged (map 0 first).
    pub order: Vec<usize>,
    /// ψ evaluations over all searches and polishes.
    pub evaluations: usize,
    /// Wall time, seconds.
    pub seconds: f64,
    /// The accepted maps fused in map 0's frame.
    pub merged: BeliefGrid,
}

/// Why maps cannot be merged.
#[derive(Debug, Error, PartialEq)]
#[non_exhaustive]
pub enum MergeError {
    /// Nothing to merge.
    #[error("no maps to merge")]
    NoMaps,
    /// A map cannot be compared with the first (different resolution, or nothing known).
    #[error("map {index}: {source}")]
    Map {
        /// Index of the offending map.
        index: usize,
        /// What is wrong.
        source: MetricError,
    },
    /// The fused canvas would be unreasonably large (a pose far outside the maps).
    #[error("the merged map would need {cells} cells, more than {MAX_CANVAS_CELLS}")]
    CanvasTooLarge {
        /// Cells the canvas would need.
        cells: u64,
    },
}

/// The largest fused canvas, cells.
pub const MAX_CANVAS_CELLS: u64 = 1 << 26;

/// Checks every map against map 0 (resolution) and itself (something known).
fn check_maps(maps: &[BeliefGrid]) -> Result<(), MergeError> {
    let first = maps.first().ok_or(MergeError::NoMaps)?;
    for (index, m) in maps.iter().enumerate() {
        match check_pair(first, m) {
            Ok(()) => {}
            Err(MetricError::NoKnownCells { .. }) => {
                return Err(MergeError::Map {
                    index,
                    source: MetricError::NoKnownCells {
                        which: if index == 0 { 1 } else { 2 },
                    },
                });
            }
            Err(source) => return Err(MergeError::Map { index, source }),
        }
    }
    Ok(())
}

/// Maps `i` and `j` cropped to their known cells and prepared ([`MergeOptions::prepared`]),
/// and the objective a match of them minimises.
fn prepared_pair(
    maps: &[BeliefGrid],
    i: usize,
    j: usize,
    options: &MergeOptions,
) -> Result<(BeliefGrid, BeliefGrid, FastPsi), MergeError> {
    options
        .prepared_pair(&maps[i], &maps[j])
        .map_err(|source| MergeError::Map {
            index: match source {
                MetricError::NoKnownCells { which: 1 } => i,
                _ => j,
            },
            source,
        })
}

/// ω, overlap fraction (of the smaller map) and overlap cells of maps `i` and `j` with `j`
/// at `pose` in `i`'s frame, as a match of them measures them; `None` if the pair cannot be
/// prepared (never after [`check_maps`]).
fn pair_agreement(
    maps: &[BeliefGrid],
    i: usize,
    j: usize,
    pose: &Pose2,
    options: &MergeOptions,
) -> Option<(f64, f64, usize)> {
    let (m1, m2, fast) = prepared_pair(maps, i, j, options).ok()?;
    let e = fast.evaluate(pose);
    let smaller = m1.counts().known().min(m2.counts().known()).max(1);
    Some((e.omega, e.overlap as f64 / smaller as f64, e.overlap))
}

/// At most this many of a search's alternative modes are compared with its winner.
const MAX_RIVALS: usize = 3;

/// Searches map `j` in map `i`'s frame, polishes and judges the match. The maps must have
/// passed `check_maps` (equal resolutions, something known).
pub fn match_pair(
    maps: &[BeliefGrid],
    i: usize,
    j: usize,
    options: &MergeOptions,
    observer: Option<&mut dyn SearchObserver>,
) -> Result<PairMatch, MergeError> {
    let (m1, m2, fast) = prepared_pair(maps, i, j, options)?;
    let space = SearchSpace::for_maps(&m1, &m2);
    let problem = Problem {
        m1: &m1,
        m2: &m2,
        objective: &fast,
    };
    let request = SearchRequest {
        space,
        budget: options.budget.max(1),
        seed: options.seed,
    };
    let result = search(options.algorithm, &problem, &request, observer);
    let mut evaluations = result.evaluations;
    // The search's winner and its distinct alternative modes, each with its wall agreement;
    // the mode whose walls agree best is the match (see the module docs), the best of the
    // others its rival. Modes are compared as the search left them: polishing only one would
    // favour it.
    let view = WallView::new(&m1, &m2);
    let scored: Vec<&crate::search::Scored> = std::iter::once(&result.best)
        .chain(result.alternatives.iter().take(MAX_RIVALS))
        .collect();
    let mut modes: Vec<Mode> = scored.par_iter().map(|s| Mode::at(s, &view)).collect();
    let chosen = evidence::chosen_mode(&modes);
    let searched = modes.remove(chosen);
    let rival = modes
        .iter()
        .copied()
        .max_by(|a, b| a.walls.kappa().total_cmp(&b.walls.kappa()));
    let margin = if chosen == 0 {
        result.runner_up_margin
    } else {
        modes
            .iter()
            .map(|m| m.psi - searched.psi)
            .min_by(f64::total_cmp)
    };
    let (mut pose, mut evaluation) = (
        searched.pose,
        Evaluation {
            psi: searched.psi,
            omega: searched.omega,
            overlap: searched.overlap_cells,
        },
    );
    if options.polish {
        let (p, e, n) = polish(&fast, &space, &pose, &evaluation, options);
        pose = p;
        evaluation = e;
        evaluations += n;
    }
    let (c1, c2) = (m1.counts(), m2.counts());
    let smaller = c1.known().min(c2.known()).max(1);
    let overlap_fraction = evaluation.overlap as f64 / smaller as f64;
    let evidence = Evidence {
        omega: evaluation.omega,
        overlap_cells: evaluation.overlap,
        overlap_fraction,
        margin,
        tiles: view.tiles(&pose, evaluation.overlap),
        fewest_walls: c1.occupied.min(c2.occupied),
        searched,
        rival,
    };
    let (accepted, confidence, reason) = options.acceptance.judge(&evidence);
    Ok(PairMatch {
        i,
        j,
        pose,
        evaluation,
        overlap_fraction,
        runner_up_margin: margin,
        confidence,
        evidence,
        accepted,
        reason,
        evaluations,
    })
}

/// The compass search maximising ω near `start` (see the module docs). Returns the pose,
/// its evaluation and the evaluations used.
fn polish(
    objective: &dyn Objective,
    space: &SearchSpace,
    start: &Pose2,
    start_eval: &Evaluation,
    options: &MergeOptions,
) -> (Pose2, Evaluation, usize) {
    let res = space.resolution;
    let c0 = space.candidate(start);
    let (max_d, max_a) = (
        options.polish_cells * res,
        options.polish_degrees.to_radians(),
    );
    let min_overlap = (start_eval.overlap as f64 * 0.8).ceil() as usize;
    let mut best = *start_eval;
    let mut used = 0;
    // Steps: one cell and a quarter degree, halved down to 1/8 cell.
    let step = [res, res, 0.25f64.to_radians()];
    let c = crate::search::compass::compass(c0, step, res / 8.0, |q| {
        if (q[0] - c0[0]).hypot(q[1] - c0[1]) > max_d || (q[2] - c0[2]).abs() > max_a {
            return Some(false);
        }
        let e = objective.evaluate(&space.pose(q[0], q[1], q[2]).normalized());
        used += 1;
        let better = e.omega > best.omega || (e.omega == best.omega && e.overlap > best.overlap);
        let taken = better && e.overlap >= min_overlap;
        if taken {
            best = e;
        }
        Some(taken)
    });
    (space.pose(c[0], c[1], c[2]).normalized(), best, used)
}

/// The outcome of a declined map whose best match is `p`: at `transform`, because `reason`.
fn declined(p: &PairMatch, transform: Pose2, reason: String) -> MapOutcome {
    MapOutcome {
        transform,
        accepted: false,
        omega: p.evaluation.omega,
        psi: p.evaluation.psi,
        overlap: p.overlap_fraction,
        matched_to: None,
        runner_up_margin: p.runner_up_margin,
        confidence: p.confidence,
        reason,
    }
}

/// The map `p` places and its pose in map 0's frame, if exactly one of `p`'s maps is
/// merged (`transforms`: the merged maps' poses in map 0's frame).
fn placement(p: &PairMatch, transforms: &[Option<Pose2>]) -> Option<(usize, Pose2)> {
    match (transforms[p.i], transforms[p.j]) {
        // Pose of j in 0 = (pose of i in 0) ∘ (pose of j in i).
        (Some(ti), None) => Some((p.j, ti.compose(&p.pose))),
        (None, Some(tj)) => Some((p.i, tj.compose(&p.pose.inverse()))),
        _ => None,
    }
}

/// Where the N-map merge puts each map: per map its pose in map 0's frame (if merged), the
/// match that placed it, the order maps joined, and the maps refused although a merged map
/// accepts them — ambiguous or contradicted (the placement, why, the match); `centres[k]` is map k's centre in its own frame, where the
/// placements two matches imply are compared (see the module docs).
type Placements = (
    Vec<Option<Pose2>>,
    Vec<Option<usize>>,
    Vec<usize>,
    Vec<Option<(Pose2, String, usize)>>,
);

/// ω, overlap fraction (of the smaller map) and overlap cells of maps `i < j` with `j` at
/// `pose` in `i`'s frame: what [`place`] checks a placement with.
type PairCheck<'a> = dyn Fn(usize, usize, &Pose2) -> (f64, f64, usize) + 'a;

/// The first merged map (`transforms`) other than `partner` (the map whose accepted match
/// puts it there: that match was judged on its own evidence) that map `new` at `t` (in map
/// 0's frame) contradicts, with ω and the overlap in cells: where the overlap meets the
/// acceptance's minimum, ω must reach [`AcceptanceOptions::min_consistency_omega`]; `None`
/// when `t` agrees with every other merged map.
fn disagreement(
    (new, partner): (usize, usize),
    t: &Pose2,
    transforms: &[Option<Pose2>],
    check: &PairCheck,
    acc: &AcceptanceOptions,
) -> Option<(usize, f64, usize)> {
    transforms.iter().enumerate().find_map(|(m, tm)| {
        if m == partner {
            return None;
        }
        let tm = tm.as_ref()?;
        let (omega, fraction, cells) = if m < new {
            check(m, new, &tm.inverse().compose(t))
        } else {
            check(new, m, &t.inverse().compose(tm))
        };
        let judged = fraction >= acc.min_overlap && cells >= acc.min_overlap_cells;
        (judged && omega < acc.min_consistency_omega).then_some((m, omega, cells))
    })
}

/// Places the maps by the accepted `pairs`, most confident first (see [`Placements`]).
///
/// A placement must agree with every merged map it overlaps, not only with the map whose
/// match placed it ([`disagreement`], measured by `check`): a map a wrong match would put
/// over another merged map's different rooms is declined. When two accepted matches place a
/// map more than the acceptance's disagreement apart, one of them is wrong: the map goes
/// where exactly one of them agrees with every merged map, and is declined as ambiguous when
/// both or neither do.
fn place(
    pairs: &[PairMatch],
    centres: &[[f64; 2]],
    acceptance: &AcceptanceOptions,
    check: &PairCheck,
) -> Placements {
    let n = centres.len();
    let mut transforms: Vec<Option<Pose2>> = vec![None; n];
    let mut placed_by: Vec<Option<usize>> = vec![None; n];
    transforms[0] = Some(Pose2::IDENTITY);
    let mut order = vec![0];
    // Maps refused although a merged map accepts them (placed differently by two merged maps,
    // or contradicted by one): (the placement, why, the match), never merged.
    let mut refused: Vec<Option<(Pose2, String, usize)>> = vec![None; n];
    loop {
        // The most confident accepted match between a merged and an unmerged map.
        let open = |p: &&PairMatch| {
            let (a, b) = (transforms[p.i].is_some(), transforms[p.j].is_some());
            let unmerged = if a { p.j } else { p.i };
            p.accepted && a != b && refused[unmerged].is_none()
        };
        let next = pairs
            .iter()
            .enumerate()
            .filter(|(_, p)| open(p))
            .max_by(|(ka, a), (kb, b)| {
                a.agreeing_cells()
                    .total_cmp(&b.agreeing_cells())
                    .then(kb.cmp(ka))
            });
        let Some((k, p)) = next else { break };
        let (new, t) = placement(p, &transforms).expect("filtered above");
        // Every other merged map that accepts it must put it in the same place.
        let (acc, centre) = (acceptance, centres[new]);
        let apart = |t: &Pose2, u: &Pose2| {
            let (a, b) = (t.apply(centre), u.apply(centre));
            let d = (a[0] - b[0]).hypot(a[1] - b[1]);
            let angle = t.rotation_distance(u).to_degrees();
            (d > acc.max_disagreement_m || angle > acc.max_disagreement_deg).then_some((d, angle))
        };
        let conflicts: Vec<(usize, usize, Pose2, f64, f64)> = pairs
            .iter()
            .enumerate()
            .filter(|(_, q)| q.accepted && (q.i == new || q.j == new))
            .filter_map(|(kq, q)| {
                let (other_new, u) = placement(q, &transforms)?;
                assert_eq!(
                    other_new, new,
                    "a placement of map {new} placed map {other_new}"
                );
                let (d, angle) = apart(&t, &u)?;
                Some((kq, if q.i == new { q.j } else { q.i }, u, d, angle))
            })
            .collect();
        let mut chosen = (k, t);
        if conflicts.is_empty() {
            let partner = if p.i == new { p.j } else { p.i };
            if let Some((m, omega, cells)) =
                disagreement((new, partner), &t, &transforms, check, acc)
            {
                refused[new] = Some((
                    t,
                    format!(
                        "contradicted: map {partner} accepts it, but there it disagrees with merged map {m} (ω {omega:.3} over {cells} cells)"
                    ),
                    k,
                ));
                continue;
            }
        } else {
            let (other, d, angle) = (conflicts[0].1, conflicts[0].3, conflicts[0].4);
            // The placements that agree with every merged map, one per distinct place.
            let mut fitting: Vec<(usize, Pose2)> = Vec::new();
            let candidates = std::iter::once((k, t)).chain(conflicts.iter().map(|c| (c.0, c.2)));
            for (kc, u) in candidates {
                let q = &pairs[kc];
                let partner = if q.i == new { q.j } else { q.i };
                if fitting.iter().all(|(_, f)| apart(f, &u).is_some())
                    && disagreement((new, partner), &u, &transforms, check, acc).is_none()
                {
                    fitting.push((kc, u));
                }
            }
            if fitting.len() == 1 {
                chosen = fitting[0];
            } else {
                let partner = if p.i == new { p.j } else { p.i };
                let verdict = if fitting.is_empty() {
                    "neither agrees with every merged map"
                } else {
                    "both agree with every merged map"
                };
                refused[new] = Some((
                    t,
                    format!(
                        "ambiguous: maps {partner} and {other} both accept it but place it {d:.2} m and {angle:.1}° apart, and {verdict}"
                    ),
                    k,
                ));
                continue;
            }
        }
        transforms[new] = Some(chosen.1);
        placed_by[new] = Some(chosen.0);
        order.push(new);
    }
    (transforms, placed_by, order, refused)
}

/// The maps at the first map's cell size, when any has another (each such map resampled with
/// [`BeliefGrid::resampled`], in its own frame: poses in metres mean the same); `None` when
/// all share it.
fn at_first_resolution(maps: &[BeliefGrid]) -> Option<Vec<BeliefGrid>> {
    let r0 = maps.first()?.resolution();
    let differs = |m: &BeliefGrid| ((m.resolution() - r0) / r0).abs() > 1e-9;
    maps.iter().any(differs).then(|| {
        maps.iter()
            .map(|m| {
                if differs(m) {
                    m.resampled(r0)
                } else {
                    m.clone()
                }
            })
            .collect()
    })
}

/// Merges `maps` into the frame of the first (maps of another cell size resampled to the
/// first's): every pair searched, maps added in the order
/// of the most confident accepted match, the accepted ones fused (see the module docs).
pub fn merge_maps(
    maps: &[BeliefGrid],
    options: &MergeOptions,
    mut observer: Option<&mut dyn MergeObserver>,
) -> Result<MergeOutcome, MergeError> {
    let t0 = std::time::Instant::now();
    let resampled;
    let maps = match at_first_resolution(maps) {
        Some(r) => {
            resampled = r;
            &resampled[..]
        }
        None => maps,
    };
    check_maps(maps)?;
    let n = maps.len();
    let mut pairs = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let mut obs = observer.as_deref_mut().and_then(|o| o.pair(i, j));
            let m = match_pair(
                maps,
                i,
                j,
                options,
                obs.as_deref_mut().map(|o| o as &mut dyn SearchObserver),
            )?;
            pairs.push(m);
        }
    }
    let evaluations = pairs.iter().map(|p| p.evaluations).sum();
    let centres: Vec<[f64; 2]> = maps
        .iter()
        .map(|m| {
            let (o, e) = (m.origin(), m.extent());
            [o[0] + e[0] / 2.0, o[1] + e[1] / 2.0]
        })
        .collect();
    // A placement is checked with what a match would measure; a pair that cannot be prepared
    // (impossible after `check_maps`) does not count against it.
    let check = |i: usize, j: usize, pose: &Pose2| {
        pair_agreement(maps, i, j, pose, options).unwrap_or((0.0, 0.0, 0))
    };
    let (transforms, placed_by, order, refused) =
        place(&pairs, &centres, &options.acceptance, &check);
    let mut outcomes = Vec::with_capacity(n);
    for k in 0..n {
        if k == 0 {
            outcomes.push(MapOutcome {
                transform: Pose2::IDENTITY,
                accepted: true,
                omega: 1.0,
                psi: 0.0,
                overlap: 1.0,
                matched_to: None,
                runner_up_margin: None,
                confidence: 1.0,
                reason: "the reference map".to_string(),
            });
            continue;
        }
        if let (Some(t), Some(pk)) = (transforms[k], placed_by[k]) {
            let p = &pairs[pk];
            outcomes.push(MapOutcome {
                transform: t,
                accepted: true,
                omega: p.evaluation.omega,
                psi: p.evaluation.psi,
                overlap: p.overlap_fraction,
                matched_to: Some(if p.i == k { p.j } else { p.i }),
                runner_up_margin: p.runner_up_margin,
                confidence: p.confidence,
                reason: p.reason.clone(),
            });
            continue;
        }
        if let Some((transform, why, pk)) = &refused[k] {
            outcomes.push(declined(&pairs[*pk], *transform, why.clone()));
            continue;
        }
        // Not merged: report its best match (by confidence), whatever it was.
        let best = pairs
            .iter()
            .filter(|p| p.i == k || p.j == k)
            .max_by(|a, b| a.agreeing_cells().total_cmp(&b.agreeing_cells()));
        let outcome = match best {
            Some(p) => {
                let other = if p.i == k { p.j } else { p.i };
                let transform = transforms[other].map_or(Pose2::IDENTITY, |to| {
                    if p.i == k {
                        to.compose(&p.pose.inverse())
                    } else {
                        to.compose(&p.pose)
                    }
                });
                let why = if p.accepted {
                    format!(
                        "not connected to map 0: its best match (with map {other}) was accepted, but map {other} was not merged"
                    )
                } else {
                    format!(
                        "no merged map accepts it; best match (with map {other}) {}",
                        p.reason
                    )
                };
                declined(p, transform, why)
            }
            None => MapOutcome {
                transform: Pose2::IDENTITY,
                accepted: false,
                omega: 0.0,
                psi: 0.0,
                overlap: 0.0,
                matched_to: None,
                runner_up_margin: None,
                confidence: 0.0,
                reason: "no match was searched".to_string(),
            },
        };
        outcomes.push(outcome);
    }
    let layers: Vec<(&BeliefGrid, Pose2)> = order
        .iter()
        .map(|&k| (&maps[k], transforms[k].expect("merged maps are placed")))
        .collect();
    let merged = fuse(&layers)?;
    Ok(MergeOutcome {
        maps: outcomes,
        pairs,
        order,
        evaluations,
        seconds: t0.elapsed().as_secs_f64(),
        merged,
    })
}

/// Fuses `layers` (each a grid and the pose of its frame in the first layer's frame) into the
/// first layer's frame: a canvas of the first layer's resolution, its cells aligned with the
/// first layer's, holding the first layer's whole grid and every other layer's known cells;
/// each layer resampled by nearest cell; beliefs added over the layers and clamped to ±255.
/// The first layer's pose is taken as the identity.
pub fn fuse(layers: &[(&BeliefGrid, Pose2)]) -> Result<BeliefGrid, MergeError> {
    let (base, _) = *layers.first().ok_or(MergeError::NoMaps)?;
    let res = base.resolution();
    let o = base.origin();
    // Canvas bounds, in base cells (may be negative): the base grid …
    let (mut lo, mut hi) = (
        [0i64, 0i64],
        [base.width() as i64 - 1, base.height() as i64 - 1],
    );
    // … grown to hold the corners of every other layer's known cells.
    for (g, pose) in &layers[1..] {
        let Some((i0, j0, i1, j1)) = g.known_bounds() else {
            continue;
        };
        let go = g.origin();
        let gr = g.resolution();
        for (ci, cj) in [(i0, j0), (i1 + 1, j0), (i0, j1 + 1), (i1 + 1, j1 + 1)] {
            let p = pose.apply([go[0] + ci as f64 * gr, go[1] + cj as f64 * gr]);
            let u = [((p[0] - o[0]) / res).floor(), ((p[1] - o[1]) / res).floor()];
            if !(u[0].is_finite() && u[1].is_finite()) || u[0].abs() > 1e9 || u[1].abs() > 1e9 {
                return Err(MergeError::CanvasTooLarge { cells: u64::MAX });
            }
            for a in 0..2 {
                lo[a] = lo[a].min(u[a] as i64);
                hi[a] = hi[a].max(u[a] as i64);
            }
        }
    }
    let (w, h) = ((hi[0] - lo[0] + 1) as u64, (hi[1] - lo[1] + 1) as u64);
    if w * h > MAX_CANVAS_CELLS {
        return Err(MergeError::CanvasTooLarge { cells: w * h });
    }
    let (w, h) = (w as usize, h as usize);
    let origin = [o[0] + lo[0] as f64 * res, o[1] + lo[1] as f64 * res];
    let mut sum = vec![0i32; w * h];
    for (g, pose) in layers {
        let inv = pose.inverse();
        let go = g.origin();
        let gr = g.resolution();
        // The canvas cells this layer can reach: its known box moved by the pose.
        let Some((i0, j0, i1, j1)) = g.known_bounds() else {
            continue;
        };
        let (mut clo, mut chi) = ([i64::MAX; 2], [i64::MIN; 2]);
        for (ci, cj) in [(i0, j0), (i1 + 1, j0), (i0, j1 + 1), (i1 + 1, j1 + 1)] {
            let p = pose.apply([go[0] + ci as f64 * gr, go[1] + cj as f64 * gr]);
            let u = [
                ((p[0] - origin[0]) / res).floor() as i64,
                ((p[1] - origin[1]) / res).floor() as i64,
            ];
            for a in 0..2 {
                clo[a] = clo[a].min(u[a] - 1);
                chi[a] = chi[a].max(u[a] + 1);
            }
        }
        let (x0, x1) = (clo[0].max(0) as usize, chi[0].min(w as i64 - 1));
        let (y0, y1) = (clo[1].max(0) as usize, chi[1].min(h as i64 - 1));
        if x1 < 0 || y1 < 0 {
            continue;
        }
        for y in y0..=y1 as usize {
            for x in x0..=x1 as usize {
                let centre = [
                    origin[0] + (x as f64 + 0.5) * res,
                    origin[1] + (y as f64 + 0.5) * res,
                ];
                if let Some((a, b)) = g.cell_at(inv.apply(centre)) {
                    sum[y * w + x] += g.get(a, b) as i32;
                }
            }
        }
    }
    let m = MAX_BELIEF as i32;
    let cells = sum.into_iter().map(|v| v.clamp(-m, m) as i16).collect();
    Ok(BeliefGrid::from_cells(w, h, res, origin, cells).expect("a valid canvas"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair(i: usize, j: usize, pose: Pose2, agreeing: usize) -> PairMatch {
        PairMatch {
            i,
            j,
            pose,
            evaluation: Evaluation {
                psi: 1.0,
                omega: 1.0,
                overlap: agreeing,
            },
            overlap_fraction: 0.5,
            runner_up_margin: None,
            evidence: Evidence::default(),
            confidence: 1.0,
            accepted: true,
            reason: "accepted".into(),
            evaluations: 1,
        }
    }

    /// The poses of maps 1, 2 and 3 in map 0's frame in the placement tests.
    const TRUE_POSES: [Pose2; 3] = [
        Pose2 {
            x: 2.0,
            y: 0.0,
            theta: 0.3,
        },
        Pose2 {
            x: 0.0,
            y: 3.0,
            theta: -0.2,
        },
        Pose2 {
            x: 1.0,
            y: 1.0,
            theta: 0.1,
        },
    ];

    /// `t` (in map 0's frame) in the frame of a map at `of`.
    fn in_frame(of: Pose2, t: Pose2) -> Pose2 {
        of.inverse().compose(&t)
    }

    /// Maps 1 and 2 placed by their most confident matches; map 3, which map 1 and map 2
    /// accept at places 2 m apart, is declined as ambiguous; consistent matches are fine.
    #[test]
    fn a_map_two_merged_maps_place_differently_is_declined() {
        let [t1, t2, t3] = TRUE_POSES;
        let (centres, acc) = ([[0.0, 0.0]; 4], AcceptanceOptions::default());
        // No check can tell the placements apart: both agree with every merged map.
        let no_overlap = |_: usize, _: usize, _: &Pose2| (1.0, 0.0, 0);
        let consistent = [
            pair(0, 1, t1, 900),
            pair(0, 2, t2, 800),
            pair(1, 3, in_frame(t1, t3), 700),
            pair(2, 3, in_frame(t2, t3), 600),
        ];
        let (transforms, _, order, ambiguous) = place(&consistent, &centres, &acc, &no_overlap);
        assert_eq!(order, vec![0, 1, 2, 3]);
        assert!(ambiguous.iter().all(Option::is_none));
        let t = transforms[3].unwrap();
        assert!((t.x - t3.x).abs() < 1e-9 && (t.y - t3.y).abs() < 1e-9);
        let mut conflicting = consistent.clone();
        conflicting[3].pose = in_frame(t2, Pose2::new(3.0, 1.0, 0.1));
        let (transforms, _, order, ambiguous) = place(&conflicting, &centres, &acc, &no_overlap);
        assert_eq!(order, vec![0, 1, 2]);
        assert!(transforms[3].is_none());
        let why = &ambiguous[3].as_ref().unwrap().1;
        assert!(
            why.contains("maps 1 and 2") && why.contains("2.00 m"),
            "{why}"
        );
        // Within the bounds (0.5 m, 5°) is agreement.
        conflicting[3].pose = in_frame(t2, Pose2::new(1.3, 1.0, 0.1 + 3f64.to_radians()));
        let (_, _, order, _) = place(&conflicting, &centres, &acc, &no_overlap);
        assert_eq!(order, vec![0, 1, 2, 3]);
    }

    /// A check that knows where map 3 truly is (`t3`): ω 0.95 there against every map, 0.85
    /// anywhere else (with overlap enough to judge); maps 0–2 agree wherever they are placed.
    fn knowing(
        t3: Pose2,
        transforms: [Pose2; 3],
    ) -> impl Fn(usize, usize, &Pose2) -> (f64, f64, usize) {
        move |i, j, pose| {
            if i != 3 && j != 3 {
                return (0.95, 0.5, 5000);
            }
            // The pose of map 3 in map 0's frame that this relative pose implies.
            let implied = if j == 3 {
                transforms[i].compose(pose)
            } else {
                transforms[j].compose(&pose.inverse())
            };
            let right = (implied.x - t3.x).hypot(implied.y - t3.y) < 0.1;
            (if right { 0.95 } else { 0.85 }, 0.5, 5000)
        }
    }

    /// Of two conflicting placements the one that agrees with every merged map wins, even
    /// when it comes from the less confident match; a placement contradicted by a merged map
    /// other than the one that placed it is declined.
    #[test]
    fn placements_are_checked_against_every_merged_map() {
        let [t1, t2, t3] = TRUE_POSES;
        let (centres, acc) = ([[0.0, 0.0]; 4], AcceptanceOptions::default());
        let check = knowing(t3, [Pose2::IDENTITY, t1, t2]);
        let wrong = Pose2::new(3.0, 1.0, 0.1);
        // Map 1's (more confident) match is wrong, map 2's right.
        let pairs = [
            pair(0, 1, t1, 900),
            pair(0, 2, t2, 800),
            pair(1, 3, in_frame(t1, wrong), 700),
            pair(2, 3, in_frame(t2, t3), 600),
        ];
        let (transforms, placed_by, order, ambiguous) = place(&pairs, &centres, &acc, &check);
        assert_eq!(order, vec![0, 1, 2, 3]);
        assert!(ambiguous[3].is_none());
        assert_eq!(placed_by[3], Some(3));
        let t = transforms[3].unwrap();
        assert!((t.x - t3.x).abs() < 1e-9 && (t.y - t3.y).abs() < 1e-9);
        // Only the wrong match accepted: map 0 contradicts the placement.
        let mut lone = pairs.clone();
        lone[3].accepted = false;
        let (transforms, _, order, ambiguous) = place(&lone, &centres, &acc, &check);
        assert_eq!(order, vec![0, 1, 2]);
        assert!(transforms[3].is_none());
        let why = &ambiguous[3].as_ref().unwrap().1;
        assert!(why.starts_with("contradicted: map 1 accepts it"), "{why}");
        assert!(why.contains("merged map 0 (ω 0.850"), "{why}");
        // Too little overlap to judge is no contradiction.
        let blind = |_: usize, _: usize, _: &Pose2| (0.5, 0.01, 50);
        let (_, _, order, _) = place(&lone, &centres, &acc, &blind);
        assert_eq!(order, vec![0, 1, 2, 3]);
    }
}
