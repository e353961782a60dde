//! Coarse-to-fine search (beyond the paper): exhaustive on coarsened maps, then exhaustive in
//! small windows at every finer level, for several candidates at once. Built from
//! [`branch_and_bound`]: its windows are exact branch-and-bound searches when the objective
//! has no clamped tables, and maps too small to halve are searched by it whole.
//!
//! 1. Both maps are halved (`halved`: a coarse cell is occupied if
//!    any of its fine cells is) until each has at most [`Options::coarse_known_cells`] known
//!    cells. Each level has its own fast ψ: the objective's distance, with its caps (in cells)
//!    halved with the cells.
//! 2. At the coarsest level every pose of the [`Lattice`] (1 coarse cell, the rotation step
//!    that moves the farthest known cell by at most one coarse cell) is evaluated, in
//!    parallel: this is brute force on maps small enough for it to be cheap (for the merge's
//!    overlap-aware capped ψ, a whole rotation at a time by [`correlate`]).
//! 3. The [`Options::candidates`] best poses that are pairwise *far* apart
//!    ([`Options::far_cells`] coarse cells or [`Options::far_degrees`]) are kept: coarse ψ
//!    can rank the true mode below a wrong one, but rarely below the tenth. Steps 1–3 are
//!    `coarse_modes`.
//! 4. Level by level, each candidate is refined by an exhaustive search of the lattice of a
//!    window around it (`window`: ± `COARSE_WINDOW_CELLS`
//!    coarse cells, ± `COARSE_WINDOW_STEPS` coarse
//!    rotation steps): for an overlap-aware capped ψ every window pose is scored by
//!    [`correlate`] (50–100× cheaper than evaluating it) and the best evaluated with the
//!    objective (`RESCORED` of them at the finest level); for any other objective by exact
//!    branch-and-bound. After each level only the better half (at least
//!    [`Options::finalists`]) goes on. At the finest level the caller's objective is used and
//!    the winner is refined below the lattice (`refine`), the trials ranked by its ψ alone
//!    ([`FastPsi::psi_only`]: the same ψ without ω, which reads every known cell).
//!
//! The result is the optimum within the final windows (up to correlation landing cells within
//! rounding of a cell edge), not over the whole space (that is [`branch_and_bound`]); the
//! runner-up margin is the finest ψ of the best finalist far from the winner minus the
//! winner's, capped at [`Options::margin_cap`] (reported at the cap when every finalist
//! converged to the winner). Deterministic: no random choice is made,
//! and parallel results are collected in lattice order.

use super::branch_and_bound;
use super::clamped::{ClampedTables, clamped_tables};
use super::coarse::{Candidate, Coarse, ModeOptions, coarse_modes, far_apart};
use super::compass::refine;
use super::correlate::{Correlation, CorrelationCells, TranslationBox, correlate};
use super::lattice::Lattice;
use super::pyramid::{level_objective, window};
use super::{
    Evaluator, Numbered, Problem, Scored, SearchObserver, SearchRequest, SearchResult, SearchSpace,
    SearchTimes, Trials,
};
use crate::metric::{DistanceKind, FastPsi, Objective};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Options of the coarse-to-fine search; `Default` gives the documented values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Options {
    /// Halve the maps until each has at most this many known cells (default 1500: 200 × 200
    /// maps are halved twice).
    pub coarse_known_cells: usize,
    /// The coarsest level scores every this-many-th rotation of its lattice (default 2: about
    /// 4.6° on 200 × 200 maps halved twice, the paper's lattice is 4°) …
    pub rotation_stride: usize,
    /// … and scores each pose from every this-many-th known cell (default 1: every cell. With
    /// 2, half the coarse level's time, the drift scenario's true mode fell out of the candidates and
    /// a pose 180° off won; with 1 the merge finds the pose exact branch-and-bound finds, and
    /// every other scenario's result is unchanged).
    pub cell_stride: usize,
    /// Distinct coarse poses refined (default 16).
    pub candidates: usize,
    /// Candidates kept to the finest level, at least (default 3).
    pub finalists: usize,
    /// "Far apart" at the coarsest level: candidate centres more than this many coarse cells
    /// apart … (default 3).
    pub far_cells: f64,
    /// … or rotations more than this many degrees apart (default 10).
    pub far_degrees: f64,
    /// Margins above this (ψ cells) are reported as this (default 2).
    pub margin_cap: f64,
}

impl Default for Options {
    fn default() -> Self {
        let modes = ModeOptions::default();
        Options {
            coarse_known_cells: modes.coarse_known_cells,
            rotation_stride: modes.rotation_stride,
            cell_stride: modes.cell_stride,
            candidates: modes.candidates,
            finalists: 3,
            far_cells: modes.far_cells,
            far_degrees: modes.far_degrees,
            margin_cap: 2.0,
        }
    }
}

impl Options {
    /// The options of steps 1–3 (the coarse modes).
    pub fn modes(&self) -> ModeOptions {
        ModeOptions {
            coarse_known_cells: self.coarse_known_cells,
            rotation_stride: self.rotation_stride,
            cell_stride: self.cell_stride,
            candidates: self.candidates,
            far_cells: self.far_cells,
            far_degrees: self.far_degrees,
        }
    }
}

/// Poses of a window re-scored with the objective at the finest level, best correlation ψ
/// first.
const RESCORED: usize = 4;

/// A window searched by [`correlate`]: ψ at every pose of its [`Lattice`]; the best pose
/// (at the finest level, the [`RESCORED`] best, then the winner refined below the lattice)
/// scored with `problem.objective`, which `fast` (tables `tables`) is: by its ψ alone unless
/// an observer watches, the finest window's winner evaluated whole (a coarser window's best
/// carries ω and overlap 0). Returns the result (evaluations: the correlated poses and the
/// objective's) and the lattice's rotation step.
fn correlate_window(
    problem: &Problem,
    fast: &FastPsi,
    tables: &ClampedTables<f64>,
    space: &SearchSpace,
    finest: bool,
    observer: Option<&mut dyn SearchObserver>,
) -> (SearchResult, f64) {
    let lattice = Lattice::new(space, problem.m1, problem.m2);
    let bx = TranslationBox::all(&lattice);
    let cells = CorrelationCells::new(fast, bx, 1);
    let mut scored: Vec<(f64, usize, usize, usize)> = Vec::with_capacity(lattice.len() as usize);
    // The rotations are independent: in parallel, collected in rotation order.
    let rotations: Vec<Vec<f64>> = (0..lattice.ntheta)
        .into_par_iter()
        .map(|k| {
            correlate(&Correlation {
                fast,
                tables,
                lattice: &lattice,
                k,
                cells: &cells,
            })
        })
        .collect();
    for (k, psi) in rotations.iter().enumerate() {
        for b in 0..lattice.ny {
            for a in 0..lattice.nx {
                scored.push((psi[b * bx.na() + a], k, a, b));
            }
        }
    }
    let correlated = scored.len();
    // An observer sees the correlated poses in lattice order, then the evaluations after them.
    let mut numbered = observer.map(|inner| {
        for (n, &(psi, k, a, b)) in scored.iter().enumerate() {
            inner.correlated(n, &lattice.pose(k, a, b), psi);
        }
        Numbered {
            inner,
            offset: correlated,
        }
    });
    let keep = if finest { RESCORED } else { 1 };
    scored.sort_by(|x, y| x.0.total_cmp(&y.0));
    // Unobserved, the trials are ranked by ψ alone (the same ψ), and at the finest level the
    // winner alone is evaluated whole (the coarser levels' candidates are ranked by ψ only);
    // an observer sees every trial's ω and overlap.
    let trials = Trials::new(problem.objective, fast, numbered.is_some());
    let observer = numbered.as_mut().map(|n| n as &mut dyn SearchObserver);
    let mut evaluator = Evaluator::new(trials.objective(), usize::MAX, observer);
    for &(_, k, a, b) in scored.iter().take(keep) {
        evaluator.evaluate(lattice.pose(k, a, b));
    }
    if finest {
        let win = *evaluator.best().expect("a window has a pose");
        refine(&mut evaluator, &lattice, &win);
    }
    let mut r = evaluator.finish(None).expect("a window has a pose");
    if finest {
        r.best = trials.whole(r.best);
    }
    (r.after(correlated), lattice.dtheta)
}

/// Runs coarse-to-fine with `options`. Ignores `request.budget` (the work is set by the map
/// sizes and the options).
///
/// # Panics
/// If the maps cannot be compared (callers check the pair first, as every objective does).
///
/// # Example
///
/// The merge's ψ (truncated, overlap-aware: [`PsiSettings`](crate::metric::PsiSettings)'s
/// default) over the whole search space of a pair: map 2 is a partial view of map 1 moved by
/// 37° and a few cells.
///
/// ```
/// use mapmerge::metric::PsiSettings;
/// use mapmerge::search::{Problem, SearchRequest, SearchSpace, coarse_to_fine};
/// # let case = mapmerge::search::cases::standard(0); // an 80 × 80-cell pair, 37° apart
/// # let (m1, m2, truth) = (&case.m1, &case.m2, case.truth);
///
/// let objective = PsiSettings::default().objective(m1, m2)?;
/// let problem = Problem { m1, m2, objective: &objective };
/// let space = SearchSpace::for_maps(m1, m2);
/// let request = SearchRequest::new(space, 0, 0); // the budget is ignored
/// let options = coarse_to_fine::Options::default();
/// let result = coarse_to_fine::run(&problem, &request, &options, None);
/// // Map 2's centre within half a cell of where it truly lands, the rotation within 0.5°
/// // (the refinement goes below the lattice) …
/// assert!(space.is_near(&result.best.pose, &truth, 0.5, 0.5));
/// // … and no pose far from it comes close in ψ: an unambiguous match.
/// assert!(result.runner_up_margin.is_some_and(|m| m > 0.2));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn run(
    problem: &Problem,
    request: &SearchRequest,
    options: &Options,
    mut observer: Option<&mut dyn SearchObserver>,
) -> SearchResult {
    let Some(Coarse {
        pyramid,
        candidates,
        scored: mut used,
        seconds: [mut pyramid_seconds, coarse_seconds],
    }) = coarse_modes(problem, request, &options.modes())
    else {
        return branch_and_bound::run(
            problem,
            request,
            &branch_and_bound::Options::default(),
            observer,
        );
    };
    let levels = pyramid.len() - 1;
    let mut candidates = candidates;
    // Step 4: down the levels.
    let window_options = branch_and_bound::Options {
        refine: false,
        runner_up: false,
        ..branch_and_bound::Options::default()
    };
    let mut trace = Vec::new();
    let mut found_at = used;
    let mut window_seconds = 0.0;
    for level in (0..levels).rev() {
        let t0 = std::time::Instant::now();
        let (a, b) = &pyramid[level];
        let own;
        let objective: &dyn Objective = if level == 0 {
            problem.objective
        } else {
            own = level_objective(
                problem.objective,
                a,
                b,
                level as u8,
                DistanceKind::Euclidean,
            );
            &own
        };
        let sub = Problem {
            m1: a,
            m2: b,
            objective,
        };
        let o = branch_and_bound::Options {
            refine: level == 0,
            ..window_options
        };
        let fast = objective.as_fast_psi();
        let tables = fast.and_then(clamped_tables::<f64>);
        let t1 = std::time::Instant::now();
        pyramid_seconds += (t1 - t0).as_secs_f64();
        let refine = |c: &Candidate, obs: Option<&mut dyn SearchObserver>| {
            let space = window(request.space, a.resolution(), Some((c.best.pose, c.step)));
            match (fast, &tables) {
                (Some(f), Some(t)) => correlate_window(&sub, f, t, &space, level == 0, obs),
                _ => {
                    let (r, st) = branch_and_bound::run_with_stats(
                        &sub,
                        &SearchRequest {
                            space,
                            deadline: None,
                            ..*request
                        },
                        &o,
                        obs,
                    );
                    (r, st.rotation_step)
                }
            }
        };
        // The windows are independent: in parallel, unless an observer must see them (in
        // order); either way the results are taken in candidate order.
        let results: Vec<_> = match observer {
            Some(ref mut ob) if level == 0 => {
                // One timeline: each window's poses numbered after everything before them.
                let mut first = used;
                let mut out = Vec::with_capacity(candidates.len());
                for c in &candidates {
                    let mut numbered = Numbered {
                        inner: &mut **ob,
                        offset: first,
                    };
                    let r = refine(c, Some(&mut numbered));
                    first += r.0.evaluations;
                    out.push(r);
                }
                out
            }
            _ => candidates.par_iter().map(|c| refine(c, None)).collect(),
        };
        window_seconds += t1.elapsed().as_secs_f64();
        let mut next = Vec::with_capacity(candidates.len());
        for (r, step) in results {
            if level == 0 {
                let best_so_far = trace.last().map_or(f64::INFINITY, |t: &(usize, f64)| t.1);
                if r.best.evaluation.psi < best_so_far {
                    found_at = used + r.found_at;
                    trace.push((found_at, r.best.evaluation.psi));
                }
            }
            used += r.evaluations;
            next.push(Candidate { best: r.best, step });
        }
        next.sort_by(|x, y| x.best.evaluation.psi.total_cmp(&y.best.evaluation.psi));
        if level > 0 {
            let keep = (next.len() / 2).max(options.finalists).min(next.len());
            next.truncate(keep);
        }
        candidates = next;
    }
    let win = candidates[0].best;
    let coarsest = SearchSpace {
        resolution: pyramid[levels].0.resolution(),
        ..request.space
    };
    let modes = options.modes();
    let mut alternatives: Vec<Scored> = Vec::new();
    for c in &candidates[1..] {
        let distinct = |p: &Scored| far_apart(&coarsest, &modes, &c.best.pose, &p.pose);
        if distinct(&win) && alternatives.iter().all(distinct) {
            alternatives.push(c.best);
        }
    }
    let margin = alternatives
        .iter()
        .map(|c| c.evaluation.psi - win.evaluation.psi)
        .fold(options.margin_cap, f64::min)
        .max(0.0);
    SearchResult {
        best: win,
        evaluations: used,
        found_at,
        trace,
        runner_up_margin: Some(margin),
        alternatives,
        times: SearchTimes {
            pyramid: pyramid_seconds,
            coarse_scan: coarse_seconds,
            windows: window_seconds,
        },
        unfinished: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What an observer saw: `(k, correlated)` per call, in order.
    #[derive(Default)]
    struct Timeline(Vec<(usize, bool)>);

    impl SearchObserver for Timeline {
        fn candidate(
            &mut self,
            k: usize,
            _: &crate::geometry::Pose2,
            _: &crate::metric::Evaluation,
            _: &Scored,
        ) {
            self.0.push((k, false));
        }
        fn correlated(&mut self, k: usize, _: &crate::geometry::Pose2, _: f64) {
            self.0.push((k, true));
        }
    }

    /// An observer changes nothing; it sees the final windows' correlated poses and then the
    /// evaluations, numbered on one increasing timeline within the search's evaluation count.
    #[test]
    fn an_observer_sees_the_final_windows_on_one_timeline() {
        let case = crate::search::cases::standard(0);
        let objective = crate::metric::PsiSettings::default()
            .objective(&case.m1, &case.m2)
            .unwrap();
        let problem = case.problem(&objective);
        let request = case.request(2000, 0);
        let quiet = run(&problem, &request, &Options::default(), None);
        let mut seen = Timeline::default();
        let watched = run(&problem, &request, &Options::default(), Some(&mut seen));
        assert_eq!(quiet.best, watched.best);
        assert_eq!(quiet.evaluations, watched.evaluations);
        let correlated = seen.0.iter().filter(|s| s.1).count();
        assert!(
            correlated > 100 && seen.0.len() > correlated,
            "{correlated} of {}",
            seen.0.len()
        );
        assert!(seen.0.windows(2).all(|w| w[0].0 < w[1].0));
        assert!(seen.0.last().unwrap().0 < watched.evaluations);
    }
}
