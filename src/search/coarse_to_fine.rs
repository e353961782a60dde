//! Coarse-to-fine search (beyond the paper): exhaustive on coarsened maps, then exhaustive in
//! small windows at every finer level, for several candidates at once.
//!
//! 1. Both maps are halved ([`branch_and_bound::halved`]: a coarse cell is occupied if any of
//!    its fine cells is) until each has at most [`Options::coarse_known_cells`] known cells.
//!    Each level has its own fast ψ: the objective's distance, with its caps (in cells)
//!    halved with the cells.
//! 2. At the coarsest level every pose of the branch-and-bound [`Lattice`] (1 coarse cell,
//!    the rotation step that moves the farthest known cell by at most one coarse cell) is
//!    evaluated, in parallel: this is brute force on maps small enough for it to be cheap
//!    (for the merge's overlap-aware capped ψ, a whole rotation at a time by
//!    [`correlate`](super::correlate)).
//! 3. The [`Options::candidates`] best poses that are pairwise *far* apart
//!    ([`Options::far_cells`] coarse cells or [`Options::far_degrees`]) are kept: coarse ψ
//!    can rank the true mode below a wrong one, but rarely below the tenth.
//! 4. Level by level, each candidate is refined by an exhaustive search of the lattice of a
//!    window around it (± [`branch_and_bound::COARSE_WINDOW_CELLS`] coarse cells, ±
//!    [`branch_and_bound::COARSE_WINDOW_STEPS`] coarse rotation steps): for an overlap-aware
//!    capped ψ every window pose is scored by [`correlate`](super::correlate) (50–100× cheaper
//!    than evaluating it) and the best evaluated with the objective (`RESCORED` of them at
//!    the finest level); for any other objective by exact branch-and-bound. After each level
//!    only the better half (at least [`Options::finalists`]) goes on. At the finest level the
//!    caller's objective is used and the winner is refined below the lattice.
//!
//! The result is the optimum within the final windows (up to correlation landing cells within
//! rounding of a cell edge), not over the whole space (that is [`branch_and_bound`]); the
//! runner-up margin is the finest ψ of the best finalist far from the winner minus the
//! winner's, capped at [`Options::margin_cap`] (reported at the cap when every finalist
//! converged to the winner). Deterministic: no random choice is made,
//! and parallel results are collected in lattice order.

use super::branch_and_bound::{self, BnbOptions, Lattice, halved, levels_for};
use super::correlate::{ClampedTables, Scan, TranslationBox, clamped_tables, correlate};
use super::{
    Evaluator, Numbered, Problem, Scored, SearchObserver, SearchRequest, SearchResult, SearchSpace,
};
use crate::grid::BeliefGrid;
use crate::metric::psi::CellTransform;
use crate::metric::{FastPsi, Objective};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Options of the coarse-to-fine search; `Default` gives the documented values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Options {
    /// Halve the maps until each has at most this many known cells (default 1500: 200 × 200
    /// maps are halved twice).
    pub coarse_known_cells: usize,
    /// The coarsest level scans every this-many-th rotation of its lattice (default 2: about
    /// 4.6° on 200 × 200 maps halved twice, the paper's lattice is 4°) …
    pub rotation_stride: usize,
    /// … and scores each pose from every this-many-th known cell (default 1: every cell. With
    /// 2, half the scan's time, the drift scenario's true mode fell out of the candidates and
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
        Options {
            coarse_known_cells: 1500,
            rotation_stride: 2,
            cell_stride: 1,
            candidates: 16,
            finalists: 3,
            far_cells: 3.0,
            far_degrees: 10.0,
            margin_cap: 2.0,
        }
    }
}

/// The strategy with its default options. Ignores `request.budget` (the work is set by the
/// map sizes and the options).
pub fn search(
    problem: &Problem,
    request: &SearchRequest,
    observer: Option<&mut dyn SearchObserver>,
) -> SearchResult {
    search_with(problem, request, &Options::default(), observer)
}

/// The fast ψ of level `level` (maps halved `level` times): the caller's ψ coarsened
/// ([`FastPsi::coarsened`]), or the paper's Euclidean ψ when the objective is not a fast ψ.
fn level_objective(
    objective: &dyn Objective,
    a: &BeliefGrid,
    b: &BeliefGrid,
    level: u8,
) -> FastPsi {
    match objective.as_fast_psi() {
        Some(f) => f.coarsened(a, b, level),
        None => FastPsi::new(a, b, crate::metric::DistanceKind::Euclidean),
    }
    .expect("the pair was checked by the caller")
}

/// ψ of `fast` at every translation of `lattice` at rotation `k`, as `(ψ, k, a, b)`.
///
/// The same function as [`FastPsi::psi_only`] at the lattice poses, computed translation by
/// translation from one walk of the cells: lattice translations are whole cells of map 1, so
/// an m2 cell's landing cell at translation `(a, b)` is its landing cell at `(0, 0)` shifted by
/// `(a, b)`, and an m1 cell's landing position in map 2 moves by `−Rᵀ(a, b)` cells. (Landing
/// cells may differ from [`FastPsi`]'s fixed-point walk where a position falls within
/// rounding of a cell edge; candidates are re-scored at the finer levels.)
///
/// With `clamped` ([`clamped_tables`] of `fast`), by [`correlate`], adding in f32: the scan
/// only ranks poses (twice the lanes per addition; its sums are rounded, relative error below
/// 10⁻⁵), and the candidates are re-scored exactly at the finer levels.
fn scan_rotation(
    fast: &FastPsi,
    clamped: Option<&ClampedTables<f32>>,
    lattice: &Lattice,
    k: usize,
    stride: usize,
) -> Vec<(f64, usize, usize, usize)> {
    if let Some(tables) = clamped {
        let bx = TranslationBox::all(lattice);
        let psi = correlate(&Scan {
            fast,
            tables,
            lattice,
            k,
            bx,
            stride,
        });
        return (0..lattice.nx)
            .flat_map(|a| (0..lattice.ny).map(move |b| (a, b)))
            .map(|(a, b)| (psi[b * bx.na() + a], k, a, b))
            .collect();
    }
    let (m1, m2) = (fast.map1(), fast.map2());
    let pose = lattice.pose(k, 0, 0);
    let weights = fast.class_weights();
    let count_outside = fast.unknown_cap().is_some();
    let t21 = CellTransform::new(m2, m1, &pose);
    let t12 = CellTransform::new(m1, m2, &pose.inverse());
    let cells = |runs: &[crate::metric::psi::Run], t: &CellTransform| -> Vec<[f64; 2]> {
        runs.iter()
            .flat_map(|r| (0..r.len).map(move |d| t.apply((r.i0 + d) as f64, r.j as f64)))
            .collect()
    };
    // Per class with weight > 0: m2's landing cells in m1 at (0, 0), m1's positions in m2.
    let mut terms: Vec<ClassLandings> = Vec::new();
    for (c, &w) in weights.iter().enumerate() {
        if w == 0.0 {
            continue;
        }
        let into1: Vec<[i64; 2]> = cells(&m2.classes[c].runs, &t21)
            .iter()
            .step_by(stride)
            .map(|u| [u[0].floor() as i64, u[1].floor() as i64])
            .collect();
        let into2: Vec<[f64; 2]> = cells(&m1.classes[c].runs, &t12)
            .into_iter()
            .step_by(stride)
            .collect();
        terms.push((c, into1, into2));
    }
    let (cs, sn) = (t12.cos, t12.sin);
    let (w1, h1, w2, h2) = (
        m1.width as i64,
        m1.height as i64,
        m2.width as i64,
        m2.height as i64,
    );
    let mut out = Vec::with_capacity(lattice.nx * lattice.ny);
    for a in 0..lattice.nx {
        for b in 0..lattice.ny {
            let mut psi = 0.0f64;
            // −Rᵀ(a, b) with R the rotation of the inverse pose's inverse, i.e. the pose's.
            let (dx, dy) = (
                -(cs * a as f64 - sn * b as f64),
                -(sn * a as f64 + cs * b as f64),
            );
            for (c, into1, into2) in &terms {
                let (d1, d2) = (&m1.classes[*c].distance, &m2.classes[*c].distance);
                let (v1, v2) = (d1.values(), d2.values());
                let (mut sum, mut n) = (0.0f64, 0usize);
                for &[x, y] in into1 {
                    let (x, y) = (x + a as i64, y + b as i64);
                    if x >= 0 && y >= 0 && x < w1 && y < h1 {
                        sum += v1[(y * w1 + x) as usize] as f64;
                        n += 1;
                    } else if count_outside {
                        sum += d1.get_extended(x, y) as f64;
                        n += 1;
                    }
                }
                psi += weights[*c] * fast.class_term(sum, n, m1.classes[*c].count);
                let mut sum = 0.0f64;
                for q in into2 {
                    let (x, y) = ((q[0] + dx).floor() as i64, (q[1] + dy).floor() as i64);
                    sum += if x >= 0 && y >= 0 && x < w2 && y < h2 {
                        v2[(y * w2 + x) as usize]
                    } else {
                        d2.get_extended(x, y)
                    } as f64;
                }
                psi += weights[*c] * fast.class_term(sum, into2.len(), m2.classes[*c].count);
            }
            out.push((psi, k, a, b));
        }
    }
    out
}

/// One weighted class of a rotation's scan: the class, map 2's cells' landing cells in map 1
/// and map 1's cells' positions in map 2 (cells), both at translation (0, 0).
type ClassLandings = (usize, Vec<[i64; 2]>, Vec<[f64; 2]>);

/// Scanned poses ordered at a time while looking for candidates (the rest stay unordered).
const SORTED_AT_ONCE: usize = 4096;

/// Moves the `n` (or all, if fewer) poses of lowest ψ to the front of `scored`, in order of ψ
/// then lattice order (what a stable sort of the scan by ψ gives); returns how many.
fn sort_prefix(scored: &mut [(f64, usize, usize, usize)], n: usize) -> usize {
    let order = |x: &(f64, usize, usize, usize), y: &(f64, usize, usize, usize)| {
        x.0.total_cmp(&y.0)
            .then((x.1, x.2, x.3).cmp(&(y.1, y.2, y.3)))
    };
    let n = n.min(scored.len());
    if n > 0 && n < scored.len() {
        scored.select_nth_unstable_by(n - 1, order);
    }
    scored[..n].sort_unstable_by(order);
    n
}

/// A candidate on its way down the levels: its pose, the rotation step it was found at,
/// and its ψ at that level.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Candidate {
    /// The pose and its evaluation (with the level's objective).
    pub best: Scored,
    /// The rotation step of the level it was found at, radians.
    pub step: f64,
}

/// Poses of a window re-scored with the objective at the finest level, best scan ψ first.
const RESCORED: usize = 4;

/// A window searched by [`correlate`]: ψ at every pose of its [`Lattice`]; the best pose
/// (at the finest level, the [`RESCORED`] best, then the winner refined below the lattice)
/// evaluated with `problem.objective`, which `fast` (tables `tables`) is. Returns the result
/// (evaluations: the scanned poses and the objective's) and the lattice's rotation step.
fn scan_window(
    problem: &Problem,
    fast: &FastPsi,
    tables: &ClampedTables<f64>,
    space: &SearchSpace,
    finest: bool,
    observer: Option<&mut dyn SearchObserver>,
) -> (SearchResult, f64) {
    let lattice = Lattice::new(space, problem.m1, problem.m2);
    let bx = TranslationBox::all(&lattice);
    let mut scored: Vec<(f64, usize, usize, usize)> = Vec::with_capacity(lattice.len() as usize);
    for k in 0..lattice.ntheta {
        let psi = correlate(&Scan {
            fast,
            tables,
            lattice: &lattice,
            k,
            bx,
            stride: 1,
        });
        for b in 0..lattice.ny {
            for a in 0..lattice.nx {
                scored.push((psi[b * bx.na() + a], k, a, b));
            }
        }
    }
    let scanned = scored.len();
    // An observer sees the scanned poses in lattice order, then the evaluations after them.
    let mut numbered = observer.map(|inner| {
        for (n, &(psi, k, a, b)) in scored.iter().enumerate() {
            inner.scanned(n, &lattice.pose(k, a, b), psi);
        }
        Numbered {
            inner,
            offset: scanned,
        }
    });
    let keep = if finest { RESCORED } else { 1 };
    scored.sort_by(|x, y| x.0.total_cmp(&y.0));
    let observer = numbered.as_mut().map(|n| n as &mut dyn SearchObserver);
    let mut evaluator = Evaluator::new(problem.objective, usize::MAX, observer);
    for &(_, k, a, b) in scored.iter().take(keep) {
        evaluator.evaluate(lattice.pose(k, a, b));
    }
    if finest {
        let win = *evaluator.best().expect("a window has a pose");
        branch_and_bound::refine(&mut evaluator, &lattice, &win);
    }
    let mut r = evaluator.finish(None).expect("a window has a pose");
    r.evaluations += scanned;
    r.found_at += scanned;
    for t in &mut r.trace {
        t.0 += scanned;
    }
    (r, lattice.dtheta)
}

/// Steps 1–3: the maps halved down to the coarsest level (`pyramid[0]` the maps themselves),
/// every coarse lattice pose scored, and the best distinct modes; `None` when the maps are
/// small enough to search at full resolution (no halving).
pub(crate) struct Coarse {
    /// The maps at every level, finest first.
    pub pyramid: Vec<(BeliefGrid, BeliefGrid)>,
    /// The best distinct coarse poses, best first, with the coarse rotation step.
    pub candidates: Vec<Candidate>,
    /// Coarse poses scored (ψ of the coarsest maps).
    pub scored: usize,
}

/// Whether two poses are "far apart" at the coarsest level (`space` its resolution).
fn far_apart(space: &SearchSpace, options: &Options, p: &super::Pose2, q: &super::Pose2) -> bool {
    let (cp, cq) = (space.candidate(p), space.candidate(q));
    (cp[0] - cq[0]).hypot(cp[1] - cq[1]) > options.far_cells * space.resolution
        || p.rotation_distance(q) > options.far_degrees.to_radians()
}

/// Steps 1–3 of the search (see [`Coarse`]).
pub(crate) fn coarse_modes(
    problem: &Problem,
    request: &SearchRequest,
    options: &Options,
) -> Option<Coarse> {
    let levels = levels_for(problem.m1, problem.m2, options.coarse_known_cells);
    if levels == 0 {
        return None;
    }
    let mut pyramid = vec![(problem.m1.clone(), problem.m2.clone())];
    for _ in 0..levels {
        let (a, b) = pyramid.last().expect("non-empty");
        let next = (halved(a), halved(b));
        pyramid.push(next);
    }
    // Step 2: every coarse lattice pose.
    let (a, b) = &pyramid[levels as usize];
    let coarse = level_objective(problem.objective, a, b, levels);
    let space = SearchSpace {
        resolution: a.resolution(),
        ..request.space
    };
    let lattice = Lattice::new(&space, a, b);
    let clamped = clamped_tables::<f32>(&coarse);
    let rotations: Vec<usize> = (0..lattice.ntheta)
        .step_by(options.rotation_stride.max(1))
        .collect();
    let mut scored: Vec<(f64, usize, usize, usize)> = rotations
        .into_par_iter()
        .flat_map_iter(|k| {
            let stride = options.cell_stride.max(1);
            scan_rotation(&coarse, clamped.as_ref(), &lattice, k, stride)
        })
        .collect();
    let used = scored.len();
    // Step 3: the best distinct modes.
    let far = |p: &super::Pose2, q: &super::Pose2| far_apart(&space, options, p, q);
    let mut candidates: Vec<Candidate> = Vec::new();
    let mut sorted = 0;
    for next in 0..scored.len() {
        if next == sorted {
            sorted += sort_prefix(&mut scored[sorted..], SORTED_AT_ONCE);
        }
        let (_, k, i, j) = scored[next];
        let pose = lattice.pose(k, i, j);
        if candidates.iter().all(|c| far(&c.best.pose, &pose)) {
            candidates.push(Candidate {
                best: Scored {
                    pose,
                    evaluation: coarse.evaluate(&pose),
                },
                step: lattice.dtheta * options.rotation_stride.max(1) as f64,
            });
            if candidates.len() >= options.candidates.max(1) {
                break;
            }
        }
    }
    Some(Coarse {
        pyramid,
        candidates,
        scored: used,
    })
}

/// The strategy with explicit options.
///
/// # Panics
/// If the maps cannot be compared (callers check the pair first, as every objective does).
pub fn search_with(
    problem: &Problem,
    request: &SearchRequest,
    options: &Options,
    mut observer: Option<&mut dyn SearchObserver>,
) -> SearchResult {
    let Some(Coarse {
        pyramid,
        candidates,
        scored: mut used,
    }) = coarse_modes(problem, request, options)
    else {
        return branch_and_bound::search(problem, request, observer);
    };
    let levels = pyramid.len() - 1;
    let mut candidates = candidates;
    // Step 4: down the levels.
    let window_options = BnbOptions {
        refine: false,
        runner_up: false,
        ..BnbOptions::default()
    };
    let mut trace = Vec::new();
    let mut found_at = used;
    for level in (0..levels).rev() {
        let (a, b) = &pyramid[level];
        let own;
        let objective: &dyn Objective = if level == 0 {
            problem.objective
        } else {
            own = level_objective(problem.objective, a, b, level as u8);
            &own
        };
        let sub = Problem {
            m1: a,
            m2: b,
            objective,
        };
        let o = BnbOptions {
            refine: level == 0,
            ..window_options
        };
        let fast = objective.as_fast_psi();
        let tables = fast.and_then(clamped_tables::<f64>);
        let refine = |c: &Candidate, obs: Option<&mut dyn SearchObserver>| {
            let space = branch_and_bound::window(
                request.space,
                a.resolution(),
                Some((c.best.pose, c.step)),
            );
            match (fast, &tables) {
                (Some(f), Some(t)) => scan_window(&sub, f, t, &space, level == 0, obs),
                _ => {
                    let (r, st) = branch_and_bound::search_with(
                        &sub,
                        &SearchRequest { space, ..*request },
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
    let mut alternatives: Vec<Scored> = Vec::new();
    for c in &candidates[1..] {
        let distinct = |p: &Scored| far_apart(&coarsest, options, &c.best.pose, &p.pose);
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
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metric::DistanceKind;

    /// The translation scan computes the fast ψ of the lattice poses (up to landing cells
    /// within rounding of a cell edge, and sum order).
    #[test]
    fn scan_rotation_matches_the_fast_psi() {
        let (m1, m2) = crate::search::testing::views_of_rooms();
        for (weights, unknown) in [([1.0, 1.0], None), ([0.0, 1.0], Some(2.0))] {
            let fast = FastPsi::build(&m1, &m2, DistanceKind::Euclidean, 4.0, unknown)
                .unwrap()
                .with_class_weights(weights)
                .unwrap();
            let space = SearchSpace::for_maps(&m1, &m2);
            let lattice = Lattice::new(&space, &m1, &m2);
            let (mut close, mut total) = (0, 0);
            for k in (0..lattice.ntheta).step_by(7) {
                let clamped = clamped_tables::<f32>(&fast);
                assert_eq!(clamped.is_some(), unknown.is_some());
                for (psi, k, a, b) in scan_rotation(&fast, clamped.as_ref(), &lattice, k, 1) {
                    let exact = fast.psi_only(&lattice.pose(k, a, b));
                    total += 1;
                    if (psi - exact).abs() <= 1e-5 * exact.max(1.0) {
                        close += 1;
                    } else {
                        assert!(
                            (psi - exact).abs() < 0.05 * exact.max(1.0),
                            "{psi} vs {exact}"
                        );
                    }
                }
            }
            assert!(
                close as f64 >= 0.98 * total as f64,
                "{close} of {total} equal"
            );
        }
    }

    /// What an observer saw: `(k, scanned)` per call, in order.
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
        fn scanned(&mut self, k: usize, _: &crate::geometry::Pose2, _: f64) {
            self.0.push((k, true));
        }
    }

    /// An observer changes nothing; it sees the final windows' scanned poses and then the
    /// evaluations, numbered on one increasing timeline within the search's evaluation count.
    #[test]
    fn an_observer_sees_the_final_windows_on_one_timeline() {
        let case = crate::search::cases::standard(0);
        let objective = crate::merge::MergeOptions::default()
            .objective(&case.m1, &case.m2)
            .unwrap();
        let problem = case.problem(&objective);
        let request = case.request(2000, 0);
        let quiet = search(&problem, &request, None);
        let mut seen = Timeline::default();
        let watched = search(&problem, &request, Some(&mut seen));
        assert_eq!(quiet.best, watched.best);
        assert_eq!(quiet.evaluations, watched.evaluations);
        let scans = seen.0.iter().filter(|s| s.1).count();
        assert!(
            scans > 100 && seen.0.len() > scans,
            "{scans} of {}",
            seen.0.len()
        );
        assert!(seen.0.windows(2).all(|w| w[0].0 < w[1].0));
        assert!(seen.0.last().unwrap().0 < watched.evaluations);
    }
}
