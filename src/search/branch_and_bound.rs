//! Branch-and-bound: the exact optimum of the fast ψ over a pose lattice, refined below it
//! (beyond the paper; the model is Cartographer's `fast_correlative_scan_matcher_2d`).
//!
//! **Two ways to bound.** For the merge's ψ (an overlap-aware [`FastPsi`] with capped
//! distances) the search bounds boxes of one rotation eight at a time from min-pooled tables
//! and runs in three phases (dense top level, a beam for the incumbent, descent at a fixed
//! threshold): `scanned` (on the built-in 200 × 200 pair 0.5 s, against 42 s node by node).
//! Otherwise, or with [`BnbOptions::scanned`] false or a budget to honour, it bounds node by
//! node as described below; both return the lattice optimum and the same runner-up margin.
//!
//! **The lattice** ([`Lattice`]). Candidates `(cx, cy, θ)` of the [`SearchSpace`]: `cx`, `cy`
//! step by one cell, anchored so that at θ = 0 the centres of map 2's cells land exactly on
//! centres of map 1's cells (maps stored in one common frame are matched without resampling);
//! θ steps by `δθ = acos(1 − 1/(2r²))` (rounded down so that it divides the range), `r` the
//! distance in cells from the pivot to the farthest known cell of map 2, so that no known
//! cell moves more than one cell between neighbouring rotations (Cartographer's choice).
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
//! shared [`Evaluator`]: the lattice optimum is exactly the minimum of `problem.objective`
//! over the lattice **provided the bounds are lower bounds of it**, which holds for
//! [`crate::metric::FastPsi`] with the distance of [`BnbOptions::distance`] (Euclidean by
//! default) and also for a Manhattan `FastPsi` with Euclidean bounds (Manhattan distances
//! dominate Euclidean ones). For any other objective (e.g. the reference ψ) the search is a
//! heuristic. Ties between lattice poses of equal ψ go to the one evaluated first.
//!
//! **Below the lattice.** The lattice winner is refined by a compass (pattern) search in
//! `(cx, cy, θ)`: ± half a cell and ± half a rotation step, halving the steps when nothing
//! improves, down to 1/16 of a cell.
//!
//! **The runner-up margin.** A second bounded search over the lattice, skipping every pose
//! *near* the winner (candidate centre within [`BnbOptions::far_cells`] cells **and** rotation
//! within [`BnbOptions::far_degrees`]), finds the best *far* pose; the margin is its lattice ψ
//! minus the winner's lattice ψ. The second search prunes at `winner + margin_cap`, so a
//! margin above [`BnbOptions::margin_cap`] is reported as `margin_cap` (it is at least that).
//!
//! **Budget.** An exact search cut short is not exact, so [`search`] ignores
//! `request.budget`; [`search_with`] with [`BnbOptions::honour_budget`] caps all ψ
//! evaluations at the budget (then [`BnbStats::exact`] says whether the cap was hit).

use super::{Evaluator, Problem, Scored, SearchObserver, SearchRequest, SearchResult, SearchSpace};
use crate::geometry::{Pose2, wrap_angle};
use crate::grid::BeliefGrid;
use crate::metric::psi::CellTransform;
use crate::metric::{DistanceKind, DistanceMap, Evaluation, FastPsi, PreparedMap, floor_to_i64};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::sync::Arc;

mod scanned;

/// Options of the branch-and-bound search; `Default` gives the documented values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BnbOptions {
    /// Distance of the distance maps the bounds are built from (default Euclidean, the
    /// distance of the default fast ψ). The bounds are valid for a fast ψ of this distance
    /// and, for Euclidean, also for Manhattan.
    pub distance: DistanceKind,
    /// Refine the lattice winner below the lattice (default true).
    pub refine: bool,
    /// Compute the runner-up margin (default true).
    pub runner_up: bool,
    /// "Far from the winner": candidate centres more than this many cells apart … (default 10).
    pub far_cells: f64,
    /// … or rotations more than this many degrees apart (default 10).
    pub far_degrees: f64,
    /// The runner-up search prunes at winner ψ + this (cells of ψ, default 0.5); larger
    /// margins are reported as this value. Acceptance only needs to know whether the
    /// margin is above its threshold (0.2 by default); every cell of ψ the cap grows costs
    /// many bounds (on the built-in pair the runner-up search takes 28 s at 0.5, 71 s at 1.0).
    pub margin_cap: f64,
    /// Cap every ψ evaluation at `request.budget` (default false: an exact search is not cut
    /// short; see the module docs).
    pub honour_budget: bool,
    /// Coarse-to-fine (default 0: exact at full resolution). With `n > 0` the maps are
    /// halved `n` times ([`halved`]), the search is exact on the coarsest pair, and each finer
    /// level searches exactly a window around the previous winner (±[`COARSE_WINDOW_CELLS`]
    /// cells of the coarser level, ±[`COARSE_WINDOW_STEPS`] of its rotation steps): the
    /// result is the lattice optimum inside the final window, the runner-up margin that of
    /// the coarsest level. About `32ⁿ` times faster; exact only if the coarse optimum lies in
    /// the basin of the fine one.
    pub coarse_levels: u8,
    /// Occupied cells are grouped into blocks of `2^B` cells a side for bounds at level `L`
    /// with `B = L − block_shift[1]`, free cells with `B = L − block_shift[0]` (default
    /// `[1, 2]`: free space is large blobs whose distance terms vary slowly, walls are thin).
    pub block_shift: [u8; 2],
    /// Nodes at level `L` cover `2^g` lattice rotations, `g = L − rotation_shift` (at most
    /// `max_group`), so that coarse nodes bound several rotations at once (default 3: node by
    /// node, on the built-in pair the main search takes 12.5 s, against 16.8 s with 2 and
    /// 21.9 s with 3 and single-cell blocks up to level 3).
    pub rotation_shift: u8,
    /// The largest rotation group, as a power of two (default 5: 32 rotations per root).
    pub max_group: u8,
    /// Bound eight boxes at a time from min-pooled tables when the objective is an
    /// overlap-aware fast ψ with capped distances (the merge's ψ; default true: on the
    /// built-in pair 0.5 s against 42 s, same optimum). False forces the node-by-node bounds
    /// (`block_shift`, `rotation_shift` and `max_group` apply only to those).
    pub scanned: bool,
}

impl Default for BnbOptions {
    fn default() -> Self {
        BnbOptions {
            distance: DistanceKind::Euclidean,
            refine: true,
            runner_up: true,
            far_cells: 10.0,
            far_degrees: 10.0,
            margin_cap: 0.5,
            honour_budget: false,
            coarse_levels: 0,
            block_shift: [1, 2],
            rotation_shift: 3,
            max_group: 5,
            scanned: true,
        }
    }
}

/// What a branch-and-bound run did, besides its [`SearchResult`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BnbStats {
    /// Poses in the lattice (what brute force over it would evaluate).
    pub lattice_size: u64,
    /// Lattice translations along x and y, and rotations.
    pub lattice_dims: [usize; 3],
    /// The rotation step, radians.
    pub rotation_step: f64,
    /// ψ evaluations of lattice poses in the main search (the scanned search's one pass:
    /// main search and runner-up together).
    pub leaf_evaluations: usize,
    /// ψ evaluations of the runner-up search (0 for the scanned search).
    pub runner_up_evaluations: usize,
    /// ψ evaluations of the refinement below the lattice.
    pub refine_evaluations: usize,
    /// Poses of the coarsest halved maps scored by coarse-to-fine's first steps, whose
    /// distinct best poses seed the scanned search's incumbent (ψ of those maps, 1/16 of the
    /// cells or fewer: not counted as evaluations).
    #[serde(default)]
    pub coarse_scored: usize,
    /// Lower bounds computed (nodes), both searches.
    pub bound_evaluations: u64,
    /// Block terms summed by those bounds (a measure of their cost; one ψ evaluation sums
    /// about as many terms as the two maps have known cells).
    pub bound_terms: u64,
    /// Wall time spent computing bounds, seconds (the scanned search: its three phases, the
    /// evaluations of its descent included).
    pub bound_seconds: f64,
    /// Wall time spent evaluating lattice poses (both searches), seconds (the scanned search:
    /// the incumbent's evaluations' wall time plus the descent's summed over threads).
    pub leaf_seconds: f64,
    /// Per node level (index = level; level 0 = single poses, whose "bound" is the ψ
    /// evaluation itself): `[nodes bounded, block terms summed, nodes pruned]`.
    pub per_level: Vec<[u64; 3]>,
    /// The lattice winner and its ψ (before refinement).
    pub lattice_best: Option<Scored>,
    /// The best pose far from the winner, when one came within `margin_cap`.
    pub runner_up: Option<Scored>,
    /// False when [`BnbOptions::honour_budget`] stopped the search early.
    pub exact: bool,
}

impl BnbStats {
    /// Nothing done yet on `lattice`.
    fn empty(lattice: &Lattice) -> BnbStats {
        BnbStats {
            lattice_size: lattice.len(),
            lattice_dims: [lattice.nx, lattice.ny, lattice.ntheta],
            rotation_step: lattice.dtheta,
            leaf_evaluations: 0,
            runner_up_evaluations: 0,
            refine_evaluations: 0,
            coarse_scored: 0,
            bound_evaluations: 0,
            bound_terms: 0,
            per_level: Vec::new(),
            bound_seconds: 0.0,
            leaf_seconds: 0.0,
            lattice_best: None,
            runner_up: None,
            exact: true,
        }
    }
}

/// The pose lattice branch-and-bound (and a brute force wanting the same optimum) scans.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lattice {
    /// The space the lattice covers.
    pub space: SearchSpace,
    /// `cx` of translation index 0, metres.
    pub x0: f64,
    /// `cy` of translation index 0, metres.
    pub y0: f64,
    /// Translations along x.
    pub nx: usize,
    /// Translations along y.
    pub ny: usize,
    /// θ of rotation index 0, radians.
    pub theta0: f64,
    /// The rotation step, radians.
    pub dtheta: f64,
    /// Rotations.
    pub ntheta: usize,
}

impl Lattice {
    /// The lattice over `space` for the pair (`m2` moved into `m1`): see the module docs.
    pub fn new(space: &SearchSpace, m1: &BeliefGrid, m2: &BeliefGrid) -> Lattice {
        let res = space.resolution;
        // θ = 0 aligns cell centres when (o2 + c − pivot − o1)/res is an integer.
        let (o1, o2) = (m1.origin(), m2.origin());
        let anchor = [
            o1[0] - o2[0] + space.pivot[0],
            o1[1] - o2[1] + space.pivot[1],
        ];
        let start = |lo: f64, a: f64| a + res * ((lo - a) / res + 1e-9).floor();
        let count = |lo: f64, hi: f64| (((hi - lo) / res + 1e-9).floor().max(0.0)) as usize + 1;
        let x0 = start(space.x[0], anchor[0]);
        let y0 = start(space.y[0], anchor[1]);
        let r = farthest_known_cell(m2, space.pivot).max(1.0);
        let step_max = (1.0 - 1.0 / (2.0 * r * r)).clamp(-1.0, 1.0).acos();
        let span = space.theta[1] - space.theta[0];
        let (ntheta, dtheta) = if span >= 2.0 * PI - 1e-9 {
            let n = (2.0 * PI / step_max).ceil().max(1.0) as usize;
            (n, 2.0 * PI / n as f64)
        } else if span <= 0.0 {
            (1, step_max)
        } else {
            let n = (span / step_max).ceil() as usize;
            (n + 1, span / n as f64)
        };
        Lattice {
            space: *space,
            x0,
            y0,
            nx: count(x0, space.x[1]),
            ny: count(y0, space.y[1]),
            theta0: space.theta[0],
            dtheta,
            ntheta,
        }
    }

    /// Number of poses.
    pub fn len(&self) -> u64 {
        self.nx as u64 * self.ny as u64 * self.ntheta as u64
    }

    /// Whether the lattice has no pose (never: every dimension has at least one step).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `cx` of translation index `a`, metres.
    pub fn cx(&self, a: usize) -> f64 {
        self.x0 + a as f64 * self.space.resolution
    }

    /// `cy` of translation index `b`, metres.
    pub fn cy(&self, b: usize) -> f64 {
        self.y0 + b as f64 * self.space.resolution
    }

    /// θ of rotation index `k`, radians.
    pub fn theta(&self, k: usize) -> f64 {
        self.theta0 + k as f64 * self.dtheta
    }

    /// Whether the rotations cover the whole circle (index `ntheta` is index 0 again).
    pub fn wraps(&self) -> bool {
        self.space.theta[1] - self.space.theta[0] >= 2.0 * PI - 1e-9
    }

    /// The rotation index nearest θ: in `0..ntheta` when the lattice wraps, else possibly
    /// outside it.
    pub fn nearest_rotation(&self, theta: f64) -> i64 {
        let steps = if self.wraps() {
            wrap_angle(theta - self.theta0).rem_euclid(2.0 * PI) / self.dtheta
        } else {
            (theta - self.theta0) / self.dtheta
        };
        let k = steps.round() as i64;
        if self.wraps() {
            k.rem_euclid(self.ntheta as i64)
        } else {
            k
        }
    }

    /// The pose (θ wrapped to (−π, π]) of lattice point `(k, a, b)`.
    pub fn pose(&self, k: usize, a: usize, b: usize) -> Pose2 {
        self.space
            .pose(self.cx(a), self.cy(b), self.theta(k))
            .normalized()
    }
}

/// Distance in cells from `pivot` (metres, m2's frame) to the farthest known cell centre.
fn farthest_known_cell(m: &BeliefGrid, pivot: [f64; 2]) -> f64 {
    let mut best = 0.0f64;
    for j in 0..m.height() {
        for i in 0..m.width() {
            if m.get(i, j) != 0 {
                let c = m.cell_center(i, j);
                best = best.max((c[0] - pivot[0]).hypot(c[1] - pivot[1]));
            }
        }
    }
    best / m.resolution()
}

/// The strategy with its default options (the `search()` dispatch calls this). Ignores
/// `request.budget` (see the module docs).
pub fn search(
    problem: &Problem,
    request: &SearchRequest,
    observer: Option<&mut dyn SearchObserver>,
) -> SearchResult {
    search_with(problem, request, &BnbOptions::default(), observer).0
}

/// The strategy with explicit options, also returning what it did.
///
/// # Panics
/// If the maps cannot be compared (different resolutions, or a map with no known cell):
/// callers check the pair first (`crate::metric::check_pair`), as every objective does.
pub fn search_with(
    problem: &Problem,
    request: &SearchRequest,
    options: &BnbOptions,
    observer: Option<&mut dyn SearchObserver>,
) -> (SearchResult, BnbStats) {
    if options.coarse_levels > 0 {
        return coarse_to_fine(problem, request, options, observer);
    }
    let lattice = Lattice::new(&request.space, problem.m1, problem.m2);
    // The merge's ψ (overlap-aware, capped): bounds from pooled tables, eight boxes at once.
    if options.scanned
        && !options.honour_budget
        && let Some(scan) = problem
            .objective
            .as_fast_psi()
            .and_then(|f| scanned::tables(f, &lattice))
    {
        return scanned::search(problem, request, &scan, &lattice, options, observer);
    }
    // Bound exactly the objective when it is a fast ψ (its distance and truncation).
    let ctx = match problem.objective.as_fast_psi() {
        Some(f) => BoundContext::of(f, request.space.pivot),
        None => BoundContext::new(
            problem.m1,
            problem.m2,
            options.distance,
            request.space.pivot,
        )
        .expect("the pair was checked by the caller"),
    };
    let budget = if options.honour_budget {
        request.budget.max(1)
    } else {
        usize::MAX
    };
    let mut evaluator = Evaluator::new(problem.objective, budget, observer);
    let mut stats = BnbStats::empty(&lattice);
    let searcher = Searcher::new(&ctx, &lattice, problem, options);
    // Main search.
    let before = evaluator.used();
    let main = searcher.run(&mut evaluator, f64::INFINITY, None, &mut stats);
    stats.leaf_evaluations = evaluator.used() - before;
    stats.lattice_best = main;
    // Runner-up search.
    let mut margin = None;
    if let (true, Some(win)) = (options.runner_up, main) {
        let near = Near::new(&lattice, &win.pose, options);
        let before = evaluator.used();
        let cap = win.evaluation.psi + options.margin_cap;
        let r = searcher.run(&mut evaluator, cap, Some(&near), &mut stats);
        stats.runner_up_evaluations = evaluator.used() - before;
        stats.runner_up = r;
        margin = Some(r.map_or(options.margin_cap, |r| {
            (r.evaluation.psi - win.evaluation.psi).min(options.margin_cap)
        }));
    }
    // Refinement below the lattice.
    if let (true, Some(win)) = (options.refine, main) {
        let before = evaluator.used();
        refine(&mut evaluator, &lattice, &win);
        stats.refine_evaluations = evaluator.used() - before;
    }
    if evaluator.remaining() == 0 {
        stats.exact = false;
    }
    if evaluator.best().is_none() {
        // Only possible with a zero budget: evaluate one pose so there is a result.
        let c = lattice.space.candidate(&Pose2::IDENTITY);
        let p = lattice.space.pose(c[0], c[1], c[2]);
        evaluator.record(p, problem.objective.evaluate(&p));
        stats.exact = false;
    }
    let result = evaluator
        .finish(margin)
        .expect("at least one pose was evaluated");
    (result, stats)
}

/// Translation half-width of a finer level's window, in cells of the coarser level.
pub const COARSE_WINDOW_CELLS: f64 = 2.0;
/// Rotation half-width of a finer level's window, in rotation steps of the coarser level.
pub const COARSE_WINDOW_STEPS: f64 = 2.0;

/// `grid` at half the resolution: coarse cell (i, j) covers fine cells (2i..2i+2, 2j..2j+2)
/// and is occupied if any of them is, else free if any is, else unknown (walls survive);
/// same origin, so the metric frame is unchanged.
pub fn halved(grid: &BeliefGrid) -> BeliefGrid {
    grid.resampled(grid.resolution() * 2.0)
}

/// How many halvings bring both maps to at most `max_known` known cells each.
pub fn levels_for(m1: &BeliefGrid, m2: &BeliefGrid, max_known: usize) -> u8 {
    let known = m1.counts().known().max(m2.counts().known()) as f64;
    let mut n = 0u8;
    while known / 4f64.powi(n as i32) > max_known as f64 && n < 6 {
        n += 1;
    }
    n
}

/// The coarse-to-fine search of [`BnbOptions::coarse_levels`].
fn coarse_to_fine(
    problem: &Problem,
    request: &SearchRequest,
    options: &BnbOptions,
    observer: Option<&mut dyn SearchObserver>,
) -> (SearchResult, BnbStats) {
    let mut pyramid = vec![(problem.m1.clone(), problem.m2.clone())];
    for _ in 0..options.coarse_levels {
        let (a, b) = pyramid.last().expect("non-empty");
        let (a, b) = (halved(a), halved(b));
        pyramid.push((a, b));
    }
    let mut used = 0usize;
    let mut bounds = (0u64, 0u64);
    let mut winner: Option<(Pose2, f64)> = None;
    let mut margin = None;
    let mut coarse_stats = None;
    // Coarsest to the second finest: their own fast ψ; the finest uses the caller's objective.
    for level in (1..pyramid.len()).rev() {
        let (a, b) = &pyramid[level];
        // The caller's ψ, its caps (in cells) scaled to the coarser cells.
        let fast = match problem.objective.as_fast_psi() {
            Some(f) => f.coarsened(a, b, level as u8),
            None => FastPsi::new(a, b, options.distance),
        }
        .expect("the pair was checked");
        let sub = Problem {
            m1: a,
            m2: b,
            objective: &fast,
        };
        let space = window(request.space, a.resolution(), winner);
        let o = BnbOptions {
            coarse_levels: 0,
            refine: false,
            runner_up: options.runner_up && winner.is_none(),
            ..*options
        };
        let (r, st) = search_with(&sub, &SearchRequest { space, ..*request }, &o, None);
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
    let o = BnbOptions {
        coarse_levels: 0,
        runner_up: false,
        ..*options
    };
    let (mut r, mut st) = search_with(problem, &SearchRequest { space, ..*request }, &o, observer);
    r.evaluations += used;
    r.found_at += used;
    for t in &mut r.trace {
        t.0 += used;
    }
    r.runner_up_margin = margin;
    st.bound_evaluations += bounds.0;
    st.bound_terms += bounds.1;
    if let Some(c) = coarse_stats {
        st.runner_up = c.runner_up;
        st.runner_up_evaluations = c.runner_up_evaluations;
    }
    (r, st)
}

/// `space` at cell size `resolution`, narrowed to the window around the coarser level's
/// winner (and its rotation step) if there is one.
pub fn window(
    mut space: SearchSpace,
    resolution: f64,
    winner: Option<(Pose2, f64)>,
) -> SearchSpace {
    space.resolution = resolution;
    let Some((pose, coarse_step)) = winner else {
        return space;
    };
    let c = space.candidate(&pose);
    // The coarser level's cells are twice as large.
    let half = COARSE_WINDOW_CELLS * 2.0 * space.resolution;
    space.x = [c[0] - half, c[0] + half];
    space.y = [c[1] - half, c[1] + half];
    let a = COARSE_WINDOW_STEPS * coarse_step;
    space.theta = [c[2] - a, c[2] + a];
    space
}

/// The compass search below the lattice (see the module docs).
pub(crate) fn refine(evaluator: &mut Evaluator, lattice: &Lattice, win: &Scored) {
    let space = &lattice.space;
    let mut c = space.candidate(&win.pose);
    let mut best = win.evaluation.psi;
    let res = space.resolution;
    let mut step = [0.5 * res, 0.5 * res, 0.5 * lattice.dtheta];
    let min_step = res / 16.0;
    while step[0] >= min_step {
        let mut moved = false;
        for axis in 0..3 {
            for sign in [-1.0, 1.0] {
                let mut q = c;
                q[axis] += sign * step[axis];
                let Some(e) = evaluator.evaluate(space.pose(q[0], q[1], q[2])) else {
                    return;
                };
                if e.psi < best {
                    best = e.psi;
                    c = q;
                    moved = true;
                }
            }
        }
        if !moved {
            for s in &mut step {
                *s *= 0.5;
            }
        }
    }
}

/// The neighbourhood of the winner the runner-up search skips.
struct Near {
    c: [f64; 2],
    theta: f64,
    radius: f64,
    angle: f64,
}

impl Near {
    fn new(lattice: &Lattice, winner: &Pose2, o: &BnbOptions) -> Near {
        let c = lattice.space.candidate(winner);
        Near {
            c: [c[0], c[1]],
            theta: c[2],
            radius: o.far_cells * lattice.space.resolution,
            angle: o.far_degrees.to_radians(),
        }
    }

    /// Whether lattice pose `pose` is near: centre within the radius, rotation within the
    /// angle.
    fn pose_near(&self, lattice: &Lattice, pose: &Pose2) -> bool {
        let c = lattice.space.candidate(pose);
        self.rotation_near(c[2]) && (c[0] - self.c[0]).hypot(c[1] - self.c[1]) <= self.radius
    }

    fn rotation_near(&self, theta: f64) -> bool {
        wrap_angle(theta - self.theta).abs() <= self.angle
    }

    /// Whether every translation of the box is near (the rotation being near).
    fn box_near(&self, lattice: &Lattice, a0: usize, a1: usize, b0: usize, b1: usize) -> bool {
        let dx = (lattice.cx(a0) - self.c[0])
            .abs()
            .max((lattice.cx(a1) - self.c[0]).abs());
        let dy = (lattice.cy(b0) - self.c[1])
            .abs()
            .max((lattice.cy(b1) - self.c[1]).abs());
        dx.hypot(dy) <= self.radius
    }
}

/// Slack, in cells, added around every landing position: covers the rounding of the fast
/// evaluator's fixed-point raster walk (at most `run length · 2⁻³²` cells) and of the pose
/// arithmetic, so that the landing cell the evaluator computes is always inside the window
/// (the scanned bounds' too, [`crate::search::bound_scan`]).
pub(crate) const EPS: f64 = 1e-3;

/// A min pyramid (sparse table) over a distance map: `levels[k][y·w + x]` is the minimum over
/// the `2^k × 2^k` window with lower-left cell `(x, y)`, defined where it fits in the grid.
#[derive(Debug, Clone)]
pub(crate) struct Pyramid {
    w: usize,
    levels: Vec<Vec<f32>>,
}

impl Pyramid {
    pub(crate) fn new(d: &DistanceMap) -> Pyramid {
        let (w, h) = (d.width(), d.height());
        let mut levels = vec![d.values().to_vec()];
        let mut k = 0;
        while (2usize << k) <= w.min(h) {
            let half = 1usize << k;
            let prev = &levels[k];
            let mut next = vec![f32::INFINITY; w * h];
            for y in 0..=(h - 2 * half) {
                for x in 0..=(w - 2 * half) {
                    let r0 = y * w + x;
                    let r1 = (y + half) * w + x;
                    next[r0] = prev[r0]
                        .min(prev[r0 + half])
                        .min(prev[r1])
                        .min(prev[r1 + half]);
                }
            }
            levels.push(next);
            k += 1;
        }
        Pyramid { w, levels }
    }

    /// The minimum over the cells `[x0, x1] × [y0, y1]` (inclusive, inside the grid,
    /// non-empty): exact, from windows of the largest level that fits.
    #[inline(always)]
    fn rect_min(&self, x0: i64, x1: i64, y0: i64, y1: i64) -> f32 {
        let wx = (x1 - x0 + 1) as u64;
        let wy = (y1 - y0 + 1) as u64;
        let m = wx.min(wy);
        let k = ((63 - m.leading_zeros()) as usize).min(self.levels.len() - 1);
        let step = 1i64 << k;
        let lev = &self.levels[k];
        let w = self.w;
        let at = |x: i64, y: i64| lev[y as usize * w + x as usize];
        if wx as i64 <= 2 * step && wy as i64 <= 2 * step {
            let (xb, yb) = (x1 - step + 1, y1 - step + 1);
            return at(x0, y0).min(at(xb, y0)).min(at(x0, yb)).min(at(xb, yb));
        }
        let mut best = f32::INFINITY;
        let mut y = y0;
        loop {
            let yy = y.min(y1 - step + 1);
            let mut x = x0;
            loop {
                let xx = x.min(x1 - step + 1);
                best = best.min(at(xx, yy));
                if xx == x1 - step + 1 {
                    break;
                }
                x += step;
            }
            if yy == y1 - step + 1 {
                break;
            }
            y += step;
        }
        best
    }
}

/// The cells of one class grouped into `2^B × 2^B` blocks: per block the bounding box of its
/// cells (inclusive cell indices) and their number.
#[derive(Debug, Clone, Default)]
struct Blocks {
    /// `[i_min, i_max, j_min, j_max]` of each block's cells.
    boxes: Vec<[i32; 4]>,
    /// Number of the class's cells in each block.
    counts: Vec<u32>,
}

impl Blocks {
    fn of(prep: &PreparedMap, class: usize, b: u32) -> Blocks {
        let side = 1usize << b;
        let bw = prep.width.div_ceil(side);
        let bh = prep.height.div_ceil(side);
        let mut acc: Vec<([i32; 4], u32)> =
            vec![([i32::MAX, i32::MIN, i32::MAX, i32::MIN], 0); bw * bh];
        for run in &prep.classes[class].runs {
            let j = run.j as i32;
            let mut i = run.i0 as usize;
            let end = (run.i0 + run.len) as usize;
            while i < end {
                let bi = i / side;
                let stop = end.min((bi + 1) * side);
                let e = &mut acc[(j as usize / side) * bw + bi];
                e.0[0] = e.0[0].min(i as i32);
                e.0[1] = e.0[1].max(stop as i32 - 1);
                e.0[2] = e.0[2].min(j);
                e.0[3] = e.0[3].max(j);
                e.1 += (stop - i) as u32;
                i = stop;
            }
        }
        let mut out = Blocks::default();
        for (bx, n) in acc {
            if n > 0 {
                out.boxes.push(bx);
                out.counts.push(n);
            }
        }
        out
    }
}

/// Where each block lands at one lattice rotation and the lattice translation (0, 0), at
/// one block level.
struct RotLevel {
    /// Map 2's blocks in map 1's cells, per class: the inclusive integer window
    /// `[x_lo, x_hi, y_lo, y_hi]` holding every landing cell of the block's cells.
    into1: [Vec<[i32; 4]>; 2],
    /// Map 1's blocks in map 2's cells (inverse pose), per class: centre and half-extent
    /// `[vx, vy, hx, hy]` of the landing positions of the block's cell centres.
    into2: [Vec<[f64; 4]>; 2],
}

impl RotLevel {
    fn len(&self) -> usize {
        self.into1[0].len() + self.into1[1].len() + self.into2[0].len() + self.into2[1].len()
    }
}

/// The rotations of a node: cos and sin of the reference rotation, and how far (radians)
/// the node's other rotations are from it.
#[derive(Debug, Clone, Copy)]
struct RotSpan {
    cos: f64,
    sin: f64,
    delta: f64,
}

/// Everything the bounds need that does not depend on the rotation: min pyramids of the four
/// distance maps and both maps' cells as blocks.
///
/// **Why the bound is valid** (ψ as [`FastPsi`] computes it, for every lattice pose of a
/// node's box `[a0, a1] × [b0, b1]` at rotation θ):
///
/// 1. *Map 2 → map 1, class c* (mean over the m2 cells of class c landing inside m1's grid,
///    of m1's distance map). The landing cell of an m2 cell at translation `(a, b)` is its
///    landing cell at `(0, 0)` shifted by `(a, b)` (translations are whole cells in m1's
///    frame); a block's landing cells over the box lie in the integer window
///    `[x_lo + a0, x_hi + a1] × [y_lo + b0, y_hi + b1]`, widened by `EPS` against
///    rounding. Every cell's distance is ≥ ℓ, the exact minimum of the distance map over
///    the window ∩ grid (min pyramid). Blocks whose window lies inside the grid are inside
///    at every pose (set A); blocks whose window misses the grid never count; the rest (P)
///    may or may not count. At any pose the term is `(Σ_A d + Σ_S d)/(|A| + |S|)` for some
///    S ⊆ P, which is ≥ `(Σ_A ℓ + Σ_S ℓ)/(|A| + |S|)` ≥ the minimum of that over all S. The
///    minimum over S is a prefix of P sorted by ℓ (the mean only falls by adding values
///    below it, so the best S takes the smallest); we take the minimum over every prefix,
///    at block granularity (within a block of equal ℓ the mean is monotone in how many of
///    its cells are taken, so a block is all-or-nothing). When A is empty, S = ∅ (term 0)
///    is possible, so the bound is 0. If m1 has no cell of class c the term is the penalty
///    as soon as one cell lands inside: the bound is the penalty if A ≠ ∅, else 0.
/// 2. *Map 1 → map 2, class c* (fixed denominator `#_c(m1)`; an m1 cell off m2's grid counts
///    with [`DistanceMap::get_extended`]). Under the inverse pose a translation `(a, b)`
///    moves the landing position by `−Rᵀ(a, b)` cells, so over the box a block's positions
///    lie in the block's landing box at `(0, 0)` plus the axis-aligned hull of `−Rᵀ` of the
///    box's corners: an integer window W. For a cell of W, `get_extended = D(clamp(q)) +
///    ‖q − clamp(q)‖ ≥ min_{clamp(W)} D + ‖gap(W)‖`, `gap` the per-axis distance from W to
///    the grid (clamp(W) is a rectangle inside the grid holding every clamped point, and
///    the norm grows with each |component|). Summing `count · bound` over blocks and
///    dividing by `#_c(m1)` bounds the term; a partial sum bounds it too (all terms ≥ 0),
///    which lets a bound stop as soon as it prunes. If m2 has no cell of c the term is the
///    constant penalty.
/// 3. ψ is the sum of the four terms, so the sum of the four bounds is ≤ ψ. Sums of f32
///    distances in f64 are exact (every value ≥ 1 is a multiple of 2⁻²³, sums stay far below
///    2³⁰), and rounding is monotone, so the floating-point bound is ≤ the floating-point ψ.
///
/// 4. *Rotation intervals.* A node may also cover the lattice rotations `[k0, k1]`; its
///    bound uses the data of one rotation θ_r of the interval, with every window grown by
///    how far a cell can move between θ_r and any θ of the interval, `|θ − θ_r| ≤ Δ`:
///    rotating about the pivot moves an m2 cell by at most `ρ·Δ` cells (ρ its distance from
///    the pivot, in cells), and under the inverse pose an m1 cell at distance ρ' from the
///    candidate centre by at most `ρ'·Δ` (ρ' bounded from the block's position at θ_r plus
///    the half-diagonals of the block and of the translation box). Growing a window only
///    lowers its minimum, so the argument above holds unchanged.
///
/// The bound-validity test checks `bound ≤ min ψ over the box` on random boxes, rotation
/// intervals and block levels.
pub struct BoundContext {
    m1: PreparedMap,
    m2: PreparedMap,
    kind: DistanceKind,
    penalty: f64,
    /// Min pyramids of m1's (for m2 → m1) and m2's (for m1 → m2) distance maps, per class.
    pyr1: [Pyramid; 2],
    pyr2: [Pyramid; 2],
    /// Blocks per class per level B.
    blocks1: [Vec<Blocks>; 2],
    blocks2: [Vec<Blocks>; 2],
    /// Per m2 block (class, level): the largest distance of its cells from the pivot, cells.
    rho2: [Vec<Vec<f32>>; 2],
    /// Per m1 block (class, level): the half-diagonal of its cell-centre box, cells.
    half_diag1: [Vec<Vec<f32>>; 2],
    /// The pivot in m2's cell coordinates.
    pivot2: [f64; 2],
    /// The cap of per-cell distances off the other map's grid, cells: the truncation, or
    /// the unknown cap of an overlap-aware ψ.
    outside_cap: f32,
    /// Overlap-aware ψ: m2 cells off m1's grid count (fixed denominators both ways).
    count_outside: bool,
    /// The weights of the free and occupied terms ([`FastPsi::class_weights`]).
    weights: [f64; 2],
}

/// Block levels kept (blocks of up to 2^MAX_BLOCK cells a side).
const MAX_BLOCK: u32 = 8;

impl BoundContext {
    /// Prepares the bounds of the pair (m2 moved into m1) with distance maps of `kind`;
    /// `pivot` is the rotation centre (metres, m2's frame) of the [`SearchSpace`].
    pub fn new(
        m1: &BeliefGrid,
        m2: &BeliefGrid,
        kind: DistanceKind,
        pivot: [f64; 2],
    ) -> Result<BoundContext, crate::metric::MetricError> {
        Self::truncated(m1, m2, kind, f32::INFINITY, pivot)
    }

    /// The bounds of `fast` (truncated or overlap-aware, see [`crate::metric::psi`]).
    pub fn of(fast: &FastPsi, pivot: [f64; 2]) -> BoundContext {
        Self::prepare(fast.clone(), pivot)
    }

    /// [`BoundContext::new`] for the truncated fast ψ (per-cell distances capped at `cap`
    /// cells): every per-cell bound is capped too, which keeps it below the capped value.
    pub fn truncated(
        m1: &BeliefGrid,
        m2: &BeliefGrid,
        kind: DistanceKind,
        cap: f32,
        pivot: [f64; 2],
    ) -> Result<BoundContext, crate::metric::MetricError> {
        Ok(Self::prepare(FastPsi::truncated(m1, m2, kind, cap)?, pivot))
    }

    fn prepare(fast: FastPsi, pivot: [f64; 2]) -> BoundContext {
        let (p1, p2) = (fast.map1().clone(), fast.map2().clone());
        let pyr = |p: &PreparedMap| {
            [
                Pyramid::new(&p.classes[0].distance),
                Pyramid::new(&p.classes[1].distance),
            ]
        };
        let blocks = |p: &PreparedMap| {
            [0, 1].map(|c| {
                (0..=MAX_BLOCK)
                    .map(|b| Blocks::of(p, c, b))
                    .collect::<Vec<_>>()
            })
        };
        let (blocks1, blocks2) = (blocks(&p1), blocks(&p2));
        let pivot2 = [
            (pivot[0] - p2.origin[0]) / p2.resolution,
            (pivot[1] - p2.origin[1]) / p2.resolution,
        ];
        let half_diag = |b: &[i32; 4]| ((b[1] - b[0]) as f64).hypot((b[3] - b[2]) as f64) * 0.5;
        let rho2 = [0, 1].map(|c| {
            blocks2[c]
                .iter()
                .map(|bl: &Blocks| {
                    bl.boxes
                        .iter()
                        .map(|b| {
                            let ci = (b[0] + b[1]) as f64 * 0.5 + 0.5;
                            let cj = (b[2] + b[3]) as f64 * 0.5 + 0.5;
                            ((ci - pivot2[0]).hypot(cj - pivot2[1]) + half_diag(b)) as f32
                        })
                        .collect()
                })
                .collect()
        });
        let half_diag1 = [0, 1].map(|c| {
            blocks1[c]
                .iter()
                .map(|bl: &Blocks| bl.boxes.iter().map(|b| half_diag(b) as f32).collect())
                .collect()
        });
        BoundContext {
            pyr1: pyr(&p1),
            pyr2: pyr(&p2),
            blocks1,
            blocks2,
            rho2,
            half_diag1,
            pivot2,
            penalty: fast.empty_class_penalty(),
            kind: fast.kind(),
            outside_cap: fast.unknown_cap().unwrap_or(fast.cap()),
            count_outside: fast.unknown_cap().is_some(),
            weights: fast.class_weights(),
            m1: p1,
            m2: p2,
        }
    }

    /// The landing windows of every block of level `b` at lattice rotation `k`.
    fn rot_level(&self, lattice: &Lattice, k: usize, b: usize) -> RotLevel {
        let pose = lattice.pose(k, 0, 0);
        let t21 = CellTransform::new(&self.m2, &self.m1, &pose);
        let t12 = CellTransform::new(&self.m1, &self.m2, &pose.inverse());
        let hull = |t: &CellTransform, b: &[i32; 4]| {
            let ci = (b[0] + b[1]) as f64 * 0.5;
            let cj = (b[2] + b[3]) as f64 * 0.5;
            let (ex, ey) = ((b[1] - b[0]) as f64 * 0.5, (b[3] - b[2]) as f64 * 0.5);
            let u = t.apply(ci, cj);
            let (c, s) = (t.cos.abs(), t.sin.abs());
            [u[0], u[1], c * ex + s * ey, s * ex + c * ey]
        };
        let into1 = [0, 1].map(|c| {
            self.blocks2[c][b]
                .boxes
                .iter()
                .map(|bx| {
                    let h = hull(&t21, bx);
                    [
                        floor_to_i64(h[0] - h[2] - EPS) as i32,
                        floor_to_i64(h[0] + h[2] + EPS) as i32,
                        floor_to_i64(h[1] - h[3] - EPS) as i32,
                        floor_to_i64(h[1] + h[3] + EPS) as i32,
                    ]
                })
                .collect()
        });
        let into2 = [0, 1].map(|c| {
            self.blocks1[c][b]
                .boxes
                .iter()
                .map(|bx| hull(&t12, bx))
                .collect()
        });
        RotLevel { into1, into2 }
    }

    /// A lower bound of ψ over the translations `[a0, a1] × [b0, b1]` (inclusive lattice
    /// indices) and the rotations of `span`, from the landing data `lv[c]` of blocks of level
    /// `bl[c]` for class c. Stops early, returning a value ≥ `threshold` that is still a
    /// lower bound, once the bound reaches `threshold`.
    ///
    /// The m1 → m2 terms are computed first (their partial sums are lower bounds, so they
    /// can stop early); the full bound adds the four terms in the order [`FastPsi`] adds
    /// them, so that on a single pose it is ≤ ψ also in floating point.
    #[allow(clippy::too_many_arguments)]
    fn bound(
        &self,
        lv: [&RotLevel; 2],
        bl: [usize; 2],
        span: RotSpan,
        bx: [i64; 4],
        threshold: f64,
        scratch: &mut Vec<(f32, u32)>,
        terms: &mut u64,
    ) -> f64 {
        // Early stops compare with a relative margin far above rounding, so that a stop
        // proves the exact bound reaches the threshold.
        let stop = threshold + threshold.abs() * 1e-9;
        let w = self.weights;
        let mut t12 = [0.0f64; 2];
        for c in 0..2 {
            if w[c] == 0.0 {
                continue;
            }
            // The term must reach (stop − the other) / w for the weighted sum to stop.
            let need = (stop - w[0] * t12[0]) / w[c];
            let (v, done) = self.term12(c, lv[c], bl[c], span, bx, need, terms);
            t12[c] = v;
            if done || w[0] * t12[0] + w[1] * t12[1] >= stop {
                return w[0] * t12[0] + w[1] * t12[1];
            }
        }
        let mut t21 = [0.0f64; 2];
        for c in 0..2 {
            if w[c] != 0.0 {
                t21[c] = self.term21(c, lv[c], bl[c], span.delta, bx, scratch, terms);
            }
        }
        w[0] * t21[0] + w[1] * t21[1] + w[0] * t12[0] + w[1] * t12[1]
    }

    /// A lower bound of the capped distance at every integer position of the window
    /// `[x0, x1] × [y0, y1]` of a `w × h` grid whose distance map has min pyramid `pyr`,
    /// positions off the grid included (items 1 and 2 of the type docs): the minimum over the
    /// window clamped to the grid, plus the gap to the grid, at most the outside cap (which
    /// may be below the cap inside) wherever a position may lie off the grid.
    #[inline]
    fn window_bound(&self, pyr: &Pyramid, win: [i64; 4], w: i64, h: i64) -> f32 {
        window_bound(pyr, self.kind, self.outside_cap, win, w, h)
    }

    /// Lower bound of the m2 → m1 term of class `c` (see the type docs, item 1).
    #[allow(clippy::too_many_arguments)]
    fn term21(
        &self,
        c: usize,
        lv: &RotLevel,
        blevel: usize,
        delta: f64,
        [a0, a1, b0, b1]: [i64; 4],
        scratch: &mut Vec<(f32, u32)>,
        terms: &mut u64,
    ) -> f64 {
        let (w1, h1) = (self.m1.width as i64, self.m1.height as i64);
        let mut total = 0.0f64;
        if self.m2.classes[c].count == 0 {
            return 0.0;
        }
        let windows = &lv.into1[c];
        let counts = &self.blocks2[c][blevel].counts;
        let rho = &self.rho2[c][blevel];
        *terms += windows.len() as u64;
        let grow = |i: usize| -> i64 {
            if delta > 0.0 {
                -floor_to_i64(-(rho[i] as f64 * delta + EPS))
            } else {
                0
            }
        };
        if self.m1.classes[c].count == 0 {
            let any_inside = windows.iter().enumerate().any(|(i, w)| {
                let e = grow(i);
                w[0] as i64 + a0 - e >= 0
                    && w[1] as i64 + a1 + e < w1
                    && w[2] as i64 + b0 - e >= 0
                    && w[3] as i64 + b1 + e < h1
            });
            if any_inside || self.count_outside {
                total += self.penalty;
            }
            return total;
        }
        let pyr = &self.pyr1[c];
        if self.count_outside {
            // Every m2 cell counts: a fixed denominator, off-grid cells by the extended
            // distance (as in item 2).
            let mut sum = 0.0f64;
            for (i, (w, &n)) in windows.iter().zip(counts).enumerate() {
                let e = grow(i);
                let (x0, x1) = (w[0] as i64 + a0 - e, w[1] as i64 + a1 + e);
                let (y0, y1) = (w[2] as i64 + b0 - e, w[3] as i64 + b1 + e);
                let l = self.window_bound(pyr, [x0, x1, y0, y1], w1, h1);
                sum += l as f64 * n as f64;
            }
            return sum / self.m2.classes[c].count as f64;
        }
        let (mut sum_a, mut n_a) = (0.0f64, 0u64);
        scratch.clear();
        for (i, (w, &n)) in windows.iter().zip(counts).enumerate() {
            let e = grow(i);
            let (x0, x1) = (w[0] as i64 + a0 - e, w[1] as i64 + a1 + e);
            let (y0, y1) = (w[2] as i64 + b0 - e, w[3] as i64 + b1 + e);
            if x1 < 0 || y1 < 0 || x0 >= w1 || y0 >= h1 {
                continue;
            }
            if x0 >= 0 && y0 >= 0 && x1 < w1 && y1 < h1 {
                sum_a += pyr.rect_min(x0, x1, y0, y1) as f64 * n as f64;
                n_a += n as u64;
            } else {
                let l = pyr.rect_min(x0.max(0), x1.min(w1 - 1), y0.max(0), y1.min(h1 - 1));
                scratch.push((l, n));
            }
        }
        total += min_mean(sum_a, n_a, scratch);
        total
    }

    /// Lower bound of the m1 → m2 term of class `c` (see the type docs, item 2); stops,
    /// returning `(partial, true)`, once the partial bound reaches `stop`.
    #[allow(clippy::too_many_arguments)]
    fn term12(
        &self,
        c: usize,
        lv: &RotLevel,
        blevel: usize,
        span: RotSpan,
        [a0, a1, b0, b1]: [i64; 4],
        stop: f64,
        terms: &mut u64,
    ) -> (f64, bool) {
        let (w2, h2) = (self.m2.width as i64, self.m2.height as i64);
        let (cs, sn, delta) = (span.cos, span.sin, span.delta);
        // −Rᵀ(a, b) = (−(c·a + s·b), s·a − c·b): its hull over the box's corners.
        let (am, bm) = ((a0 + a1) as f64 * 0.5, (b0 + b1) as f64 * 0.5);
        let (ea, eb) = ((a1 - a0) as f64 * 0.5, (b1 - b0) as f64 * 0.5);
        let ox = -(cs * am + sn * bm);
        let oy = sn * am - cs * bm;
        let hx = cs.abs() * ea + sn.abs() * eb;
        let hy = sn.abs() * ea + cs.abs() * eb;
        let box_half_diag = ea.hypot(eb);
        let p2 = self.pivot2;
        let n1 = self.m1.classes[c].count;
        if n1 == 0 {
            return (0.0, false);
        }
        if self.m2.classes[c].count == 0 {
            return (self.penalty, self.penalty >= stop);
        }
        let pyr = &self.pyr2[c];
        let boxes = &lv.into2[c];
        let counts = &self.blocks1[c][blevel].counts;
        let hd = &self.half_diag1[c][blevel];
        *terms += boxes.len() as u64;
        let n1 = n1 as f64;
        let mut sum = 0.0f64;
        for (chunk, start) in (0..boxes.len()).step_by(256).enumerate() {
            let end = (start + 256).min(boxes.len());
            for i in start..end {
                let v = &boxes[i];
                let (vx, vy) = (v[0] + ox, v[1] + oy);
                let e = if delta > 0.0 {
                    let (dx, dy) = (vx - p2[0], vy - p2[1]);
                    ((dx * dx + dy * dy).sqrt() + hd[i] as f64 + box_half_diag) * delta
                } else {
                    0.0
                };
                let (gx, gy) = (v[2] + hx + e + EPS, v[3] + hy + e + EPS);
                let x0 = floor_to_i64(vx - gx);
                let x1 = floor_to_i64(vx + gx);
                let y0 = floor_to_i64(vy - gy);
                let y1 = floor_to_i64(vy + gy);
                let l = self.window_bound(pyr, [x0, x1, y0, y1], w2, h2);
                sum += l as f64 * counts[i] as f64;
            }
            if chunk % 4 == 3 && sum / n1 >= stop {
                return (sum / n1, true);
            }
        }
        (sum / n1, false)
    }
}

#[inline]
pub(crate) fn window_bound(
    pyr: &Pyramid,
    kind: DistanceKind,
    outside_cap: f32,
    [x0, x1, y0, y1]: [i64; 4],
    w: i64,
    h: i64,
) -> f32 {
    let l = pyr.rect_min(
        x0.clamp(0, w - 1),
        x1.clamp(0, w - 1),
        y0.clamp(0, h - 1),
        y1.clamp(0, h - 1),
    );
    if x0 < 0 || y0 < 0 || x1 >= w || y1 >= h {
        let gapx = (-x1).max(x0 - (w - 1)).max(0);
        let gapy = (-y1).max(y0 - (h - 1)).max(0);
        (l + kind.of(gapx as f32, gapy as f32)).min(outside_cap)
    } else {
        l
    }
}

/// The smallest mean of `A ∪ S` over all subsets S of the weighted values `p` (A given by its
/// sum and count); 0 when A is empty (S = ∅ is possible). Sorts `p`.
fn min_mean(sum_a: f64, n_a: u64, p: &mut [(f32, u32)]) -> f64 {
    if n_a == 0 {
        return 0.0;
    }
    let mut best = sum_a / n_a as f64;
    if p.is_empty() {
        return best;
    }
    p.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
    let (mut s, mut n) = (sum_a, n_a);
    for &(l, c) in p.iter() {
        s += l as f64 * c as f64;
        n += c as u64;
        best = best.min(s / n as f64);
    }
    best
}

/// A node of the search: the rotations `[k0, k0 + 2^g)` (clipped to the lattice) and the
/// translations `[a0, a0 + 2^level) × [b0, b0 + 2^level)` (clipped), with its bound.
#[derive(Debug, Clone, Copy)]
struct Node {
    level: u32,
    g: u32,
    k0: u32,
    a0: u32,
    b0: u32,
    bound: f64,
}

/// Landing data of recently used (rotation, block level) pairs, least recently used evicted.
struct Cache {
    map: std::collections::HashMap<(usize, usize), (Arc<RotLevel>, u64)>,
    entries: usize,
    tick: u64,
}

/// Block entries cached before the least recently used are evicted (≈ 40 bytes each).
const CACHE_ENTRIES: usize = 1 << 22;

impl Cache {
    fn new() -> Cache {
        Cache {
            map: std::collections::HashMap::new(),
            entries: 0,
            tick: 0,
        }
    }

    /// Computes (in parallel) whatever of `keys` is missing.
    fn fill(&mut self, ctx: &BoundContext, lattice: &Lattice, keys: &[(usize, usize)]) {
        let mut missing: Vec<(usize, usize)> = keys
            .iter()
            .copied()
            .filter(|k| !self.map.contains_key(k))
            .collect();
        missing.sort_unstable();
        missing.dedup();
        if missing.is_empty() {
            return;
        }
        let made: Vec<RotLevel> = if missing.len() > 1 {
            missing
                .par_iter()
                .map(|&(k, b)| ctx.rot_level(lattice, k, b))
                .collect()
        } else {
            vec![ctx.rot_level(lattice, missing[0].0, missing[0].1)]
        };
        let incoming: usize = made.iter().map(RotLevel::len).sum();
        if self.entries + incoming > CACHE_ENTRIES {
            let mut by_age: Vec<((usize, usize), u64, usize)> = self
                .map
                .iter()
                .map(|(k, (l, t))| (*k, *t, l.len()))
                .collect();
            by_age.sort_unstable_by_key(|e| e.1);
            for (key, _, len) in by_age {
                if self.entries + incoming <= CACHE_ENTRIES / 2 {
                    break;
                }
                if keys.contains(&key) {
                    continue;
                }
                self.map.remove(&key);
                self.entries -= len;
            }
        }
        for (key, l) in missing.into_iter().zip(made) {
            self.entries += l.len();
            self.map.insert(key, (Arc::new(l), self.tick));
        }
    }

    /// The entry of `key`, which [`Cache::fill`] made present.
    fn get(&mut self, key: (usize, usize)) -> Arc<RotLevel> {
        self.tick += 1;
        let e = self.map.get_mut(&key).expect("filled before use");
        e.1 = self.tick;
        e.0.clone()
    }
}

/// Counts of the bounds computed.
#[derive(Default)]
struct TaskOutcome {
    bounds: u64,
    terms: u64,
    per_level: Vec<[u64; 3]>,
}

struct Searcher<'a> {
    ctx: &'a BoundContext,
    lattice: &'a Lattice,
    problem: &'a Problem<'a>,
    options: &'a BnbOptions,
    top: u32,
    g_top: u32,
}

impl<'a> Searcher<'a> {
    fn new(
        ctx: &'a BoundContext,
        lattice: &'a Lattice,
        problem: &'a Problem<'a>,
        options: &'a BnbOptions,
    ) -> Self {
        let ceil_log2 = |n: usize| usize::BITS - (n.max(1) - 1).leading_zeros();
        let top = ceil_log2(lattice.nx.max(lattice.ny));
        let g_top = top
            .saturating_sub(options.rotation_shift as u32)
            .min(options.max_group as u32)
            .min(ceil_log2(lattice.ntheta));
        Searcher {
            ctx,
            lattice,
            problem,
            options,
            top,
            g_top,
        }
    }

    fn g_of(&self, level: u32) -> u32 {
        level
            .saturating_sub(self.options.rotation_shift as u32)
            .min(self.g_top)
    }

    fn block_levels(&self, level: u32) -> [usize; 2] {
        self.options
            .block_shift
            .map(|s| level.saturating_sub(s as u32).min(MAX_BLOCK) as usize)
    }

    /// The reference rotation of a node: the middle of its interval.
    fn reference(&self, n: &Node) -> usize {
        let (k0, k1) = (n.k0 as usize, self.k1(n));
        k0 + (k1 - k0).div_ceil(2)
    }

    fn k1(&self, n: &Node) -> usize {
        ((n.k0 as usize) + (1usize << n.g)).min(self.lattice.ntheta) - 1
    }

    fn a1(&self, n: &Node) -> usize {
        (n.a0 as usize + (1usize << n.level)).min(self.lattice.nx) - 1
    }

    fn b1(&self, n: &Node) -> usize {
        (n.b0 as usize + (1usize << n.level)).min(self.lattice.ny) - 1
    }

    /// Whether every pose of the node is near the winner (then the runner-up search skips it).
    fn excluded(&self, n: &Node, near: Option<&Near>) -> bool {
        let Some(near) = near else { return false };
        let lat = self.lattice;
        let (k0, k1) = (n.k0 as usize, self.k1(n));
        near.rotation_near(lat.theta(k0))
            && near.rotation_near(lat.theta(k1))
            && (k1 - k0) as f64 * lat.dtheta <= 2.0 * near.angle
            && near.box_near(lat, n.a0 as usize, self.a1(n), n.b0 as usize, self.b1(n))
    }

    /// The children of `n` (level ≥ 1), not yet bounded.
    fn children(&self, n: &Node, into: &mut Vec<Node>) {
        let lat = self.lattice;
        let level = n.level - 1;
        let g = self.g_of(level);
        let half = 1u32 << level;
        let rot_starts: &[u32] = if g < n.g {
            &[n.k0, n.k0 + (1 << g)]
        } else {
            &[n.k0]
        };
        for &k0 in rot_starts {
            if k0 as usize >= lat.ntheta {
                continue;
            }
            for (da, db) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let a0 = n.a0 + da * half;
                let b0 = n.b0 + db * half;
                if a0 as usize >= lat.nx || b0 as usize >= lat.ny {
                    continue;
                }
                // A child's poses are the parent's: the parent's bound holds for it too.
                into.push(Node {
                    level,
                    g,
                    k0,
                    a0,
                    b0,
                    bound: n.bound,
                });
            }
        }
    }

    /// The root nodes, each a group of `2^g_top` rotations over every translation.
    fn roots(&self) -> Vec<Node> {
        (0..self.lattice.ntheta)
            .step_by(1 << self.g_top)
            .map(|k0| Node {
                level: self.top,
                g: self.g_top,
                k0: k0 as u32,
                a0: 0,
                b0: 0,
                bound: 0.0,
            })
            .collect()
    }

    fn evaluate_leaf(&self, n: &Node) -> (Pose2, Evaluation) {
        let pose = self
            .lattice
            .pose(n.k0 as usize, n.a0 as usize, n.b0 as usize);
        (pose, self.problem.objective.evaluate(&pose))
    }

    /// The search, best-first: repeatedly expands the open nodes of lowest bound (a fixed
    /// number at a time, their children bounded in parallel), evaluating the poses of
    /// level-1 nodes, until no open node's bound is below the incumbent. Returns the best
    /// lattice pose below `threshold` (none if no pose is below it), recording every
    /// evaluation in `evaluator` in the order of the search. The control is sequential and
    /// ties are broken by creation order, so the result and every count are the same on any
    /// number of threads.
    fn run(
        &self,
        evaluator: &mut Evaluator,
        threshold: f64,
        near: Option<&Near>,
        stats: &mut BnbStats,
    ) -> Option<Scored> {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        let mut incumbent = threshold;
        let mut best: Option<Scored> = None;
        let mut cache = Cache::new();
        let mut out = TaskOutcome::default();
        let mut open: BinaryHeap<Reverse<Open>> = BinaryHeap::new();
        let mut seq = 0u64;
        let mut push = |open: &mut BinaryHeap<Reverse<Open>>, n: Node| {
            seq += 1;
            open.push(Reverse(Open { node: n, seq }));
        };
        let mut roots = self.roots();
        roots.retain(|r| !self.excluded(r, near));
        let t0 = std::time::Instant::now();
        roots.retain(|r| {
            r.level > 0 || {
                // A one-pose lattice: its only root is a pose.
                let (pose, e) = self.evaluate_leaf(r);
                evaluator.record(pose, e);
                if e.psi < incumbent {
                    incumbent = e.psi;
                    best = Some(Scored {
                        pose,
                        evaluation: e,
                    });
                }
                false
            }
        });
        self.bound_all(&mut roots, incumbent, &mut cache, &mut out);
        stats.bound_seconds += t0.elapsed().as_secs_f64();
        for r in roots {
            if r.bound < incumbent {
                push(&mut open, r);
            }
        }
        let mut batch: Vec<Node> = Vec::with_capacity(EXPAND);
        let mut kids: Vec<Node> = Vec::new();
        let mut leaves: Vec<Node> = Vec::new();
        'search: loop {
            batch.clear();
            while batch.len() < EXPAND {
                match open.peek() {
                    Some(Reverse(o)) if o.node.bound < incumbent => {
                        batch.push(o.node);
                        open.pop();
                    }
                    _ => break,
                }
            }
            if batch.is_empty() {
                break;
            }
            kids.clear();
            leaves.clear();
            for n in &batch {
                let target = if n.level == 1 { &mut leaves } else { &mut kids };
                let from = target.len();
                self.children(n, target);
                let mut k = from;
                while k < target.len() {
                    if self.excluded(&target[k], near) {
                        target.remove(k);
                    } else {
                        k += 1;
                    }
                }
            }
            // Poses of level-1 nodes: evaluate (in parallel), record in order.
            if !leaves.is_empty() {
                let t0 = std::time::Instant::now();
                let evals: Vec<(Pose2, Evaluation)> = if leaves.len() > 1 {
                    leaves.par_iter().map(|k| self.evaluate_leaf(k)).collect()
                } else {
                    vec![self.evaluate_leaf(&leaves[0])]
                };
                stats.leaf_seconds += t0.elapsed().as_secs_f64();
                for (pose, e) in evals {
                    if evaluator.remaining() == 0 {
                        stats.exact = false;
                        break 'search;
                    }
                    evaluator.record(pose, e);
                    if e.psi < incumbent {
                        incumbent = e.psi;
                        best = Some(Scored {
                            pose,
                            evaluation: e,
                        });
                    }
                }
            }
            if !kids.is_empty() {
                let t0 = std::time::Instant::now();
                // A level-1 node is not bounded: its bound costs about as much as evaluating
                // its four poses. It keeps its parent's bound.
                let (mut fine, mut coarse): (Vec<Node>, Vec<Node>) =
                    kids.drain(..).partition(|k| k.level == 1);
                self.bound_all(&mut coarse, incumbent, &mut cache, &mut out);
                kids.append(&mut fine);
                kids.append(&mut coarse);
                stats.bound_seconds += t0.elapsed().as_secs_f64();
                for k in kids.drain(..) {
                    if k.bound < incumbent {
                        push(&mut open, k);
                    }
                }
            }
        }
        stats.bound_evaluations += out.bounds;
        stats.bound_terms += out.terms;
        if stats.per_level.len() < out.per_level.len() {
            stats.per_level.resize(out.per_level.len(), [0; 3]);
        }
        for (s, l) in stats.per_level.iter_mut().zip(&out.per_level) {
            for i in 0..3 {
                s[i] += l[i];
            }
        }
        best
    }

    /// Bounds every node of `nodes` (level ≥ 1) against `threshold`, in parallel when the
    /// work is large enough to pay for it.
    fn bound_all(
        &self,
        nodes: &mut [Node],
        threshold: f64,
        cache: &mut Cache,
        out: &mut TaskOutcome,
    ) {
        let lat = self.lattice;
        let mut jobs = Vec::with_capacity(nodes.len());
        let mut work = 0usize;
        let keys: Vec<(usize, usize)> = nodes
            .iter()
            .flat_map(|n| {
                let kr = self.reference(n);
                self.block_levels(n.level).map(|b| (kr, b))
            })
            .collect();
        cache.fill(self.ctx, lat, &keys);
        for n in nodes.iter() {
            let kr = self.reference(n);
            let bl = self.block_levels(n.level);
            let l0 = cache.get((kr, bl[0]));
            let l1 = cache.get((kr, bl[1]));
            work += l0.len() / 2 + l1.len() / 2;
            jobs.push((kr, bl, l0, l1));
        }
        let one =
            |n: &Node, (kr, bl, l0, l1): &(usize, [usize; 2], Arc<RotLevel>, Arc<RotLevel>)| {
                let (k0, k1) = (n.k0 as usize, self.k1(n));
                let delta = (kr - k0).max(k1 - kr) as f64 * lat.dtheta;
                let (sin, cos) = lat.theta(*kr).sin_cos();
                let mut scratch = Vec::new();
                let mut terms = 0u64;
                let b = self.ctx.bound(
                    [l0, l1],
                    *bl,
                    RotSpan { cos, sin, delta },
                    [
                        n.a0 as i64,
                        self.a1(n) as i64,
                        n.b0 as i64,
                        self.b1(n) as i64,
                    ],
                    threshold,
                    &mut scratch,
                    &mut terms,
                );
                (b, terms)
            };
        let results: Vec<(f64, u64)> = if work > PARALLEL_WORK && nodes.len() > 1 {
            nodes
                .par_iter()
                .zip(&jobs)
                .map(|(n, j)| one(n, j))
                .collect()
        } else {
            nodes.iter().zip(&jobs).map(|(n, j)| one(n, j)).collect()
        };
        for (n, (b, terms)) in nodes.iter_mut().zip(results) {
            n.bound = n.bound.max(b);
            out.bounds += 1;
            out.terms += terms;
            let level = n.level as usize;
            if out.per_level.len() <= level {
                out.per_level.resize(level + 1, [0; 3]);
            }
            let pl = &mut out.per_level[level];
            pl[0] += 1;
            pl[1] += terms;
            pl[2] += u64::from(b >= threshold);
        }
    }
}

/// Open nodes expanded together (their children bounded in parallel).
const EXPAND: usize = 8;

/// An open node in the best-first queue, ordered by bound then creation.
#[derive(Debug, Clone, Copy)]
struct Open {
    node: Node,
    seq: u64,
}

impl PartialEq for Open {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == std::cmp::Ordering::Equal
    }
}

impl Eq for Open {}

impl PartialOrd for Open {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}

impl Ord for Open {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.node
            .bound
            .total_cmp(&o.node.bound)
            .then(self.seq.cmp(&o.seq))
    }
}

/// Block terms below which a node's children are bounded on one thread.
const PARALLEL_WORK: usize = 4096;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metric::Objective;
    use crate::synthetic::{keep_window, moved_copy, padded, rooms};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Two partial views of one world (each ~2/3 of it), the second seen from a frame that is
    /// rotated by θ about the world's centre and shifted by `shift` metres; returns the
    /// views and the true pose of the second in the first.
    fn pair(
        size: usize,
        seed: u64,
        shift: [f64; 2],
        theta: f64,
    ) -> (BeliefGrid, BeliefGrid, Pose2) {
        let res = 0.1;
        let world = padded(&rooms(size, size, res, seed), size / 2);
        let w = world.width();
        let m1 = keep_window(&world, 0, 0, size / 2 + size * 2 / 3, w)
            .crop_to_known(0)
            .unwrap();
        let c = world.cell_center(w / 2, w / 2);
        let r = Pose2::new(0.0, 0.0, theta).rotate(c);
        let truth = Pose2::new(c[0] - r[0] + shift[0], c[1] - r[1] + shift[1], theta);
        // The copy's frame sees the world through `truth`; keep the part of the world right
        // of its first third (in world cells) as the second view.
        let copy = moved_copy(&world, &truth);
        let inv = truth;
        let mut m2 = copy.clone();
        for j in 0..w {
            for i in 0..w {
                let p = inv.apply(copy.cell_center(i, j));
                let keep = world
                    .cell_at(p)
                    .is_some_and(|(a, _)| a >= size / 2 + size / 3);
                if !keep {
                    m2.set(i, j, 0);
                }
            }
        }
        (m1, m2.crop_to_known(0).unwrap(), truth)
    }

    #[test]
    fn pyramid_rect_min_is_exact() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let g = rooms(37, 23, 0.1, 3);
        let d = DistanceMap::of_grid(
            &g,
            crate::grid::CellClass::Occupied,
            DistanceKind::Euclidean,
        );
        let p = Pyramid::new(&d);
        for _ in 0..2000 {
            let x0 = rng.random_range(0..37i64);
            let x1 = rng.random_range(x0..37);
            let y0 = rng.random_range(0..23i64);
            let y1 = rng.random_range(y0..23);
            let mut m = f32::INFINITY;
            for y in y0..=y1 {
                for x in x0..=x1 {
                    m = m.min(d.get(x as usize, y as usize));
                }
            }
            assert_eq!(p.rect_min(x0, x1, y0, y1), m, "{x0} {x1} {y0} {y1}");
        }
    }

    #[test]
    fn min_mean_is_the_minimum_over_subsets() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..300 {
            let n = rng.random_range(0..7usize);
            let p: Vec<(f32, u32)> = (0..n)
                .map(|_| (rng.random_range(0..20) as f32, rng.random_range(1..4u32)))
                .collect();
            let (sa, na) = (rng.random_range(0..60) as f64, rng.random_range(0..4u64));
            let mut brute = f64::INFINITY;
            for mask in 0..(1u32 << n) {
                let (mut s, mut c) = (sa, na);
                for (i, &(l, w)) in p.iter().enumerate() {
                    if mask & (1 << i) != 0 {
                        s += l as f64 * w as f64;
                        c += w as u64;
                    }
                }
                brute = brute.min(if c == 0 { 0.0 } else { s / c as f64 });
            }
            let mut q = p.clone();
            let got = min_mean(sa, na, &mut q);
            if na == 0 {
                assert_eq!(got, 0.0);
            } else {
                assert!((got - brute).abs() < 1e-12, "{got} vs {brute}");
            }
        }
    }

    /// For random boxes, rotations and block levels: bound ≤ min ψ over every pose of the box.
    #[test]
    fn bound_is_below_psi_everywhere_in_the_box() {
        let (m1, m2, _) = pair(36, 4, [0.3, -0.4], 0.6);
        // Also a pair whose second map lacks a class, and a fully known pair.
        let free_only = BeliefGrid::from_cells(9, 7, 0.1, [0.3, -0.2], vec![255; 63]).unwrap();
        let cases = [
            (m1.clone(), m2.clone()),
            (m2.clone(), m1.clone()),
            (m1.clone(), free_only.clone()),
            (free_only, m1.clone()),
            (rooms(30, 26, 0.1, 8), rooms(24, 20, 0.1, 9)),
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let mut checked = 0;
        for (a, b) in &cases {
            let space = SearchSpace::for_maps(a, b);
            let lat = Lattice::new(&space, a, b);
            for (cap, unknown) in VARIANTS {
                let fast = FastPsi::build(a, b, DistanceKind::Euclidean, cap, unknown).unwrap();
                let ctx = BoundContext::of(&fast, space.pivot);
                let mut scratch = Vec::new();
                let mut terms = 0;
                for _ in 0..60 {
                    let k0 = rng.random_range(0..lat.ntheta);
                    let g = rng.random_range(0..4u32);
                    let k1 = (k0 + (1 << g) - 1).min(lat.ntheta - 1);
                    let kr = k0 + (k1 - k0).div_ceil(2);
                    let delta = (kr - k0).max(k1 - kr) as f64 * lat.dtheta;
                    let (sin, cos) = lat.theta(kr).sin_cos();
                    let s = 1usize << rng.random_range(0..(5 - g.min(2)));
                    let a0 = rng.random_range(0..lat.nx);
                    let b0 = rng.random_range(0..lat.ny);
                    let a1 = (a0 + s - 1).min(lat.nx - 1);
                    let b1 = (b0 + s - 1).min(lat.ny - 1);
                    let mut exact = f64::INFINITY;
                    for k in k0..=k1 {
                        for ai in a0..=a1 {
                            for bi in b0..=b1 {
                                exact = exact.min(fast.evaluate(&lat.pose(k, ai, bi)).psi);
                            }
                        }
                    }
                    for bl in [[0, 0], [1, 0], [0, 2], [3, 1]] {
                        let l0 = ctx.rot_level(&lat, kr, bl[0]);
                        let l1 = ctx.rot_level(&lat, kr, bl[1]);
                        let bound = ctx.bound(
                            [&l0, &l1],
                            bl,
                            RotSpan { cos, sin, delta },
                            [a0 as i64, a1 as i64, b0 as i64, b1 as i64],
                            f64::INFINITY,
                            &mut scratch,
                            &mut terms,
                        );
                        assert!(
                            bound <= exact,
                            "bound {bound} > ψ {exact}: rotations {k0}..={k1}, box {a0}..={a1} × {b0}..={b1}, blocks {bl:?}"
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert_eq!(checked, 5 * VARIANTS.len() * 60 * 4);
    }

    /// ψ variants the bounds must hold for: (cap, unknown cap) — the paper's, truncated,
    /// overlap-aware.
    const VARIANTS: [(f32, Option<f32>); 3] =
        [(f32::INFINITY, None), (4.0, None), (4.0, Some(2.0))];

    /// The lattice minimum by a serial scan, for comparison.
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
            let (m1, m2, truth) = pair(30, seed, shift, theta);
            for (cap, unknown) in VARIANTS {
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
                };
                let options = BnbOptions {
                    refine: false,
                    runner_up: false,
                    ..BnbOptions::default()
                };
                let (r, stats) = search_with(&problem, &request, &options, None);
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

    /// The scanned search (overlap-aware ψ) finds the lattice optimum and the runner-up margin
    /// the node-by-node search finds, for both class weightings, and gives the same result and
    /// counts on one thread as on several.
    #[test]
    fn scanned_and_node_searches_agree() {
        for (seed, shift, theta) in [(31, [0.2, -0.1], 0.7), (32, [-0.4, 0.3], -2.2)] {
            let (m1, m2, truth) = pair(30, seed, shift, theta);
            let case = crate::search::cases::Case { m1, m2, truth };
            for weights in [[1.0, 1.0], [0.0, 1.0]] {
                let fast =
                    FastPsi::build(&case.m1, &case.m2, DistanceKind::Euclidean, 6.0, Some(3.0))
                        .unwrap()
                        .with_class_weights(weights)
                        .unwrap();
                let (problem, request) = (case.problem(&fast), case.request(2000, 0));
                let scanned = BnbOptions::default();
                let node = BnbOptions {
                    scanned: false,
                    ..scanned
                };
                let (a, sa) = search_with(&problem, &request, &scanned, None);
                let (b, sb) = search_with(&problem, &request, &node, None);
                let (wa, wb) = (sa.lattice_best.unwrap(), sb.lattice_best.unwrap());
                assert_eq!(
                    wa.evaluation.psi, wb.evaluation.psi,
                    "seed {seed} {weights:?}"
                );
                let (ma, mb) = (a.runner_up_margin.unwrap(), b.runner_up_margin.unwrap());
                assert!((ma - mb).abs() < 1e-12, "margins {ma} vs {mb}");
                // Far fewer evaluations than the lattice has poses.
                assert!((sa.leaf_evaluations as u64) * 100 < sa.lattice_size);
                // The top level prunes, and so does every level below it.
                assert!(sa.per_level.iter().all(|l| l[2] > 0), "{:?}", sa.per_level);
                let one = rayon::ThreadPoolBuilder::new()
                    .num_threads(1)
                    .build()
                    .unwrap();
                let (c, sc) = one.install(|| search_with(&problem, &request, &scanned, None));
                assert_eq!(
                    (c.best, c.evaluations, c.trace),
                    (a.best, a.evaluations, a.trace)
                );
                assert_eq!(sc.per_level, sa.per_level);
            }
        }
    }
}
