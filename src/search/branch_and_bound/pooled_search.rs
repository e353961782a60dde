//! Branch-and-bound by pooled bounds: the exact lattice search for overlap-aware ψ with
//! capped distances (the merge's ψ), bounding eight boxes at a time from min-pooled tables
//! ([`super::pooled`]) instead of one node at a time from min pyramids.
//!
//! Every node covers one lattice rotation (the pooled tables make single-rotation bounds
//! cheap, and rotation groups prune little with capped distances). The search runs in
//! three phases:
//!
//! 1. **Top level.** The bound of every box of the coarsest stage ([`SHAPES`]`[0]`) at every
//!    rotation (in parallel over rotations; where the incumbent comes from coarse modes, inside
//!    phase 3's pass over the rotations, so that each rotation's landing cells are computed
//!    once).
//! 2. **Incumbent.** Beams: where the maps are large enough to be halved, from the boxes of
//!    side 8 around each distinct coarse mode of coarse-to-fine's first steps (every pose of
//!    the halved maps scored, [`coarse_modes`]), stage after stage the [`MODE_BEAM`]`[l]` of
//!    lowest bound among their children, down to single poses; on maps too small to halve,
//!    from the [`BEAM`]`[0]` top-level boxes of lowest bound the same way. The poses they end
//!    on are evaluated; the best is the incumbent `U`, an upper bound of the lattice optimum.
//!    Only the search's time, not its result, depends on how good `U` is: a threshold near ψ
//!    of no overlap at all would keep most of the lattice.
//! 3. **Descent.** Every top-level box whose bound is at most the threshold `T` is split (or
//!    bounded again with finer blocks), stage after stage, keeping the children whose bound is
//!    at most `T`; the poses left at the last stage are evaluated (in parallel over rotations,
//!    recorded in rotation order), by ψ alone unless an observer watches ([`Trials`]: the same
//!    ψ; the winner, the runner-up and the refined pose are evaluated whole). `T = U`, and
//!    when the runner-up margin is wanted the lesser of `U +`
//!    [`super::Options::margin_cap`] and `R`, the least ψ of the poses a second, narrower
//!    beam ends on when it keeps out of the incumbent's neighbourhood ([`far_beam`]; `R ≥ U`,
//!    else `T = U + margin_cap`).
//!
//! Every lattice pose of ψ ≤ `T` is evaluated, because a box's bound is at most the ψ of
//! each of its poses. So the winner (the least ψ evaluated, the first of equal ones in the
//! order of recording) is the lattice optimum. Where the winner is the incumbent, every pose
//! far from it with ψ up to `R` or `U + margin_cap` is evaluated, so the best of them, if
//! within `margin_cap`, is the runner-up the two-search path would find; where the descent
//! finds a better pose, the far poses were counted from the wrong pose and the descent runs
//! again at the winner's ψ plus `margin_cap` (the poses evaluated once not again). On the
//! development set's building pair `R` is the runner-up's ψ itself (4.534 against `U +
//! margin_cap` = 4.918) and the descent sums half the block terms. The thresholds are fixed
//! before each descent, so the result and every count are the same on any number of threads.
//!
//! With a deadline (`SearchRequest::deadline`) the descent stops there: a rotation reached
//! after it is left open whole (bounded by 0), one it interrupts leaves its unsplit boxes and
//! its poses not yet evaluated open (bounded by the least of their bounds; the deadline is
//! looked at between chunks of a stage's boxes and before each pose, since a flat landscape
//! keeps millions of either), no second descent runs, and the result is marked unfinished
//! with the gap between the lattice winner's ψ and the least open bound.
use super::near::Near;
use super::pooled::{LANES, Landing, LevelShape, PooledBounds, RotationLevel};
use super::{Options, Stats};
use crate::geometry::Pose2;
use crate::metric::{Evaluation, FastPsi};
use crate::search::coarse::{ModeOptions, coarse_modes};
use crate::search::compass::refine;
use crate::search::lattice::Lattice;
use crate::search::{
    Evaluator, Problem, Scored, SearchObserver, SearchRequest, SearchResult, Trials, Unfinished,
};
use rayon::prelude::*;
use std::collections::HashSet;
use std::time::Instant;

/// The stages of the descent, coarsest first: box side exponent and block side exponents
/// (free, occupied). A stage halves the box side of the one before it, or keeps it and halves
/// the blocks: a box is bounded first with coarse blocks (few terms), and only the boxes that
/// survive with finer ones (tighter bounds). Measured (`MAPS=a.yaml,b.yaml bnb_profile`,
/// 2026-12-18; block terms summed, with the runner-up): on the development set's
/// `e5-0.05/E5_01-E5_02` 24.2 × 10⁹ terms, against 45.1 × 10⁹ with one stage per box side
/// (blocks 16, 8, 4, 2, 1, 1, 1 from boxes of side 64 down); on `carpin-0.1/robot0-robot1`
/// 0.3 against 0.6 × 10⁹, on `robot1-robot2` 0.6 against 0.8 × 10⁹. A coarse top stage keeps
/// the dense phase 1 cheap on large lattices: the stage of boxes of side 128 (blocks of 64)
/// before those of side 64 cut the building pair's terms from 12.5 to 9.4 × 10⁹ and its
/// search from 10.4 to 9.65 s (medians of 3, interleaved), with the E5 0.1 m pair 2.19 against
/// 2.05 s and the Carpin pair unchanged (0.58 s). Blocks of one or two cells from boxes of
/// side 4 make the bounds tight where the last boxes are decided.
pub const SHAPES: [LevelShape; 11] = [
    LevelShape::new(7, 6, 6),
    LevelShape::new(6, 5, 5),
    LevelShape::new(6, 5, 4),
    LevelShape::new(5, 4, 4),
    LevelShape::new(5, 4, 3),
    LevelShape::new(4, 3, 4),
    LevelShape::new(4, 3, 3),
    LevelShape::new(3, 2, 2),
    LevelShape::new(2, 1, 0),
    LevelShape::new(1, 0, 0),
    LevelShape::new(0, 0, 0),
];

/// A box of one level: level indices `(i, j)`.
type BoxIndex = (i64, i64);

/// Boxes of level `shape` along x and y on `lattice`.
fn boxes_along(lattice: &Lattice, shape: LevelShape) -> (i64, i64) {
    let s = 1u64 << shape.level;
    (
        (lattice.nx as u64).div_ceil(s) as i64,
        (lattice.ny as u64).div_ceil(s) as i64,
    )
}

/// The boxes of level `next` that `parents` (boxes of level `parent`) split into, those on
/// the lattice, sorted by row: four children each where `next` halves the box side, the
/// parents themselves where it only refines the blocks (the same box side).
fn children(
    lattice: &Lattice,
    parent: LevelShape,
    next: LevelShape,
    parents: &[BoxIndex],
) -> Vec<BoxIndex> {
    let mut out: Vec<BoxIndex> = if next.level == parent.level {
        parents.to_vec()
    } else {
        let (ni, nj) = boxes_along(lattice, next);
        parents
            .iter()
            .flat_map(|&(i, j)| {
                [
                    (2 * i, 2 * j),
                    (2 * i + 1, 2 * j),
                    (2 * i, 2 * j + 1),
                    (2 * i + 1, 2 * j + 1),
                ]
            })
            .filter(|&(i, j)| i < ni && j < nj)
            .collect()
    };
    out.sort_unstable_by_key(|&(i, j)| (j, i));
    out
}

/// A run of at least this many boxes within [`LANES`] neighbours of one row is bounded with
/// the lanes of all those neighbours (one load per block instead of a share of a gather,
/// [`RotationLevel::bounds`]), the bounds of the boxes not asked for discarded.
const RUN: usize = 3;

/// Bounds of `boxes` at one rotation and level, [`LANES`] at a time: runs of boxes side by
/// side in a row (as [`children`] sorts them) as [`LANES`] neighbours, the rest in chunks.
/// A box's bound is the same whichever lanes it shares.
fn bounds_of(rotation: &RotationLevel, boxes: &[BoxIndex]) -> Vec<f64> {
    let mut out = vec![0.0; boxes.len()];
    let mut rest: Vec<usize> = Vec::new();
    let mut n = 0;
    while n < boxes.len() {
        let (i0, j) = boxes[n];
        let mut m = n + 1;
        while m < boxes.len() && boxes[m].1 == j && (i0..i0 + LANES as i64).contains(&boxes[m].0) {
            m += 1;
        }
        if m - n >= RUN {
            let lanes: [BoxIndex; LANES] = std::array::from_fn(|t| (i0 + t as i64, j));
            let bounds = rotation.bounds(&lanes);
            for t in n..m {
                out[t] = bounds[(boxes[t].0 - i0) as usize];
            }
        } else {
            rest.extend(n..m);
        }
        n = m;
    }
    let mut lanes = [(0, 0); LANES];
    for chunk in rest.chunks(LANES) {
        for (lane, &t) in lanes.iter_mut().zip(chunk) {
            *lane = boxes[t];
        }
        let bounds = rotation.bounds(&lanes[..chunk.len()]);
        for (&t, &b) in chunk.iter().zip(&bounds) {
            out[t] = b;
        }
    }
    out
}

/// Boxes bounded between two looks at the deadline ([`bounds_until`]).
const DEADLINE_CHUNK: usize = 4096;

/// [`bounds_of`], [`DEADLINE_CHUNK`] boxes at a time, `None` once `deadline` has passed
/// between two chunks (one stage of a flat landscape's descent can hold millions of boxes).
/// The same bounds: a box's bound does not depend on the boxes bounded with it.
fn bounds_until(
    rotation: &RotationLevel,
    boxes: &[BoxIndex],
    deadline: Option<Instant>,
) -> Option<Vec<f64>> {
    if deadline.is_none() {
        return Some(bounds_of(rotation, boxes));
    }
    let mut out = Vec::with_capacity(boxes.len());
    for chunk in boxes.chunks(DEADLINE_CHUNK) {
        if crate::search::past(deadline) {
            return None;
        }
        out.extend(bounds_of(rotation, chunk));
    }
    Some(out)
}

/// What one rotation's descent did.
#[derive(Default)]
struct Descent {
    /// Lattice poses `(a, b)` left at level 0, in order.
    poses: Vec<(usize, usize)>,
    /// The least bound of `poses` (∞ without poses).
    least: f64,
    /// Per level of [`SHAPES`]: boxes bounded, terms summed, boxes pruned.
    per_level: Vec<[u64; 3]>,
    /// The poses evaluated (those not evaluated before), and the time that took.
    evaluations: Vec<(Pose2, Evaluation)>,
    seconds: f64,
    /// Where the deadline stopped the rotation's descent: the least bound of the boxes it left
    /// unsplit (0 where it had not bounded its top level yet: ψ ≥ 0).
    open: Option<f64>,
}

impl Descent {
    /// Nothing descended yet: no poses, every stage's counts 0.
    fn new() -> Descent {
        Descent {
            per_level: vec![[0; 3]; SHAPES.len()],
            least: f64::INFINITY,
            ..Descent::default()
        }
    }
}

/// Phase 3 at one rotation (its `landing`): the boxes of the top level kept at `threshold`,
/// split down to level 0.
/// Past `deadline` it stops (before a stage or within one, between chunks of its boxes) and
/// leaves no poses, its kept boxes open (`Descent::open`: the least of their bounds,
/// `top_bound` for the top level's); `descend_all` leaves the poses it has not evaluated by
/// the deadline open too.
fn descend(
    pooled: &PooledBounds,
    lattice: &Lattice,
    landing: &Landing,
    (top, top_bound): (Vec<BoxIndex>, f64),
    threshold: f64,
    deadline: Option<Instant>,
) -> Descent {
    let mut out = Descent::new();
    let mut kept = top;
    let mut least = top_bound;
    for (l, &shape) in SHAPES.iter().enumerate().skip(1) {
        if kept.is_empty() {
            break;
        }
        if crate::search::past(deadline) {
            out.open = Some(least);
            return out;
        }
        let boxes = children(lattice, SHAPES[l - 1], shape, &kept);
        let rotation = pooled.rotation(landing, l);
        // Interrupted within the stage: its boxes are open, bounded by their parents'.
        let Some(bounds) = bounds_until(&rotation, &boxes, deadline) else {
            out.open = Some(least);
            return out;
        };
        least = f64::INFINITY;
        kept = boxes
            .iter()
            .zip(&bounds)
            .filter(|(_, b)| **b <= threshold)
            .map(|(x, b)| {
                least = least.min(*b);
                *x
            })
            .collect();
        let pl = &mut out.per_level[l];
        pl[0] += boxes.len() as u64;
        pl[1] += (boxes.len() * rotation.terms_per_box()) as u64;
        pl[2] += (boxes.len() - kept.len()) as u64;
    }
    out.poses = kept
        .into_iter()
        .map(|(a, b)| (a as usize, b as usize))
        .collect();
    out.least = if out.poses.is_empty() {
        f64::INFINITY
    } else {
        least
    };
    out
}

/// Boxes kept per level of [`SHAPES`] by phase 2's beam from the top level (the top level's
/// bounds from phase 1), on maps too small to halve (larger maps seed the incumbent from
/// coarse-to-fine's modes instead, [`MODE_BEAM`]).
/// On the built-in pair (measured with one stage per box side) the optimum's box ranks
/// 27 000th of 462 000 at the top level, 2 300th at level 3 and 5th at level 2: the beam finds it only with wide upper levels (with
/// 4 096 top boxes the incumbent is 5.2 against the optimum's 4.18, and the descent at that
/// threshold takes minutes). A stage that only refines the blocks keeps as many boxes as the
/// stage before it.
pub const BEAM: [usize; SHAPES.len()] = [
    65536, 65536, 65536, 32768, 32768, 32768, 32768, 4096, 64, 16, 16,
];

/// The stage (index into [`SHAPES`]) the beams around coarse-to-fine's modes start from (boxes
/// of side 8, blocks of 4 cells) …
const MODE_LEVEL: usize = 7;
/// … with the boxes within this many coarse cells of a mode …
const MODE_CELLS: f64 = 2.0;
/// … and these widths from there down, the first the start stage's. Measured (`bnb_profile`,
/// 2026-12-18): on the development set's `e5-0.05/E5_01-E5_02` (`MAPS=a.yaml,b.yaml`) the
/// incumbent of ψ 4.4178 (the optimum 4.4152), where keeping every box of side 8 took 44 of the
/// search's 56 s for the same; on the scale benchmark's 200-cell pair (`SYNTHETIC=200`) 2.843
/// (the optimum 2.794), where a beam from 4 096 boxes of side 16 (then 1 024, 256, …) lost
/// the right mode to boxes of repeated rooms and ended on 4.29, and the search took 9.7 s
/// instead of 2 s. A beam per mode found the same incumbents but took 1.0 s against 0.8 s on
/// the Carpin robot0–robot1 pair (its landing cells computed per mode and stage).
const MODE_BEAM: [usize; SHAPES.len() - MODE_LEVEL] = [4096, 64, 16, 16];

/// A box of some level at rotation `k`, with its bound.
#[derive(Debug, Clone, Copy)]
struct Ranked {
    bound: f64,
    k: usize,
    at: BoxIndex,
}

/// The best `n` of `boxes` by bound (ties by rotation, row, column), in that order.
fn best_of(mut boxes: Vec<Ranked>, n: usize) -> Vec<Ranked> {
    let order = |x: &Ranked, y: &Ranked| {
        x.bound
            .total_cmp(&y.bound)
            .then((x.k, x.at.1, x.at.0).cmp(&(y.k, y.at.1, y.at.0)))
    };
    if boxes.len() > n && n > 0 {
        boxes.select_nth_unstable_by(n - 1, order);
        boxes.truncate(n);
    }
    boxes.truncate(n);
    boxes.sort_unstable_by(order);
    boxes
}

/// Phase 2's beam: from the boxes `start` of level index `level` (with their bounds), the
/// `widths[0]` of lowest bound, then level after level the `widths[n]` of lowest bound among
/// their children, at every level only boxes `at` of rotation `k` with
/// `allowed(k, at, level index)`; the lattice poses `(k, a, b)` it ends on.
fn beam(
    pooled: &PooledBounds,
    lattice: &Lattice,
    level: usize,
    start: &[Ranked],
    widths: &[usize],
    allowed: &(dyn Fn(usize, BoxIndex, usize) -> bool + Sync),
) -> Vec<(usize, usize, usize)> {
    let start = start
        .iter()
        .filter(|r| allowed(r.k, r.at, level))
        .copied()
        .collect();
    let mut kept = best_of(start, widths[0]);
    for (l, &width) in (level + 1..SHAPES.len()).zip(&widths[1..]) {
        kept.sort_unstable_by_key(|r| (r.k, r.at.1, r.at.0));
        let groups = by_rotation(kept.iter().map(|r| (r.k, r.at)));
        let next = bound_groups(pooled, l, &groups, width, |k, boxes| {
            let mut boxes = children(lattice, SHAPES[l - 1], SHAPES[l], boxes);
            boxes.retain(|&at| allowed(k, at, l));
            boxes
        });
        kept = best_of(next, width);
    }
    kept.iter()
        .map(|r| (r.k, r.at.0 as usize, r.at.1 as usize))
        .collect()
}

/// `(rotation, box)` pairs sorted by rotation, grouped: one list of boxes per rotation.
fn by_rotation(boxes: impl Iterator<Item = (usize, BoxIndex)>) -> Vec<(usize, Vec<BoxIndex>)> {
    let mut groups: Vec<(usize, Vec<BoxIndex>)> = Vec::new();
    for (k, at) in boxes {
        match groups.last_mut() {
            Some((g, list)) if *g == k => list.push(at),
            _ => groups.push((k, vec![at])),
        }
    }
    groups
}

/// The boxes `expand(k, boxes)` (group `k`'s) of level index `l` for every group, with their bounds (in
/// parallel over the groups, in group order): of each group's, the `keep` of lowest bound
/// ([`best_of`]; the best `keep` of all the groups are among them).
fn bound_groups(
    pooled: &PooledBounds,
    l: usize,
    groups: &[(usize, Vec<BoxIndex>)],
    keep: usize,
    expand: impl Fn(usize, &[BoxIndex]) -> Vec<BoxIndex> + Sync,
) -> Vec<Ranked> {
    groups
        .par_iter()
        .flat_map_iter(|(k, boxes)| {
            let boxes = expand(*k, boxes);
            let bounds = bounds_of(&pooled.rotation(&pooled.landing(*k), l), &boxes);
            let ranked = boxes
                .into_iter()
                .zip(bounds)
                .map(|(at, bound)| Ranked { bound, k: *k, at })
                .collect::<Vec<_>>();
            // The caller ranks them all: sorted here only when some are dropped.
            if ranked.len() > keep {
                best_of(ranked, keep)
            } else {
                ranked
            }
        })
        .collect()
}

/// The level-3 boxes around each of `modes` (coarse-to-fine's distinct coarse poses, with
/// their rotation steps): translations within [`MODE_CELLS`] coarse cells of `cell` cells
/// and rotations within one coarse step, by rotation.
fn around_modes(
    lattice: &Lattice,
    modes: &[(Pose2, f64)],
    coarse_cell: f64,
) -> Vec<(usize, Vec<BoxIndex>)> {
    let level = SHAPES[MODE_LEVEL];
    let side = (1u64 << level.level) as f64;
    let (ni, nj) = boxes_along(lattice, level);
    let res = lattice.space.resolution;
    let n = lattice.ntheta as i64;
    let mut pairs: Vec<(usize, BoxIndex)> = Vec::new();
    for (pose, step) in modes {
        let c = lattice.space.candidate(pose);
        let (a, b) = ((c[0] - lattice.x0) / res, (c[1] - lattice.y0) / res);
        let reach = MODE_CELLS * coarse_cell;
        let span = |x: f64, nb: i64| {
            let lo = ((x - reach) / side).floor().max(0.0) as i64;
            let hi = (((x + reach) / side).floor() as i64).min(nb - 1);
            lo..=hi
        };
        let dk = (step / lattice.dtheta).ceil() as i64;
        let k = lattice.nearest_rotation(c[2]);
        for kk in k - dk..=k + dk {
            let kk = if lattice.wraps() {
                kk.rem_euclid(n)
            } else {
                kk
            };
            if !(0..n).contains(&kk) {
                continue;
            }
            for j in span(b, nj) {
                for i in span(a, ni) {
                    pairs.push((kk as usize, (i, j)));
                }
            }
        }
    }
    pairs.sort_unstable_by_key(|&(k, (i, j))| (k, j, i));
    pairs.dedup();
    by_rotation(pairs.into_iter())
}

/// The bounds of the top-level boxes `all` at one rotation (its `landing`), and the terms
/// summed per box.
fn top_bounds(pooled: &PooledBounds, all: &[BoxIndex], landing: &Landing) -> (Vec<f64>, usize) {
    let rotation = pooled.rotation(landing, 0);
    (bounds_of(&rotation, all), rotation.terms_per_box())
}

/// Phase 3 at every rotation (in parallel, in rotation order): the top-level boxes `all` of
/// bound at most `threshold` (phase 1's bounds `top` where it ran, else computed here) split
/// down to level 0, and the poses left there evaluated unless `already` evaluated. A rotation
/// reached past `deadline` is left open whole ([`Descent::open`] 0: ψ ≥ 0), one whose descent
/// the deadline interrupts with its unsplit boxes open.
#[allow(clippy::too_many_arguments)]
fn descend_all(
    pooled: &PooledBounds,
    lattice: &Lattice,
    top: &[(Vec<f64>, usize)],
    all: &[BoxIndex],
    threshold: f64,
    already: &HashSet<(usize, usize, usize)>,
    trials: &Trials,
    deadline: Option<Instant>,
) -> Vec<Descent> {
    (0..lattice.ntheta)
        .into_par_iter()
        .map(|k| {
            if crate::search::past(deadline) {
                return Descent {
                    open: Some(0.0),
                    ..Descent::new()
                };
            }
            // The rotation's landing cells: for phase 1's bounds where they are not known yet,
            // else only if a box is kept.
            let mut landing = None;
            let own;
            let (bounds, terms) = match top.get(k) {
                Some((b, t)) => (b, *t),
                None => {
                    own = top_bounds(pooled, all, landing.insert(pooled.landing(k)));
                    (&own.0, own.1)
                }
            };
            let mut least = f64::INFINITY;
            let kept: Vec<BoxIndex> = all
                .iter()
                .zip(bounds)
                .filter(|(_, b)| **b <= threshold)
                .map(|(x, b)| {
                    least = least.min(*b);
                    *x
                })
                .collect();
            let mut d = if kept.is_empty() {
                Descent::new()
            } else {
                let landing = landing.get_or_insert_with(|| pooled.landing(k));
                descend(pooled, lattice, landing, (kept, least), threshold, deadline)
            };
            let pl = &mut d.per_level[0];
            pl[0] = all.len() as u64;
            pl[1] = (all.len() * terms) as u64;
            pl[2] = bounds.iter().filter(|b| **b > threshold).count() as u64;
            let t = Instant::now();
            // Past the deadline the poses not evaluated yet stay open, bounded by the least
            // bound of the rotation's poses (a flat landscape can leave millions of them; a
            // descent the deadline interrupted leaves none).
            for &(a, b) in &d.poses {
                if crate::search::past(deadline) {
                    d.open = Some(d.least);
                    break;
                }
                if !already.contains(&(k, a, b)) {
                    let pose = lattice.pose(k, a, b);
                    d.evaluations
                        .push((pose, trials.objective().evaluate(&pose)));
                }
            }
            d.seconds = t.elapsed().as_secs_f64();
            d
        })
        .collect()
}

/// The beam bounding the runner-up's ψ ([`far_beam`]) is phase 2's with its widths divided
/// by this (at least 4, or phase 2's width where that is less).
const FAR_BEAM_DIVISOR: usize = 16;

/// ψ of the poses a beam like phase 2's ends on when it keeps out of `near` (the incumbent's
/// neighbourhood: rotations near it and boxes wholly near it): `start` is the first beam's
/// start (boxes, level index, widths). The least of them bounds the runner-up's ψ from
/// above, as long as the incumbent is the winner. They only set the threshold: not recorded
/// (an observer does not see them, the result's evaluations do not count them;
/// [`Stats::runner_up_evaluations`] does), the descent evaluates again those within it.
fn far_beam(
    pooled: &PooledBounds,
    lattice: &Lattice,
    near: &Near,
    (start, level, widths): (&[Ranked], usize, &[usize]),
    trials: &Trials,
) -> Vec<f64> {
    let allowed = |k: usize, (i, j): BoxIndex, l: usize| {
        if !near.rotation_near(lattice.theta(k)) {
            return true;
        }
        let side = 1usize << SHAPES[l].level;
        let (a0, b0) = (i as usize * side, j as usize * side);
        let a1 = (a0 + side).min(lattice.nx) - 1;
        let b1 = (b0 + side).min(lattice.ny) - 1;
        !near.box_near(lattice, a0, a1, b0, b1)
    };
    beam(pooled, lattice, level, start, widths, &allowed)
        .par_iter()
        .map(|&(k, a, b)| lattice.pose(k, a, b))
        .filter(|pose| !near.pose_near(lattice, pose))
        .map(|pose| trials.objective().evaluate(&pose).psi)
        .collect()
}

#[cfg(test)]
thread_local! {
    /// Tests set this to narrow phase 2's beam on small maps to at most this many boxes per
    /// stage: incumbents worse than the optimum, to exercise the second descent.
    static DIVE_WIDTH_CAP: std::cell::Cell<usize> = const { std::cell::Cell::new(usize::MAX) };
}

/// The widest beam a test allows ([`DIVE_WIDTH_CAP`]); no limit outside tests.
fn dive_width_cap() -> usize {
    #[cfg(test)]
    return DIVE_WIDTH_CAP.with(|f| f.get());
    #[cfg(not(test))]
    usize::MAX
}

/// The tables of the pooled search for `fast` on `lattice`, or `None` when it has none
/// (not overlap-aware, or a class of positive weight missing from a map).
pub(super) fn tables<'a>(fast: &'a FastPsi, lattice: &'a Lattice) -> Option<PooledBounds<'a>> {
    PooledBounds::new(fast, lattice, &SHAPES)
}

/// The pooled search (see the module docs) with the tables of [`tables`].
pub(super) fn search(
    problem: &Problem,
    request: &SearchRequest,
    pooled: &PooledBounds,
    lattice: &Lattice,
    options: &Options,
    observer: Option<&mut dyn SearchObserver>,
) -> (SearchResult, Stats) {
    let t0 = Instant::now();
    let mut stats = Stats::empty(lattice);
    stats.per_level = vec![[0; 3]; SHAPES[0].level as usize + 1];
    stats.table_bytes = pooled.bytes();
    let (ni, nj) = boxes_along(lattice, SHAPES[0]);
    let all: Vec<BoxIndex> = (0..nj).flat_map(|j| (0..ni).map(move |i| (i, j))).collect();
    // Phase 2: the incumbent. Where the maps are large enough to be halved, from beams around
    // coarse-to-fine's distinct coarse modes: the top-level bounds rank boxes too loosely to
    // find the optimum alone (on the spurious scenario's pair the best pose of a beam from the
    // top level had ψ 5.51, the optimum 4.86), and a beam from the top level beside the modes'
    // gave the same incumbent on the development set's Carpin and E5 0.2 m pairs while taking
    // a fifth of the search's time. Phase 1 then runs inside the descent, rotation by rotation,
    // so that each rotation's landing cells are computed once. On maps too small to halve,
    // phase 1 runs first and the beam starts from its best boxes.
    let coarse = coarse_modes(problem, request, &ModeOptions::default());
    let mut top: Vec<(Vec<f64>, usize)> = Vec::new();
    let (mut dive_poses, start, start_level, widths) = if let Some(coarse) = coarse {
        let modes: Vec<(Pose2, f64)> = coarse
            .candidates
            .iter()
            .map(|c| (c.best.pose, c.step))
            .collect();
        let levels = coarse.pyramid.len() - 1;
        let groups = around_modes(lattice, &modes, (1u64 << levels) as f64);
        let start = bound_groups(
            pooled,
            MODE_LEVEL,
            &groups,
            usize::MAX,
            |_, boxes: &[BoxIndex]| boxes.to_vec(),
        );
        stats.coarse_scored = coarse.scored;
        let poses = beam(
            pooled,
            lattice,
            MODE_LEVEL,
            &start,
            &MODE_BEAM,
            &|_, _, _| true,
        );
        (poses, start, MODE_LEVEL, MODE_BEAM.to_vec())
    } else {
        // Phase 1: every top-level box at every rotation.
        top = (0..lattice.ntheta)
            .into_par_iter()
            .map(|k| top_bounds(pooled, &all, &pooled.landing(k)))
            .collect();
        let ranked: Vec<Ranked> = top
            .iter()
            .enumerate()
            .flat_map(|(k, (bounds, _))| {
                all.iter()
                    .zip(bounds)
                    .map(move |(&at, &bound)| Ranked { bound, k, at })
            })
            .collect();
        let widths: Vec<usize> = BEAM.iter().map(|&w| w.min(dive_width_cap())).collect();
        let poses = beam(pooled, lattice, 0, &ranked, &widths, &|_, _, _| true);
        (poses, ranked, 0, widths)
    };
    // Each pose once (a beam's boxes may meet), in lattice order.
    dive_poses.sort_unstable();
    dive_poses.dedup();
    stats.bound_seconds = t0.elapsed().as_secs_f64();
    // Unobserved, the poses are ranked by ψ alone (the same ψ, [`Trials`]), and the winner,
    // the runner-up and the refined pose are evaluated whole at the end; an observer sees
    // every pose's ω and overlap.
    let fast = problem
        .objective
        .as_fast_psi()
        .expect("pooled tables come from a fast ψ");
    let trials = Trials::new(problem.objective, fast, observer.is_some());
    let mut evaluator = Evaluator::new(trials.objective(), usize::MAX, observer);
    let t_leaf = Instant::now();
    let mut evaluated: Vec<(Pose2, Evaluation)> = dive_poses
        .par_iter()
        .map(|&(k, a, b)| {
            let pose = lattice.pose(k, a, b);
            (pose, trials.objective().evaluate(&pose))
        })
        .collect();
    for &(pose, e) in &evaluated {
        evaluator.record(pose, e);
    }
    let incumbent = *evaluator.best().expect("a dive evaluates a pose");
    stats.leaf_seconds = t_leaf.elapsed().as_secs_f64();
    // The far beam is bounding work: timed with the descent.
    let t_descent = Instant::now();
    // The threshold of phase 3: the incumbent's ψ, and with the runner-up wanted the lesser of
    // its ψ plus the margin cap and the ψ of a pose far from it ([`far_beam`]). Every pose far
    // from the winner with ψ up to the runner-up's is then evaluated, as long as the winner is
    // the incumbent; where phase 3 finds a better pose it runs again at that ψ plus the cap.
    let capped = incumbent.evaluation.psi + options.margin_cap;
    let threshold = if options.runner_up {
        let near = Near::new(lattice, &incumbent.pose, options);
        let narrow: Vec<usize> = widths
            .iter()
            .map(|&w| (w / FAR_BEAM_DIVISOR).max(w.min(4)))
            .collect();
        let far = far_beam(
            pooled,
            lattice,
            &near,
            (&start, start_level, &narrow),
            &trials,
        );
        stats.runner_up_evaluations = far.len();
        match far.into_iter().min_by(f64::total_cmp) {
            Some(psi) if psi >= incumbent.evaluation.psi => psi.min(capped),
            _ => capped,
        }
    } else {
        incumbent.evaluation.psi
    };
    stats.threshold = threshold;
    // Phase 3: every box within the threshold, down to level 0 (with phase 1's bounds of the
    // rotation where phase 1 has not run).
    let mut already: HashSet<(usize, usize, usize)> = dive_poses.iter().copied().collect();
    let deadline = request.deadline;
    let mut descents = descend_all(
        pooled, lattice, &top, &all, threshold, &already, &trials, deadline,
    );
    let better = descents
        .iter()
        .flat_map(|d| &d.evaluations)
        .map(|(_, e)| e.psi)
        .filter(|&psi| psi < incumbent.evaluation.psi)
        .min_by(f64::total_cmp);
    let interrupted = descents.iter().any(|d| d.open.is_some());
    if let Some(psi) = better.filter(|_| threshold < capped && !interrupted) {
        for (k, d) in descents.iter().enumerate() {
            already.extend(d.poses.iter().map(|&(a, b)| (k, a, b)));
        }
        let again = psi + options.margin_cap;
        stats.second_descent = true;
        descents.extend(descend_all(
            pooled, lattice, &top, &all, again, &already, &trials, deadline,
        ));
    }
    // Where the deadline stopped a descent: the least bound left open.
    let open = descents
        .iter()
        .filter_map(|d| d.open)
        .min_by(f64::total_cmp);
    stats.leaf_evaluations = evaluated.len();
    for d in descents {
        stats.leaf_seconds += d.seconds;
        for (l, shape) in SHAPES.iter().enumerate() {
            let s = &mut stats.per_level[shape.level as usize];
            for (total, add) in s.iter_mut().zip(d.per_level[l]) {
                *total += add;
            }
        }
        for &(pose, e) in &d.evaluations {
            evaluator.record(pose, e);
        }
        stats.leaf_evaluations += d.evaluations.len();
        evaluated.extend(d.evaluations);
    }
    stats.bound_evaluations = stats.per_level.iter().map(|l| l[0]).sum();
    stats.bound_terms = stats.per_level.iter().map(|l| l[1]).sum();
    stats.bound_seconds += t_descent.elapsed().as_secs_f64();
    let win = *evaluator.best().expect("the incumbent was evaluated");
    stats.lattice_best = Some(trials.whole(win));
    // The runner-up: the best evaluated pose far from the winner.
    let mut margin = None;
    if options.runner_up {
        let near = Near::new(lattice, &win.pose, options);
        let cap = win.evaluation.psi + options.margin_cap;
        stats.runner_up = evaluated
            .iter()
            .filter(|(pose, e)| e.psi <= cap && !near.pose_near(lattice, pose))
            .min_by(|x, y| x.1.psi.total_cmp(&y.1.psi))
            .map(|&(pose, evaluation)| trials.whole(Scored { pose, evaluation }));
        margin = Some(stats.runner_up.map_or(options.margin_cap, |r| {
            (r.evaluation.psi - win.evaluation.psi).min(options.margin_cap)
        }));
    }
    if options.refine {
        let before = evaluator.used();
        refine(&mut evaluator, lattice, &win);
        stats.refine_evaluations = evaluator.used() - before;
    }
    let mut result = evaluator.finish(margin).expect("poses were evaluated");
    result.best = trials.whole(result.best);
    if let Some(open) = open {
        // Stopped at the deadline: the lattice optimum lies between the least open bound and
        // the lattice winner's ψ.
        let gap = (win.evaluation.psi - open).max(0.0);
        result.unfinished = Some(Unfinished::at_deadline(Some(gap)));
        stats.exact = false;
        stats.open_bound = Some(open.min(win.evaluation.psi));
    }
    (result, stats)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metric::DistanceKind;
    use crate::search::SearchSpace;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The runner-up margin is the node search's whether the descent's threshold came from
    /// a pose far from the incumbent or the incumbent was not the winner (a second descent),
    /// and both paths are taken.
    #[test]
    fn far_threshold_and_second_descent_keep_the_margin() {
        use crate::search::branch_and_bound::{Options, run_with_stats};
        let (mut lowered, mut again) = (0, 0);
        for (seed, shift, theta) in [
            (31, [0.2, -0.1], 0.7),
            (32, [-0.4, 0.3], -2.2),
            (33, [0.1, 0.5], 2.9),
            (34, [0.0, 0.0], 0.0),
        ] {
            let (m1, m2, truth) = crate::search::testing::rotated_views(30, seed, shift, theta);
            let case = crate::search::cases::PairCase { m1, m2, truth };
            let fast = FastPsi::build(&case.m1, &case.m2, DistanceKind::Euclidean, 6.0, Some(3.0))
                .unwrap();
            let (problem, request) = (case.problem(&fast), case.request(2000, 0));
            for margin_cap in [0.5, 2.0] {
                let pooled = Options {
                    margin_cap,
                    ..Options::default()
                };
                let node = Options {
                    pooled_bounds: false,
                    ..pooled
                };
                let (b, _) = run_with_stats(&problem, &request, &node, None);
                for cap in [usize::MAX, 64, 16, 4, 2, 1] {
                    DIVE_WIDTH_CAP.with(|f| f.set(cap));
                    let (a, sa) = run_with_stats(&problem, &request, &pooled, None);
                    DIVE_WIDTH_CAP.with(|f| f.set(usize::MAX));
                    let best = sa.lattice_best.unwrap().evaluation.psi;
                    lowered += usize::from(sa.threshold < best + margin_cap - 1e-9);
                    again += usize::from(sa.second_descent);
                    let (ma, mb) = (a.runner_up_margin.unwrap(), b.runner_up_margin.unwrap());
                    assert!(
                        (ma - mb).abs() < 1e-12,
                        "seed {seed} cap {margin_cap} dive cap {cap}: {ma} vs {mb}"
                    );
                    assert_eq!(a.best.evaluation.psi, b.best.evaluation.psi, "seed {seed}");
                }
            }
        }
        assert!(lowered > 0 && again > 0, "lowered {lowered}, again {again}");
    }

    /// Bounding boxes together (runs as neighbouring lanes, the rest in chunks) gives each box
    /// the bound it has alone; bounding them chunk by chunk up to a deadline gives the same
    /// bounds, or none once the deadline has passed.
    #[test]
    fn boxes_bounded_together_get_their_own_bounds() {
        let (m1, m2) = crate::search::testing::views_of_rooms();
        let fast = FastPsi::build(&m1, &m2, DistanceKind::Euclidean, 4.0, Some(2.0)).unwrap();
        let lattice = Lattice::new(&SearchSpace::for_maps(&m1, &m2), &m1, &m2);
        let pooled = tables(&fast, &lattice).expect("overlap-aware");
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut runs = 0;
        for l in [3, 4, 5] {
            let (ni, nj) = boxes_along(&lattice, SHAPES[l]);
            for _ in 0..6 {
                let k = rng.random_range(0..lattice.ntheta);
                let rotation = pooled.rotation(&pooled.landing(k), l);
                let mut boxes: Vec<BoxIndex> = (0..nj)
                    .flat_map(|j| (0..ni).map(move |i| (i, j)))
                    .filter(|_| rng.random_bool(0.6))
                    .collect();
                boxes.sort_unstable_by_key(|&(i, j)| (j, i));
                runs += boxes
                    .windows(RUN)
                    .filter(|w| w[RUN - 1].0 - w[0].0 < 8)
                    .count();
                let together = bounds_of(&rotation, &boxes);
                for (b, &bound) in boxes.iter().zip(&together) {
                    assert_eq!(bound, rotation.bounds(&[*b])[0], "level {l} box {b:?}");
                }
                // With a deadline: the same bounds before it, none after it.
                let later = Instant::now() + std::time::Duration::from_secs(3600);
                assert_eq!(bounds_until(&rotation, &boxes, Some(later)), Some(together));
                assert_eq!(bounds_until(&rotation, &boxes, Some(Instant::now())), None);
            }
        }
        assert!(runs > 20, "the runs' path was taken {runs} times");
    }
}
