//! Branch-and-bound: the exact optimum of the fast ψ over a pose lattice, refined below it
//! (beyond the paper; the model is Cartographer's `fast_correlative_scan_matcher_2d`).
//!
//! **Two ways to bound.** For the merge's ψ (an overlap-aware [`FastPsi`](crate::metric::FastPsi) with capped
//! distances) the search bounds boxes of one rotation eight at a time from min-pooled tables
//! and runs in three phases (dense top level, a beam for the incumbent, descent at a fixed
//! threshold): `pooled_search` (on the built-in 200 × 200 pair 0.5 s, against 42 s node by
//! node). Otherwise, or with [`Options::pooled_bounds`] false or a budget to honour, it bounds
//! node by node (`node_search`) as described below; both return the lattice optimum and the
//! same runner-up margin. With [`Options::coarse_levels`] it runs on a map pyramid
//! (`coarse_levels`).
//!
//! **The lattice** ([`Lattice`]): translations one cell
//! apart anchored on map 1's cell centres, and a rotation step that moves no known cell of
//! map 2 by more than one cell (Cartographer's choice).
//!
//! **The bound.** A node is a `2^L × 2^L` box of lattice translations (level `L`; level 0
//! is one pose) and, from level `rotation_shift` up, an interval of `2^(L − rotation_shift)`
//! lattice rotations. ψ is a sum of four terms (section 3), each bounded below over the whole
//! node; the sum of the bounds bounds ψ (see [`BoundContext`] for the proofs). Per-cell lower
//! bounds are minima of a distance map over a window of cells, answered in O(1) by a *min
//! pyramid* (level k: the minimum over a `2^k × 2^k` window; an arbitrary rectangle is
//! covered by four, possibly overlapping, windows). Cells are grouped into `2^B × 2^B`
//! blocks whose members share one bound (the window covering all their landing cells), `B`
//! growing with `L`, so that coarse nodes cost few operations.
//!
//! **The search.** Best-first: the open nodes of lowest bound are expanded a few at a time
//! (`EXPAND`), their children bounded in parallel (rayon) and kept only when their bound
//! is below the best ψ found (the incumbent); the poses of level-1 nodes are evaluated.
//! The search ends when no open node's bound is below the incumbent. The control is
//! sequential and ties are broken by creation order, so the result and every count are the
//! same on any number of threads. Poses are evaluated with `problem.objective`, through the
//! shared [`Evaluator`](crate::search::Evaluator): the lattice optimum is exactly the minimum of `problem.objective`
//! over the lattice **provided the bounds are lower bounds of it**, which holds for
//! [`crate::metric::FastPsi`] with the distance of [`Options::distance`] (Euclidean by
//! default) and also for a Manhattan `FastPsi` with Euclidean bounds (Manhattan distances
//! dominate Euclidean ones). For any other objective (e.g. the reference ψ) the search is a
//! heuristic. Ties between lattice poses of equal ψ go to the one evaluated first.
//!
//! **Below the lattice.** The lattice winner is refined by a compass (pattern) search
//! (`refine`) in
//! `(cx, cy, θ)`: ± half a cell and ± half a rotation step, halving the steps when nothing
//! improves, down to 1/16 of a cell.
//!
//! **The runner-up margin.** A second bounded search over the lattice, skipping every pose
//! *near* the winner (candidate centre within [`Options::far_cells`] cells **and** rotation
//! within [`Options::far_degrees`]), finds the best *far* pose; the margin is its lattice ψ
//! minus the winner's lattice ψ. The second search prunes at `winner + margin_cap`, so a
//! margin above [`Options::margin_cap`] is reported as `margin_cap` (it is at least that).
//!
//! **Budget.** An exact search cut short is not exact, so [`run`] ignores `request.budget`
//! unless [`Options::honour_budget`] is set: then all ψ evaluations are capped at the budget
//! (and [`Stats::exact`] says whether the cap was hit).

use crate::search::lattice::Lattice;
use crate::search::{Problem, SearchObserver, SearchRequest, SearchResult};

mod blocks;
mod bounds;
mod coarse_levels;
mod min_pyramid;
mod near;
mod node_search;
mod options;
mod pooled;
mod pooled_search;
mod stats;

pub use bounds::BoundContext;
pub use options::Options;
pub use stats::Stats;

/// Slack, in cells, added around every landing position: covers the rounding of the fast
/// evaluator's fixed-point raster walk (at most `run length · 2⁻³²` cells) and of the pose
/// arithmetic, so that the landing cell the evaluator computes is always inside the window
/// (the pooled bounds' too, [`pooled`]).
const EPS: f64 = 1e-3;

/// Runs branch-and-bound with `options` (see the module docs; ignores `request.budget` unless
/// [`Options::honour_budget`]).
///
/// # Panics
/// If the maps cannot be compared (different resolutions, or a map with no known cell):
/// callers check the pair first (`crate::metric::check_pair`), as every objective does.
///
/// # Example
///
/// The merge's ψ (truncated, overlap-aware: [`PsiSettings`](crate::metric::PsiSettings)'s
/// default) over the whole search space of a pair: map 2 is a partial view of map 1 moved by
/// 37° and a few cells.
///
/// ```
/// use mapmerge::metric::PsiSettings;
/// use mapmerge::search::{Problem, SearchRequest, SearchSpace, branch_and_bound};
/// # let case = mapmerge::search::cases::standard(0); // an 80 × 80-cell pair, 37° apart
/// # let (m1, m2, truth) = (&case.m1, &case.m2, case.truth);
///
/// let objective = PsiSettings::default().objective(m1, m2)?;
/// let problem = Problem { m1, m2, objective: &objective };
/// let space = SearchSpace::for_maps(m1, m2);
/// let request = SearchRequest::new(space, 0, 0); // the budget is ignored
/// let options = branch_and_bound::Options::default();
/// let result = branch_and_bound::run(&problem, &request, &options, None);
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
    observer: Option<&mut dyn SearchObserver>,
) -> SearchResult {
    run_with_stats(problem, request, options, observer).0
}

/// [`run`], also returning what the search did.
///
/// # Panics
/// As [`run`].
pub fn run_with_stats(
    problem: &Problem,
    request: &SearchRequest,
    options: &Options,
    observer: Option<&mut dyn SearchObserver>,
) -> (SearchResult, Stats) {
    if options.coarse_levels > 0 {
        return coarse_levels::search(problem, request, options, observer);
    }
    let lattice = Lattice::new(&request.space, problem.m1, problem.m2);
    // The merge's ψ (overlap-aware, capped): bounds from pooled tables, eight boxes at once.
    if options.pooled_bounds
        && !options.honour_budget
        && let Some(pooled) = problem
            .objective
            .as_fast_psi()
            .and_then(|f| pooled_search::tables(f, &lattice))
    {
        return pooled_search::search(problem, request, &pooled, &lattice, options, observer);
    }
    node_search::search(problem, request, &lattice, options, observer)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metric::{DistanceKind, FastPsi, Objective};
    use crate::search::SearchSpace;
    use crate::search::testing::{PSI_VARIANTS, rotated_views};
    use rayon::prelude::*;

    /// The lattice minimum by a serial sweep over every pose, for comparison.
    fn brute_force(lat: &Lattice, o: &dyn Objective) -> (f64, (usize, usize, usize)) {
        let mut best = (f64::INFINITY, (0, 0, 0));
        for k in 0..lat.ntheta {
            let rows: Vec<(f64, (usize, usize, usize))> = (0..lat.nx)
                .into_par_iter()
                .map(|a| {
                    let mut b_best = (f64::INFINITY, (0, 0, 0));
                    for b in 0..lat.ny {
                        let psi = o.evaluate(&lat.pose(k, a, b)).psi;
                        if psi < b_best.0 {
                            b_best = (psi, (k, a, b));
                        }
                    }
                    b_best
                })
                .collect();
            for r in rows {
                if r.0 < best.0 {
                    best = r;
                }
            }
        }
        best
    }

    #[test]
    fn equals_brute_force_on_small_maps() {
        for (seed, shift, theta, theta_range) in [
            (21, [0.2, 0.1], 0.0, None),
            (22, [-0.3, 0.5], 2.5, Some(0.5)),
            (23, [0.4, -0.2], -1.2, Some(0.5)),
        ] {
            let (m1, m2, truth) = rotated_views(30, seed, shift, theta);
            for (cap, unknown) in PSI_VARIANTS {
                let fast = FastPsi::build(&m1, &m2, DistanceKind::Euclidean, cap, unknown).unwrap();
                let mut space = SearchSpace::for_maps(&m1, &m2);
                if let Some(r) = theta_range {
                    space.theta = [truth.theta - r, truth.theta + r];
                }
                let problem = Problem {
                    m1: &m1,
                    m2: &m2,
                    objective: &fast,
                };
                let request = SearchRequest {
                    space,
                    budget: 2000,
                    seed: 0,
                    deadline: None,
                };
                let options = Options {
                    refine: false,
                    runner_up: false,
                    ..Options::default()
                };
                let (r, stats) = run_with_stats(&problem, &request, &options, None);
                let lat = Lattice::new(&space, &m1, &m2);
                let (psi, (k, a, b)) = brute_force(&lat, &fast);
                assert_eq!(r.best.evaluation.psi, psi, "seed {seed}");
                eprintln!(
                    "psi found {} psi truth {} {:?}",
                    psi,
                    fast.evaluate(&truth).psi,
                    truth
                );
                let bf = lat.pose(k, a, b);
                eprintln!(
                    "seed {seed}: lattice {} poses, {} leaves, {} bounds; bb {:?} bf {:?}",
                    stats.lattice_size,
                    stats.leaf_evaluations,
                    stats.bound_evaluations,
                    r.best.pose,
                    bf
                );
                assert!(stats.leaf_evaluations as u64 * 10 < stats.lattice_size);
            }
        }
    }

    /// The pooled search (overlap-aware ψ) finds the lattice optimum and the runner-up margin
    /// the node-by-node search finds, for both class weightings, and gives the same result and
    /// counts on one thread as on several.
    #[test]
    fn pooled_and_node_searches_agree() {
        for (seed, shift, theta) in [(31, [0.2, -0.1], 0.7), (32, [-0.4, 0.3], -2.2)] {
            let (m1, m2, truth) = rotated_views(30, seed, shift, theta);
            let case = crate::search::cases::PairCase { m1, m2, truth };
            for weights in [[1.0, 1.0], [0.0, 1.0]] {
                let fast =
                    FastPsi::build(&case.m1, &case.m2, DistanceKind::Euclidean, 6.0, Some(3.0))
                        .unwrap()
                        .with_class_weights(weights)
                        .unwrap();
                let (problem, request) = (case.problem(&fast), case.request(2000, 0));
                let pooled = Options::default();
                let node = Options {
                    pooled_bounds: false,
                    ..pooled
                };
                let (a, sa) = run_with_stats(&problem, &request, &pooled, None);
                let (b, sb) = run_with_stats(&problem, &request, &node, None);
                let (wa, wb) = (sa.lattice_best.unwrap(), sb.lattice_best.unwrap());
                assert_eq!(
                    wa.evaluation.psi, wb.evaluation.psi,
                    "seed {seed} {weights:?}"
                );
                let (ma, mb) = (a.runner_up_margin.unwrap(), b.runner_up_margin.unwrap());
                assert!((ma - mb).abs() < 1e-12, "margins {ma} vs {mb}");
                // Far fewer evaluations than the lattice has poses.
                assert!((sa.leaf_evaluations as u64) * 100 < sa.lattice_size);
                // The boxes of side 64 and more prune, and so do the levels below them (on
                // these small maps a box of side 128 holds a rotation's whole lattice, and
                // its bound alone may prune nothing).
                let n = sa.per_level.len();
                let top: u64 = sa.per_level[n - 2..].iter().map(|l| l[2]).sum();
                let below: u64 = sa.per_level[..n - 2].iter().map(|l| l[2]).sum();
                assert!(top > 0 && below > 0, "{:?}", sa.per_level);
                let one = rayon::ThreadPoolBuilder::new()
                    .num_threads(1)
                    .build()
                    .unwrap();
                let (c, sc) = one.install(|| run_with_stats(&problem, &request, &pooled, None));
                assert_eq!(
                    (c.best, c.evaluations, c.trace),
                    (a.best, a.evaluations, a.trace)
                );
                assert_eq!(sc.per_level, sa.per_level);
            }
        }
    }

    /// Stopped at a deadline at any moment (before the search, and at fractions of its
    /// whole time), the pooled and the node search report an unfinished result whose gap
    /// is a true bound: the lattice optimum is at least the stopped search's lattice winner's
    /// ψ minus its gap, and at most that ψ. Without a deadline the result is finished.
    #[test]
    fn a_search_stopped_at_its_deadline_bounds_the_optimum() {
        use std::time::{Duration, Instant};
        let (m1, m2, _) = rotated_views(40, 24, [0.3, -0.2], 1.3);
        for (cap, unknown) in [(6.0, Some(3.0)), (4.0, None)] {
            let fast = FastPsi::build(&m1, &m2, DistanceKind::Euclidean, cap, unknown).unwrap();
            let problem = Problem {
                m1: &m1,
                m2: &m2,
                objective: &fast,
            };
            let request = SearchRequest::new(SearchSpace::for_maps(&m1, &m2), 0, 0);
            let options = Options::default();
            let t0 = Instant::now();
            let (whole, stats) = run_with_stats(&problem, &request, &options, None);
            let took = t0.elapsed();
            assert!(whole.unfinished.is_none() && stats.exact);
            let optimum = stats.lattice_best.unwrap().evaluation.psi;
            let mut stopped = 0;
            for fraction in [0.0, 0.05, 0.2, 0.5] {
                let deadline =
                    Instant::now() + Duration::from_secs_f64(took.as_secs_f64() * fraction);
                let limited = SearchRequest {
                    deadline: Some(deadline),
                    ..request
                };
                let (r, st) = run_with_stats(&problem, &limited, &options, None);
                let Some(u) = r.unfinished else {
                    continue;
                };
                stopped += 1;
                assert!(!st.exact);
                let gap = u.gap.expect("branch-and-bound bounds its gap");
                // Stopped before any lattice pose, the search evaluates one pose to answer.
                let best = st.lattice_best.map_or(r.best.evaluation.psi, |b| {
                    assert!(b.evaluation.psi >= optimum - 1e-9, "{b:?} vs {optimum}");
                    b.evaluation.psi
                });
                assert!(gap >= 0.0, "{gap}");
                assert!(
                    best - gap <= optimum + 1e-9,
                    "cap {cap}: {best} − {gap} > {optimum}"
                );
            }
            assert!(stopped > 0, "cap {cap}: no search was stopped");
        }
    }
}
