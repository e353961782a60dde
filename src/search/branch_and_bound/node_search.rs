//! The node-by-node branch-and-bound search: best-first over nodes (boxes of lattice
//! translations and intervals of lattice rotations) bounded by [`BoundContext`], the
//! runner-up search skipping the winner's neighbourhood, and the refinement below the
//! lattice (see the module docs of [`super`]).

use super::bounds::{BoundContext, MAX_BLOCK, RotLevel, RotSpan};
use super::near::Near;
use super::{Options, Stats};
use crate::geometry::Pose2;
use crate::metric::Evaluation;
use crate::search::compass::refine;
use crate::search::lattice::Lattice;
use crate::search::{Evaluator, Problem, Scored, SearchObserver, SearchRequest, SearchResult};
use rayon::prelude::*;
use std::sync::Arc;

/// The node-by-node search on `lattice` (see the module docs): the main search, the
/// runner-up search and the refinement below the lattice.
pub(super) fn search(
    problem: &Problem,
    request: &SearchRequest,
    lattice: &Lattice,
    options: &Options,
    observer: Option<&mut dyn SearchObserver>,
) -> (SearchResult, Stats) {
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
    let mut stats = Stats::empty(lattice);
    let searcher = Searcher::new(&ctx, lattice, problem, options);
    // Main search.
    let before = evaluator.used();
    let deadline = request.deadline;
    let (main, open) = searcher.run(&mut evaluator, f64::INFINITY, deadline, None, &mut stats);
    stats.leaf_evaluations = evaluator.used() - before;
    stats.lattice_best = main;
    if let Some(open) = open {
        stats.open_bound = Some(open);
    }
    // Runner-up search.
    let mut margin = None;
    if let (true, Some(win)) = (options.runner_up, main) {
        let near = Near::new(lattice, &win.pose, options);
        let before = evaluator.used();
        let cap = win.evaluation.psi + options.margin_cap;
        let (r, far_open) = searcher.run(&mut evaluator, cap, deadline, Some(&near), &mut stats);
        // A runner-up search the deadline stopped leaves the winner proven (gap 0) and the
        // margin unproven.
        if far_open.is_some() && stats.open_bound.is_none() {
            stats.open_bound = Some(win.evaluation.psi);
        }
        stats.runner_up_evaluations = evaluator.used() - before;
        stats.runner_up = r;
        margin = Some(r.map_or(options.margin_cap, |r| {
            (r.evaluation.psi - win.evaluation.psi).min(options.margin_cap)
        }));
    }
    // Refinement below the lattice.
    if let (true, Some(win)) = (options.refine, main) {
        let before = evaluator.used();
        refine(&mut evaluator, lattice, &win);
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
    let mut result = evaluator
        .finish(margin)
        .expect("at least one pose was evaluated");
    if let Some(open) = stats.open_bound {
        let best = main.map_or(result.best.evaluation.psi, |w| w.evaluation.psi);
        let gap = (best - open).max(0.0);
        result.unfinished = Some(crate::search::Unfinished::at_deadline(Some(gap)));
        stats.exact = false;
    }
    (result, stats)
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

/// The state of one node-by-node search: the bounds, the lattice, the problem and the node
/// levels' shapes.
struct Searcher<'a> {
    ctx: &'a BoundContext,
    lattice: &'a Lattice,
    problem: &'a Problem<'a>,
    options: &'a Options,
    top: u32,
    g_top: u32,
}

impl<'a> Searcher<'a> {
    fn new(
        ctx: &'a BoundContext,
        lattice: &'a Lattice,
        problem: &'a Problem<'a>,
        options: &'a Options,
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
    /// evaluation in `evaluator` in the order of the search, and, where the search stopped at
    /// `deadline` (checked before each batch), the least bound of the nodes left open. The
    /// control is sequential and ties are broken by creation order, so the result and every
    /// count are the same on any number of threads (without a deadline).
    fn run(
        &self,
        evaluator: &mut Evaluator,
        threshold: f64,
        deadline: Option<std::time::Instant>,
        near: Option<&Near>,
        stats: &mut Stats,
    ) -> (Option<Scored>, Option<f64>) {
        let mut stopped_at = None;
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
            if crate::search::past(deadline) {
                // The least bound of the nodes left open (the heap's first).
                stopped_at = Some(open.peek().map_or(incumbent, |Reverse(o)| o.node.bound));
                break;
            }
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
        (best, stopped_at.map(|b: f64| b.min(incumbent)))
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
