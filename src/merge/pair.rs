//! One pairwise match: search map `j` in map `i`'s frame, polish the pose, gather the
//! evidence and judge it ([`match_pair`]).

use super::DEFAULT_ALGORITHM;
use super::evidence::{self, Evidence, Mode, WallView};
use super::{MergeError, MergeOptions, SearchedMap, StageTimes};
use crate::geometry::Pose2;
use crate::metric::{Evaluation, FastPsi, Objective};
use crate::search::{
    Algorithm, Problem, SearchObserver, SearchRequest, SearchSpace, StopCause, Unfinished, search,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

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
    /// Set when the search stopped at [`MergeOptions::time_limit`] before it finished (its
    /// pose the best found; for branch-and-bound with the gap to the proven bound).
    #[serde(default)]
    pub unfinished: Option<crate::search::Unfinished>,
    /// Wall time of the match's stages (preparation, search, polish, acceptance).
    #[serde(default)]
    pub times: StageTimes,
}

impl PairMatch {
    /// How many cells agree: ω · overlap (the N-map merge breaks ties of confidence by it).
    pub fn agreeing_cells(&self) -> f64 {
        self.evaluation.omega * self.evaluation.overlap as f64
    }
}

/// The objective of maps `i` and `j` of `maps` (each prepared once for the whole merge).
fn objective(
    maps: &[SearchedMap],
    i: usize,
    j: usize,
    options: &MergeOptions,
) -> Result<FastPsi, MergeError> {
    options
        .objective_of(&maps[i], &maps[j])
        .map_err(|source| MergeError::Map { index: j, source })
}

/// ω, overlap fraction (of the smaller map) and overlap cells of maps `i` and `j` with `j`
/// at `pose` in `i`'s frame, as a match of them measures them; `None` if the pair cannot be
/// compared (never after [`check_maps`](super::check_maps)).
pub(super) fn pair_agreement(
    maps: &[SearchedMap],
    i: usize,
    j: usize,
    pose: &Pose2,
    options: &MergeOptions,
) -> Option<(f64, f64, usize)> {
    let fast = objective(maps, i, j, options).ok()?;
    let e = fast.evaluate(pose);
    let (m1, m2) = (&maps[i].grid, &maps[j].grid);
    let smaller = m1.counts().known().min(m2.counts().known()).max(1);
    Some((e.omega, e.overlap as f64 / smaller as f64, e.overlap))
}

/// At most this many of a search's alternative modes are compared with its winner.
const MAX_RIVALS: usize = 3;

/// Searches map `j` in map `i`'s frame, polishes and judges the match. The maps are prepared
/// once for the whole merge ([`MergeOptions::searched_map`]) and must have passed
/// `check_maps` (equal resolutions, something known).
///
/// The exact strategy (branch-and-bound) first searches as the default does and judges that
/// pose; below [`MergeOptions::exact_min_confidence`] (or the acceptance's
/// `min_confidence`, if lower) the pair is declined on it without the
/// exact search (marked unfinished, [`StopCause::DeclinedBeforeProof`]), else the exact search
/// runs and its pose is judged (the default's search, polish and judging counted in the
/// search stage).
pub fn match_pair(
    maps: &[SearchedMap],
    i: usize,
    j: usize,
    options: &MergeOptions,
    observer: Option<&mut dyn SearchObserver>,
) -> Result<PairMatch, MergeError> {
    let since = std::time::Instant::now();
    let fast = objective(maps, i, j, options)?;
    let (m1, m2) = (&maps[i].grid, &maps[j].grid);
    let prepare = since.elapsed().as_secs_f64();
    // The maps' distances to their walls, for judging every pose the pair's searches find
    // (counted as acceptance).
    let since = std::time::Instant::now();
    let view = WallView::new(m1, m2);
    let view_s = since.elapsed().as_secs_f64();
    let times = StageTimes {
        prepare,
        acceptance: view_s,
        ..StageTimes::default()
    };
    let space = SearchSpace::for_maps(m1, m2);
    let problem = Problem {
        m1,
        m2,
        objective: &fast,
    };
    let request = SearchRequest {
        space,
        budget: options.budget.max(1),
        seed: options.seed,
        deadline: options
            .time_limit
            .map(|s| std::time::Instant::now() + std::time::Duration::from_secs_f64(s)),
    };
    let searched = |algorithm, observer, mut times: StageTimes| {
        let since = std::time::Instant::now();
        let result = search(algorithm, &problem, &request, observer);
        times.search += since.elapsed().as_secs_f64();
        times.pyramid += result.times.pyramid;
        times.coarse_scan += result.times.coarse_scan;
        times.windows += result.times.windows;
        judged(&problem, &space, &view, (i, j), result, options, times)
    };
    let gate = options.exact_gate();
    if options.algorithm == Algorithm::BranchAndBound && gate > 0.0 {
        let mut first = searched(DEFAULT_ALGORITHM, None, times);
        if first.confidence < gate {
            first.unfinished = Some(Unfinished {
                gap: None,
                cause: StopCause::DeclinedBeforeProof,
            });
            first.reason = format!(
                "{}; the exact search was not run: the default search's best pose has confidence {:.1e}, below {gate} (exact_min_confidence)",
                first.reason, first.confidence
            );
            return Ok(first);
        }
        // The default search's whole work (its polish and judging too) counts as search.
        let mut times = first.times;
        times.search += times.polish + times.acceptance - view_s;
        (times.polish, times.acceptance) = (0.0, view_s);
        let mut exact = searched(options.algorithm, observer, times);
        exact.evaluations += first.evaluations;
        return Ok(exact);
    }
    Ok(searched(options.algorithm, observer, times))
}

/// Polishes the pose `result` found for map `j` in map `i`'s frame and judges the match:
/// the search's winner and its alternative modes compared by their walls (`view`, built once
/// per pair), the evidence gathered, the acceptance's decision. `times` holds the stages so far; the polish and the
/// acceptance are added.
fn judged(
    problem: &Problem,
    space: &SearchSpace,
    view: &WallView,
    (i, j): (usize, usize),
    result: crate::search::SearchResult,
    options: &MergeOptions,
    mut times: StageTimes,
) -> PairMatch {
    let lap = |since: &mut std::time::Instant| {
        let now = std::time::Instant::now();
        let seconds = (now - *since).as_secs_f64();
        *since = now;
        seconds
    };
    let mut since = std::time::Instant::now();
    let (m1, m2) = (problem.m1, problem.m2);
    let mut evaluations = result.evaluations;
    // The search's winner and its distinct alternative modes, each with its wall agreement;
    // the mode whose walls agree best is the match (see the module docs), the best of the
    // others its rival. Modes are compared as the search left them: polishing only one would
    // favour it.
    let scored: Vec<&crate::search::Scored> = std::iter::once(&result.best)
        .chain(result.alternatives.iter().take(MAX_RIVALS))
        .collect();
    let mut modes: Vec<Mode> = scored.par_iter().map(|s| Mode::at(s, view)).collect();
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
    let mut acceptance = lap(&mut since);
    if options.polish {
        let (p, e, n) = polish(problem.objective, space, &pose, &evaluation, options);
        pose = p;
        evaluation = e;
        evaluations += n;
    }
    times.polish += lap(&mut since);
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
    acceptance += lap(&mut since);
    times.acceptance += acceptance;
    PairMatch {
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
        times,
        unfinished: result.unfinished,
    }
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
