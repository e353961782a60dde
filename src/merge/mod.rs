//! Merging maps: a pairwise search, a local polish, acceptance, fusion, and N maps merged one
//! after another in the order of the most confident placement (the paper's section 4.2: "if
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
//! **N maps.** Every map is cropped, despeckled and given its distance maps once
//! ([`MergeOptions::searched_map`]), for all its pairs and placement checks. Every pair is
//! searched; starting from map 0, the not-yet-merged map with the most confident placement
//! is added next, its transform composed into map 0's frame. A placement's confidence is the
//! product of the confidences of the accepted matches chaining it to map 0 (each must be
//! right; ties go to the most agreeing cells, `ω · overlap`), and must reach the acceptance's
//! `min_confidence` like a single match; it is the map's reported confidence. A map no merged map
//! accepts is reported, not forced in; so is a map that two merged maps accept at different
//! places (their placements more than the acceptance's disagreement bounds apart): one of
//! the two matches is wrong, and which is not known.
//!
//! **Despeckling.** The searches see each map without its isolated occupied cells
//! ([`MergeOptions::despeckle`]); fusion uses the maps as given.

pub mod evidence;
mod fuse;
pub mod memory;
mod options;
mod pair;
mod placement;

pub use fuse::fuse;
pub use options::{
    AcceptanceOptions, DEFAULT_ALGORITHM, DEFAULT_EXACT_MIN_CONFIDENCE, DEFAULT_MAX_MEMORY_MB,
    DEFAULT_MIN_CONFIDENCE, DEFAULT_MIN_OMEGA_LEAD, MergeOptions, SearchedMap,
};
use pair::pair_agreement;
pub use pair::{MergeObserver, PairMatch, match_pair};
use placement::{Placements, declined, place};

use crate::geometry::Pose2;
use crate::grid::BeliefGrid;
use crate::metric::{MetricError, check_pair};
use crate::search::SearchObserver;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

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

/// Wall time of a merge's stages, seconds, summed over its pairwise matches. `search` is
/// each search whole; `pyramid`, `coarse_scan` and `windows` are its parts where the
/// strategy has them ([`crate::search::SearchTimes`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimes {
    /// Resampling to the first map's cell size, and cropping every map to its known cells,
    /// despeckling it and building its distance maps (once per map, for all its pairs), and
    /// per pair the evaluator's set-up.
    pub prepare: f64,
    /// The pairwise searches.
    pub search: f64,
    /// Of the searches: the map pyramids and the coarser levels' distance maps.
    pub pyramid: f64,
    /// Of the searches: the coarse scans.
    pub coarse_scan: f64,
    /// Of the searches: the finer levels' windows and the final refinement.
    pub windows: f64,
    /// The local polish of each match.
    pub polish: f64,
    /// Gathering each match's evidence and judging it.
    pub acceptance: f64,
    /// Placing the maps in map 0's frame (for N maps, checking each placement against the
    /// merged maps).
    pub placement: f64,
    /// Fusing the accepted maps.
    pub fusion: f64,
}

impl StageTimes {
    /// `self` with `other`'s times added.
    fn plus(mut self, other: &StageTimes) -> StageTimes {
        self.prepare += other.prepare;
        self.search += other.search;
        self.pyramid += other.pyramid;
        self.coarse_scan += other.coarse_scan;
        self.windows += other.windows;
        self.polish += other.polish;
        self.acceptance += other.acceptance;
        self.placement += other.placement;
        self.fusion += other.fusion;
        self
    }

    /// The stages as `(name, seconds)`, in pipeline order (the names of `--json`'s `stages`).
    pub fn named(&self) -> [(&'static str, f64); 9] {
        [
            ("prepare", self.prepare),
            ("search", self.search),
            ("pyramid", self.pyramid),
            ("coarse_scan", self.coarse_scan),
            ("windows", self.windows),
            ("polish", self.polish),
            ("acceptance", self.acceptance),
            ("placement", self.placement),
            ("fusion", self.fusion),
        ]
    }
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
    /// Wall time of the stages.
    pub times: StageTimes,
    /// The accepted maps fused in map 0's frame.
    pub merged: BeliefGrid,
    /// The peak memory estimated before the merge started, MB ([`memory`]).
    pub memory_estimate_mb: f64,
}

impl MergeOutcome {
    /// The match that decided map `k`: the one that placed it (with the map it was matched
    /// to), else its match with map 0; `None` for map 0 and for maps no match was searched for.
    pub fn deciding_pair(&self, k: usize) -> Option<&PairMatch> {
        let matched_to = self.maps.get(k)?.matched_to;
        let with = |p: &&PairMatch, other: Option<usize>| {
            (p.i == k && Some(p.j) == other) || (p.j == k && Some(p.i) == other)
        };
        self.pairs
            .iter()
            .find(|p| matched_to.is_some() && with(p, matched_to))
            .or_else(|| self.pairs.iter().find(|p| k != 0 && with(p, Some(0))))
    }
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
    /// The merge would need more memory than [`MergeOptions::max_memory_mb`] allows.
    #[error(
        "the merge would need about {estimate_mb:.0} MB (estimated from the maps' sizes), more \
         than the limit of {limit_mb:.0} MB: raise the limit (--max-memory MB) or merge smaller \
         or coarser maps"
    )]
    TooMuchMemory {
        /// The estimated peak, MB.
        estimate_mb: f64,
        /// The limit, MB.
        limit_mb: f64,
    },
    /// [`MergeOptions::max_memory_mb`] is not a positive number of MB.
    #[error("memory limit {0} MB: expected a positive number of MB")]
    MemoryLimit(f64),
    /// [`MergeOptions::exact_min_confidence`] is not a number in [0, 1].
    #[error("exact-search confidence {0}: expected a number from 0 to 1")]
    ExactMinConfidence(f64),
    /// [`MergeOptions::time_limit`] is not a positive number of seconds.
    #[error("time limit {0} s: expected a positive number of seconds")]
    TimeLimit(f64),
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

/// The reason of map `k`, placed by match `p` at confidence `placed`: the match's own, and
/// where merged maps accept it elsewhere the placement's `note` (which gives the confidence
/// weighed against them), else where the chain is longer than that one match the map it went
/// through and the chain's confidence.
fn chain_reason(p: &PairMatch, k: usize, placed: f64, note: Option<&str>) -> String {
    let through = if p.i == k { p.j } else { p.i };
    match note {
        Some(note) => format!("{}; map {through} places it, but {note}", p.reason),
        None if through != 0 => format!(
            "{}; through map {through}: chain confidence {placed:.2}",
            p.reason
        ),
        None => p.reason.clone(),
    }
}

/// Merges `maps` into the frame of the first (maps of another cell size resampled to the
/// first's): every pair searched, maps added in the order of their placements' chain
/// confidence, the accepted ones fused (see the module docs).
pub fn merge_maps(
    maps: &[BeliefGrid],
    options: &MergeOptions,
    mut observer: Option<&mut dyn MergeObserver>,
) -> Result<MergeOutcome, MergeError> {
    let t0 = std::time::Instant::now();
    if let Some(t) = options.time_limit
        && std::time::Duration::try_from_secs_f64(t).map_or(true, |d| d.is_zero())
    {
        return Err(MergeError::TimeLimit(t));
    }
    if let Some(m) = options.max_memory_mb
        && !(m.is_finite() && m > 0.0)
    {
        return Err(MergeError::MemoryLimit(m));
    }
    if !(0.0..=1.0).contains(&options.exact_min_confidence) {
        return Err(MergeError::ExactMinConfidence(options.exact_min_confidence));
    }
    let resampled;
    let maps = match at_first_resolution(maps) {
        Some(r) => {
            resampled = r;
            &resampled[..]
        }
        None => maps,
    };
    check_maps(maps)?;
    let estimate_mb =
        memory::estimated_peak_bytes(maps, options, rayon::current_num_threads()) as f64 / 1e6;
    if let Some(limit_mb) = options.max_memory_mb
        && estimate_mb > limit_mb
    {
        return Err(MergeError::TooMuchMemory {
            estimate_mb,
            limit_mb,
        });
    }
    // Each map cropped, despeckled and given its distance maps once, for all its pairs.
    let searched: Vec<SearchedMap> = maps
        .par_iter()
        .enumerate()
        .map(|(index, m)| {
            let which = if index == 0 { 1 } else { 2 };
            options
                .searched_map(m, which)
                .map_err(|source| MergeError::Map { index, source })
        })
        .collect::<Result<_, _>>()?;
    let prepared = t0.elapsed().as_secs_f64();
    let n = maps.len();
    let mut pairs = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let mut obs = observer.as_deref_mut().and_then(|o| o.pair(i, j));
            let m = match_pair(
                &searched,
                i,
                j,
                options,
                obs.as_deref_mut().map(|o| o as &mut dyn SearchObserver),
            )?;
            pairs.push(m);
        }
    }
    let evaluations = pairs.iter().map(|p| p.evaluations).sum();
    let t_place = std::time::Instant::now();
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
        pair_agreement(&searched, i, j, pose, options).unwrap_or((0.0, 0.0, 0))
    };
    let Placements {
        transforms,
        placed_by,
        chain_confidence,
        notes,
        order,
        refused,
    } = place(&pairs, &centres, &options.acceptance, &check);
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
                confidence: chain_confidence[k],
                reason: chain_reason(p, k, chain_confidence[k], notes[k].as_deref()),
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
                let why = if let (true, Some(_)) = (p.accepted, transforms[other]) {
                    format!(
                        "its best match (with map {other}) was accepted at confidence {:.2}, but map {other} is placed at confidence {:.2}: the chain's {:.2} is below {:.2}",
                        p.confidence,
                        chain_confidence[other],
                        p.confidence * chain_confidence[other],
                        options.acceptance.min_confidence
                    )
                } else if p.accepted {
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
    let placement = t_place.elapsed().as_secs_f64();
    let t_fuse = std::time::Instant::now();
    let layers: Vec<(&BeliefGrid, Pose2)> = order
        .iter()
        .map(|&k| (&maps[k], transforms[k].expect("merged maps are placed")))
        .collect();
    let merged = fuse(&layers)?;
    let times = pairs.iter().fold(
        StageTimes {
            prepare: prepared,
            placement,
            fusion: t_fuse.elapsed().as_secs_f64(),
            ..StageTimes::default()
        },
        |t, p| t.plus(&p.times),
    );
    Ok(MergeOutcome {
        maps: outcomes,
        pairs,
        order,
        evaluations,
        seconds: t0.elapsed().as_secs_f64(),
        times,
        merged,
        memory_estimate_mb: estimate_mb,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A time limit that is not a positive number of seconds, or an exact-search confidence
    /// outside [0, 1], is an error naming it, before any work; a positive time limit that the
    /// exact search hits marks the pair unfinished.
    #[test]
    fn time_limits_are_checked_and_reported() {
        let world = crate::synthetic::rooms(60, 50, 0.05, 3);
        let maps = [world.clone(), world];
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e300] {
            let options = MergeOptions {
                time_limit: Some(bad),
                ..MergeOptions::default()
            };
            let e = merge_maps(&maps, &options, None).unwrap_err();
            assert!(matches!(e, MergeError::TimeLimit(_)), "{bad}: {e}");
            assert!(e.to_string().contains("positive number of seconds"), "{e}");
        }
        for bad in [-0.5, 1.5, f64::NAN] {
            let options = MergeOptions {
                exact_min_confidence: bad,
                ..MergeOptions::default()
            };
            let e = merge_maps(&maps, &options, None).unwrap_err();
            assert!(matches!(e, MergeError::ExactMinConfidence(_)), "{bad}: {e}");
        }
        let options = MergeOptions {
            algorithm: crate::search::Algorithm::BranchAndBound,
            time_limit: Some(1e-9),
            ..MergeOptions::default()
        };
        let out = merge_maps(&maps, &options, None).unwrap();
        let gap = out.pairs[0].unfinished.and_then(|u| u.gap);
        assert!(
            gap.is_some_and(|g| g >= 0.0),
            "{:?}",
            out.pairs[0].unfinished
        );
    }
}
