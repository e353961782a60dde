//! Merging problems with a known answer, for the strategies' tests and benchmarks: two
//! partial views of one map, the second seen from a moved frame, and the pose that undoes the
//! move.
//!
//! [`views`] cuts two windows out of a synthetic world ([`crate::synthetic::rooms`]) and moves
//! the second; [`moved_view`] moves any grid (a window, or a whole real map) into a frame whose
//! pose is known, keeping every known cell; rotations are taken about a centre
//! ([`rotation_about`]) so that a rotation anywhere on the circle keeps the copy on a grid of
//! about the same size. [`STANDARD`] lists the cases the strategies' unit tests share,
//! [`paper_size_pair`] the 200 × 200 pair of the benchmarks, [`real_case`] the real ones, and
//! [`success_rate`] measures a strategy on them.

use super::{Problem, SearchRequest, SearchResult, SearchSpace};
use crate::geometry::Pose2;
use crate::grid::BeliefGrid;
use crate::metric::{DistanceKind, FastPsi, Objective};
use crate::synthetic::{keep_window, moved_copy, padded};
use std::ops::Range;

/// Two maps and the true pose of map 2 in map 1.
#[derive(Debug, Clone, PartialEq)]
pub struct PairCase {
    /// Map 1, the reference frame.
    pub m1: BeliefGrid,
    /// Map 2, the moved view.
    pub m2: BeliefGrid,
    /// The true pose of map 2's frame in map 1's frame.
    pub truth: Pose2,
}

impl PairCase {
    /// The search space of the pair ([`SearchSpace::for_maps`]).
    pub fn space(&self) -> SearchSpace {
        SearchSpace::for_maps(&self.m1, &self.m2)
    }

    /// The problem of placing map 2 in map 1 by `objective`.
    pub fn problem<'a>(&'a self, objective: &'a dyn Objective) -> Problem<'a> {
        Problem {
            m1: &self.m1,
            m2: &self.m2,
            objective,
        }
    }

    /// A request over the pair's whole space ([`PairCase::space`]).
    pub fn request(&self, budget: usize, seed: u64) -> SearchRequest {
        SearchRequest {
            space: self.space(),
            budget,
            seed,
            deadline: None,
        }
    }

    /// The fast evaluator of the paper's ψ for the pair (Euclidean distances, the crate's
    /// default).
    pub fn objective(&self) -> FastPsi {
        self.truncated_objective(f32::INFINITY)
    }

    /// The fast evaluator of truncated ψ, per-cell distances capped at `cap` cells
    /// ([`crate::metric::DEFAULT_TRUNCATION_CELLS`] is what `mapmerge bench` minimises).
    pub fn truncated_objective(&self, cap: f32) -> FastPsi {
        FastPsi::truncated(&self.m1, &self.m2, DistanceKind::Euclidean, cap)
            .expect("cases are built from valid, non-empty maps of one resolution")
    }

    /// How much the two views share: the cells known in both maps at the true pose, as a
    /// fraction of the union of the known cells (`shared / (known₁ + known₂ − shared)`).
    pub fn overlap_fraction(&self) -> f64 {
        let shared = self.objective().evaluate(&self.truth).overlap as f64;
        let union = (self.m1.counts().known() + self.m2.counts().known()) as f64 - shared;
        shared / union.max(1.0)
    }

    /// Whether `found` is within `cells` cells and `degrees` degrees of the truth
    /// ([`SearchSpace::pose_error`] in this case's space).
    pub fn is_recovered(&self, found: &Pose2, cells: f64, degrees: f64) -> bool {
        self.space().is_near(found, &self.truth, cells, degrees)
    }
}

/// The pose that rotates the plane by `theta` about `centre` and then shifts it by `shift`
/// (metres): `p ↦ R(θ)(p − centre) + centre + shift`.
pub fn rotation_about(centre: [f64; 2], theta: f64, shift: [f64; 2]) -> Pose2 {
    let r = Pose2::new(0.0, 0.0, theta).rotate(centre);
    Pose2::new(
        centre[0] - r[0] + shift[0],
        centre[1] - r[1] + shift[1],
        theta,
    )
}

/// The centre (metres) of the bounding box of `grid`'s known cells (of the whole grid if it
/// has none).
pub fn known_centre(grid: &BeliefGrid) -> [f64; 2] {
    let (lo, hi) = super::known_box(grid);
    [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0]
}

/// `grid` seen from a frame C whose pose in `grid`'s frame is `truth`, cropped to its known
/// cells: the pose of the result in `grid` is `truth`. The copy is padded first so that no
/// known cell is lost, whatever the rotation.
pub fn moved_view(grid: &BeliefGrid, truth: &Pose2) -> BeliefGrid {
    let (lo, hi) = super::known_box(grid);
    let inv = truth.inverse();
    let (mut a, mut b) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for x in [lo[0], hi[0]] {
        for y in [lo[1], hi[1]] {
            let q = inv.apply([x, y]);
            for k in 0..2 {
                a[k] = a[k].min(q[k]);
                b[k] = b[k].max(q[k]);
            }
        }
    }
    let o = grid.origin();
    let e = grid.extent();
    let res = grid.resolution();
    let need = [
        o[0] - a[0],
        o[1] - a[1],
        b[0] - o[0] - e[0],
        b[1] - o[1] - e[1],
    ]
    .into_iter()
    .fold(0.0f64, f64::max);
    let margin = (need / res).ceil() as usize + 2;
    moved_copy(&padded(grid, margin), truth)
        .crop_to_known(0)
        .expect("a moved copy of a grid with known cells has known cells")
}

/// Two partial views of `world`: map 1 keeps the cells of `window1` (in the world's frame),
/// map 2 those of `window2`, seen from a frame rotated by `theta` about the world's centre and
/// shifted by `shift_cells` (cells). A window is `[i0, j0, i1, j1]`, columns `i0..i1` and
/// rows `j0..j1` of the world.
pub fn views(
    world: &BeliefGrid,
    window1: [usize; 4],
    window2: [usize; 4],
    theta: f64,
    shift_cells: [f64; 2],
) -> PairCase {
    let res = world.resolution();
    let [a0, b0, a1, b1] = window1;
    let m1 = keep_window(world, a0, b0, a1, b1)
        .crop_to_known(0)
        .expect("the window of map 1 holds known cells");
    let [c0, d0, c1, d1] = window2;
    let view2 = keep_window(world, c0, d0, c1, d1);
    let o = world.origin();
    let e = world.extent();
    let centre = [o[0] + e[0] / 2.0, o[1] + e[1] / 2.0];
    let truth = rotation_about(centre, theta, [shift_cells[0] * res, shift_cells[1] * res]);
    PairCase {
        m2: moved_view(&view2, &truth),
        m1,
        truth,
    }
}

/// One of the standard synthetic cases: a [`crate::synthetic::rooms`] world and two views.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Standard {
    /// The world's side, cells (5 cm each).
    pub size: usize,
    /// The world's seed.
    pub seed: u64,
    /// The rotation of map 2's frame, degrees.
    pub degrees: f64,
    /// The shift of map 2's frame, cells.
    pub shift_cells: [f64; 2],
    /// Map 1's window `[i0, j0, i1, j1]`.
    pub window1: [usize; 4],
    /// Map 2's window.
    pub window2: [usize; 4],
}

impl Standard {
    /// The case.
    pub fn build(&self) -> PairCase {
        let world = crate::synthetic::rooms(self.size, self.size, 0.05, self.seed);
        views(
            &world,
            self.window1,
            self.window2,
            self.degrees.to_radians(),
            self.shift_cells,
        )
    }
}

/// The four standard synthetic cases of the strategies' tests, on 80 × 80-cell (4 m × 4 m)
/// worlds: rotations in all four quadrants, shifts of a few cells, 36–68 % of the union of
/// the known cells shared ([`PairCase::overlap_fraction`]).
///
/// In each, map 2 is a view inside map 1 (a smaller partial map merged into a larger one):
/// that is where ψ's global optimum lies at the truth, checked by a brute-force sweep of the
/// whole space at 2 cells × 3° (within 1.6 cells and the lattice's rotation step). ψ does
/// *not* have its optimum near the truth for every partial view: it favours overlap, and when
/// map 2 also holds known cells that map 1 lacks — two bands sharing 70 % of their union, a
/// view sticking out of a corner of map 1 — the optimum can lie 8–30 cells and up to 180°
/// away; see the module tests.
pub const STANDARD: [Standard; 4] = [
    Standard {
        size: 80,
        seed: 101,
        degrees: 37.0,
        shift_cells: [5.0, -3.0],
        window1: [0, 0, 80, 80],
        window2: [16, 0, 48, 80],
    },
    Standard {
        size: 80,
        seed: 102,
        degrees: 143.0,
        shift_cells: [-4.0, 6.0],
        window1: [0, 0, 80, 80],
        window2: [16, 16, 64, 64],
    },
    Standard {
        size: 80,
        seed: 103,
        degrees: 251.0,
        shift_cells: [8.0, 2.0],
        window1: [0, 0, 80, 80],
        window2: [8, 6, 72, 74],
    },
    Standard {
        size: 80,
        seed: 104,
        degrees: 320.0,
        shift_cells: [-6.0, -5.0],
        window1: [0, 0, 80, 80],
        window2: [10, 8, 66, 64],
    },
];

/// Standard case `i` (modulo 4) of [`STANDARD`].
pub fn standard(i: usize) -> PairCase {
    STANDARD[i % STANDARD.len()].build()
}

/// The 200 × 200-cell pair of the benchmarks (the paper's map size, 5 cm cells): map 1 a
/// whole [`crate::synthetic::rooms`] world, map 2 a view of 110 × 140 cells inside it (39 % of
/// the union shared), rotated by 143° and shifted by (12, −7) cells.
pub fn paper_size_pair() -> PairCase {
    let world = crate::synthetic::rooms(200, 200, 0.05, 42);
    views(
        &world,
        [0, 0, 200, 200],
        [40, 30, 150, 170],
        143f64.to_radians(),
        [12.0, -7.0],
    )
}

/// How the four real runs `robot0` … `robot3` of `../shared/data/real/carpin` sit in their
/// "common" frame: run k's pose in run 0's frame is a rotation by `degrees` about `pivot`
/// (metres, the centre of the pair's known cells) followed by a shift of `shift` metres.
/// Measured by maximising ω (agreement) over a 0.5-cell × 0.25° grid around the identity
/// (good to about a cell and 0.25°); truncated ψ (cap 6 cells) has its optimum at the same
/// place, the paper's ψ within 1 cell and 0.75°. The runs are 2.5–9 cells and 0.75–2° apart, more than the success tolerance,
/// so real-map truths must include this.
pub const REAL_ALIGNMENT: [([f64; 2], [f64; 2], f64); 4] = [
    ([0.0, 0.0], [0.0, 0.0], 0.0),
    ([22.0, 14.3], [0.0, 0.25], 1.5),
    ([22.4, 13.7], [-0.45, 0.8], 2.0),
    ([22.05, 15.5], [0.25, -0.75], -0.75),
];

/// The pose of real run `k` (0–3) in run 0's frame ([`REAL_ALIGNMENT`]).
pub fn real_alignment(k: usize) -> Pose2 {
    let (pivot, shift, degrees) = REAL_ALIGNMENT[k.min(3)];
    rotation_about(pivot, degrees.to_radians(), shift)
}

/// A real case: run `a` of `runs` (the grids of `robot0` … `robot3`) against a copy of run
/// `b` moved by a rotation of `theta` about the centre of its known cells and a shift of
/// `shift` metres. The truth is that move composed with the runs' alignment
/// ([`real_alignment`]).
pub fn real_case(runs: &[BeliefGrid], a: usize, b: usize, theta: f64, shift: [f64; 2]) -> PairCase {
    let src = &runs[b];
    let moved = rotation_about(known_centre(src), theta, shift);
    let b_in_a = real_alignment(a).inverse().compose(&real_alignment(b));
    PairCase {
        m1: runs[a].clone(),
        m2: moved_view(src, &moved),
        truth: b_in_a.compose(&moved),
    }
}

/// A success is a result within this many cells of the truth, measured where map 2's pivot
/// lands ([`SearchSpace::pose_error`]): 2 cells and 1°.
pub const SUCCESS_CELLS: f64 = 2.0;
/// A success is also within this many degrees of the truth.
pub const SUCCESS_DEGREES: f64 = 1.0;

/// The fraction of the runs of `run` on `cases` that recover the truth within
/// [`SUCCESS_CELLS`] and [`SUCCESS_DEGREES`] at `budget` evaluations: seed `k` of `seeds`
/// runs on case `k mod cases.len()`. Runs go in parallel; the rate does not depend on the
/// thread count. Also returns the successes per case.
pub fn success_rate<F>(
    cases: &[PairCase],
    seeds: Range<u64>,
    budget: usize,
    run: F,
) -> (f64, Vec<usize>)
where
    F: Fn(&Problem, &SearchRequest) -> SearchResult + Sync,
{
    success_rate_with(cases, f32::INFINITY, seeds, budget, run)
}

/// [`success_rate`] minimising truncated ψ (per-cell distances capped at `cap` cells;
/// `f32::INFINITY` is the paper's ψ).
pub fn success_rate_with<F>(
    cases: &[PairCase],
    cap: f32,
    seeds: Range<u64>,
    budget: usize,
    run: F,
) -> (f64, Vec<usize>)
where
    F: Fn(&Problem, &SearchRequest) -> SearchResult + Sync,
{
    use rayon::prelude::*;
    if cases.is_empty() {
        return (0.0, Vec::new());
    }
    let objectives: Vec<FastPsi> = cases.iter().map(|c| c.truncated_objective(cap)).collect();
    let n = seeds.end.saturating_sub(seeds.start);
    let hits: Vec<usize> = seeds
        .into_par_iter()
        .map(|seed| {
            let i = (seed % cases.len() as u64) as usize;
            let case = &cases[i];
            let problem = case.problem(&objectives[i]);
            let request = case.request(budget, seed);
            let r = run(&problem, &request);
            if case.is_recovered(&r.best.pose, SUCCESS_CELLS, SUCCESS_DEGREES) {
                i
            } else {
                usize::MAX
            }
        })
        .collect();
    let mut per_case = vec![0; cases.len()];
    for i in hits.iter().filter(|&&i| i != usize::MAX) {
        per_case[*i] += 1;
    }
    let total: usize = per_case.iter().sum();
    (total as f64 / n.max(1) as f64, per_case)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::rooms;

    #[test]
    fn the_truth_is_where_psi_vanishes_on_a_full_copy() {
        let world = rooms(60, 50, 0.05, 4);
        let truth = rotation_about(known_centre(&world), 2.5, [0.3, -0.1]);
        let m2 = moved_view(&world, &truth);
        // Nothing lost: the copy holds as many known cells as the original (up to the
        // nearest-cell resampling of a rotation).
        let (k1, k2) = (world.counts().known(), m2.counts().known());
        assert!(
            (k1 as f64 - k2 as f64).abs() < 0.03 * k1 as f64,
            "{k1} vs {k2}"
        );
        let case = PairCase {
            m1: world,
            m2,
            truth,
        };
        let o = case.objective();
        let at_truth = o.evaluate(&truth).psi;
        let off = o
            .evaluate(&Pose2::new(truth.x + 0.15, truth.y, truth.theta))
            .psi;
        assert!(at_truth < 0.5 && off > at_truth + 0.5, "{at_truth} {off}");
    }

    #[test]
    fn overlap_of_the_standard_cases() {
        let expected = [0.40, 0.36, 0.68, 0.49];
        for (i, e) in expected.into_iter().enumerate() {
            let case = standard(i);
            let f = case.overlap_fraction();
            assert!((f - e).abs() < 0.04, "case {i}: {f}");
            assert!(case.is_recovered(&case.truth, 0.0, 0.0));
        }
    }

    #[test]
    fn psi_favours_overlap_over_the_truth_for_half_shared_bands() {
        // What the standard cases avoid (noted for the metric): two bands of an 80 × 80
        // world sharing 40 % of the union. Sliding map 2 over map 1 by 24 cells at the true
        // rotation gives a much lower ψ than the truth, although ω drops.
        let world = rooms(80, 80, 0.05, 101);
        let case = views(&world, [0, 0, 56, 80], [24, 0, 80, 80], 0.6, [5.0, -3.0]);
        let space = case.space();
        let c = space.candidate(&case.truth);
        let o = case.objective();
        let at_truth = o.evaluate(&case.truth);
        let slid = o.evaluate(&space.pose(c[0] - 24.0 * 0.05, c[1], c[2]));
        assert!(slid.psi < 0.7 * at_truth.psi, "{slid:?} vs {at_truth:?}");
        assert!(slid.omega < at_truth.omega);
    }
}
