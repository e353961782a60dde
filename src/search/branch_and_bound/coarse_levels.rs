//! Branch-and-bound on a map pyramid ([`Options::coarse_levels`] `> 0`): exact on the
//! coarsest pair, then exact in a window around the previous winner at each finer level.

use super::{Options, Stats, run_with_stats};
use crate::geometry::Pose2;
use crate::search::pyramid::{halvings, level_objective, window};
use crate::search::{Problem, SearchObserver, SearchRequest, SearchResult};

/// The search of [`Options::coarse_levels`] `> 0` (see there).
pub(super) fn search(
    problem: &Problem,
    request: &SearchRequest,
    options: &Options,
    observer: Option<&mut dyn SearchObserver>,
) -> (SearchResult, Stats) {
    let pyramid = halvings(problem.m1, problem.m2, options.coarse_levels);
    let mut used = 0usize;
    let mut bounds = (0u64, 0u64);
    let mut winner: Option<(Pose2, f64)> = None;
    let mut margin = None;
    let mut coarse_stats = None;
    // Coarsest to the second finest: their own fast ψ; the finest uses the caller's objective.
    for level in (1..pyramid.len()).rev() {
        let (a, b) = &pyramid[level];
        // The caller's ψ, its caps (in cells) scaled to the coarser cells.
        let fast = level_objective(problem.objective, a, b, level as u8, options.distance);
        let sub = Problem {
            m1: a,
            m2: b,
            objective: &fast,
        };
        let space = window(request.space, a.resolution(), winner);
        let o = Options {
            coarse_levels: 0,
            refine: false,
            runner_up: options.runner_up && winner.is_none(),
            ..*options
        };
        let (r, st) = run_with_stats(&sub, &SearchRequest { space, ..*request }, &o, None);
        used += r.evaluations;
        bounds.0 += st.bound_evaluations;
        bounds.1 += st.bound_terms;
        if winner.is_none() {
            margin = r.runner_up_margin;
            coarse_stats = Some(st.clone());
        }
        winner = Some((r.best.pose, st.rotation_step));
    }
    let space = window(request.space, problem.m1.resolution(), winner);
    let o = Options {
        coarse_levels: 0,
        runner_up: false,
        ..*options
    };
    let (r, mut st) = run_with_stats(problem, &SearchRequest { space, ..*request }, &o, observer);
    let mut r = r.after(used);
    r.runner_up_margin = margin;
    st.bound_evaluations += bounds.0;
    st.bound_terms += bounds.1;
    if let Some(c) = coarse_stats {
        st.runner_up = c.runner_up;
        st.runner_up_evaluations = c.runner_up_evaluations;
    }
    (r, st)
}
