//! `brute-force`: every pose of a lattice over the search space, the deterministic baseline
//! of the paper's Table 1 (section 4.2: "a deterministic brute force algorithm which tries
//! all the possible transformations"; 1 cell × 1 cell × 4°, 14.4 M poses for 200 × 200 maps,
//! about three hours in 2004).
//!
//! **The lattice.** `cx = x₀ + i·Δx`, `cy = y₀ + j·Δy`, `θ = θ₀ + k·Δθ` over the
//! [`SearchSpace`] box (both ends of x and y included; θ over `[θ₀, θ₀ + 2π)` when the box
//! spans the circle, both ends otherwise), with `Δx = Δy = step_cells · resolution` and
//! `Δθ = step_degrees`. Poses are visited θ-major, then rows, then columns.
//!
//! **The budget.** With the default options the whole lattice is evaluated and
//! `request.budget` is ignored: the paper's brute force is defined by its lattice, not by a
//! budget (its footnote 3). With [`Options::fit_budget`] both steps are coarsened by a common
//! factor until the lattice fits the budget, which makes brute force comparable with the
//! other strategies at equal budget.
//!
//! **Parallelism.** Chunks of consecutive lattice poses are evaluated in parallel (rayon) and
//! then recorded through the [`Evaluator`] in lattice order, so the observer, the trace and
//! the winner (the first lattice pose of least ψ) do not depend on the thread count. Only one
//! chunk of evaluations is held in memory at a time.

use super::{Evaluator, Problem, SearchObserver, SearchRequest, SearchResult, SearchSpace};
use crate::geometry::Pose2;
use crate::metric::{Evaluation, Objective};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Poses evaluated in parallel before they are recorded in order.
const CHUNK: usize = 1 << 14;

/// The lattice of the brute-force search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Options {
    /// Translation step, cells of map 1 (paper: 1).
    pub step_cells: f64,
    /// Rotation step, degrees (paper: 4).
    pub step_degrees: f64,
    /// Coarsen both steps by a common factor until the lattice has at most
    /// `request.budget` poses (default false: the paper's lattice, whatever the budget).
    pub fit_budget: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            step_cells: 1.0,
            step_degrees: 4.0,
            fit_budget: false,
        }
    }
}

/// The brute-force lattice over a search space (steps of given size from the box's corner);
/// see the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepLattice {
    space: SearchSpace,
    step: [f64; 3],
    n: [usize; 3],
}

impl StepLattice {
    /// The lattice of `space` with translation step `step_cells` cells and rotation step
    /// `step_degrees` degrees (steps below 1e-6 of a cell or a degree are raised to that).
    pub fn new(space: &SearchSpace, step_cells: f64, step_degrees: f64) -> StepLattice {
        let sx = step_cells.max(1e-6) * space.resolution;
        let st = step_degrees.max(1e-6).to_radians();
        let count = |span: f64, step: f64| (span.max(0.0) / step + 1e-9).floor() as usize + 1;
        let span_t = space.theta[1] - space.theta[0];
        let nt = if span_t >= 2.0 * PI - 1e-9 {
            ((2.0 * PI) / st - 1e-9).ceil().max(1.0) as usize
        } else {
            count(span_t, st)
        };
        StepLattice {
            space: *space,
            step: [sx, sx, st],
            n: [
                count(space.x[1] - space.x[0], sx),
                count(space.y[1] - space.y[0], sx),
                nt,
            ],
        }
    }

    /// The lattice of `options` for `space`, coarsened to at most `budget` poses when
    /// `options.fit_budget` is set.
    pub fn of_options(space: &SearchSpace, options: &Options, budget: usize) -> StepLattice {
        let at = |f: f64| StepLattice::new(space, options.step_cells * f, options.step_degrees * f);
        let full = at(1.0);
        if !options.fit_budget || full.len() <= budget.max(1) {
            return full;
        }
        // The size falls (weakly) as the factor grows: bisect on the factor.
        let (mut lo, mut hi) = (1.0f64, 2.0f64);
        while at(hi).len() > budget.max(1) && hi < 1e12 {
            lo = hi;
            hi *= 2.0;
        }
        for _ in 0..60 {
            let mid = (lo + hi) / 2.0;
            if at(mid).len() > budget.max(1) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        at(hi)
    }

    /// Number of poses along x, y and θ.
    pub fn shape(&self) -> [usize; 3] {
        self.n
    }

    /// The steps along x and y (metres) and θ (radians).
    pub fn steps(&self) -> [f64; 3] {
        self.step
    }

    /// Number of poses.
    pub fn len(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    /// Whether the lattice has no pose (never: every axis has at least one).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The lattice indices `(i, j, k)` of pose number `index` (θ-major, then rows).
    pub fn indices(&self, index: usize) -> [usize; 3] {
        let [nx, ny, _] = self.n;
        [index % nx, (index / nx) % ny, index / (nx * ny)]
    }

    /// The candidate `(cx, cy, θ)` at lattice indices `(i, j, k)`.
    pub fn candidate(&self, ijk: [usize; 3]) -> [f64; 3] {
        let s = &self.space;
        [
            s.x[0] + ijk[0] as f64 * self.step[0],
            s.y[0] + ijk[1] as f64 * self.step[1],
            s.theta[0] + ijk[2] as f64 * self.step[2],
        ]
    }

    /// Pose number `index` (θ wrapped to (−π, π]).
    pub fn pose(&self, index: usize) -> Pose2 {
        let c = self.candidate(self.indices(index));
        self.space.pose(c[0], c[1], c[2]).normalized()
    }
}

/// Runs brute force over the lattice of `options` (see the module docs for the budget).
///
/// # Example
///
/// Map 2 is a partial view of map 1 moved by 37° and a few cells. The paper's lattice (1 cell
/// × 4°) over a box of 20 × 20 cells and 40° around a guess: 21 × 21 × 11 poses.
///
/// ```
/// use mapmerge::metric::{DistanceKind, FastPsi};
/// use mapmerge::search::{Problem, SearchRequest, SearchSpace, brute_force};
/// # let case = mapmerge::search::cases::standard(0); // an 80 × 80-cell pair, 37° apart
/// # let (m1, m2, truth) = (&case.m1, &case.m2, case.truth);
/// # let t = case.space().candidate(&truth);
/// # let guess = [t[0] + 0.12, t[1] - 0.08, t[2] + 5f64.to_radians()];
///
/// let objective = FastPsi::new(m1, m2, DistanceKind::Euclidean)?; // the paper's ψ
/// let problem = Problem { m1, m2, objective: &objective };
/// // Within 0.5 m and 20° of a guess (cx, cy, θ): where map 2's centre lands, its rotation.
/// let [cx, cy, theta] = guess;
/// let (d, a) = (0.5, 20f64.to_radians());
/// let space = SearchSpace {
///     x: [cx - d, cx + d],
///     y: [cy - d, cy + d],
///     theta: [theta - a, theta + a],
///     ..SearchSpace::for_maps(m1, m2)
/// };
/// // The budget is ignored: the lattice is the search.
/// let request = SearchRequest::new(space, 0, 0);
/// let result = brute_force::run(&problem, &request, &brute_force::Options::default(), None);
/// assert_eq!(result.evaluations, 21 * 21 * 11);
/// // As close as the lattice allows: within 2 cells, and half a 4° step.
/// assert!(space.is_near(&result.best.pose, &truth, 2.0, 2.0));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn run(
    problem: &Problem,
    request: &SearchRequest,
    options: &Options,
    observer: Option<&mut dyn SearchObserver>,
) -> SearchResult {
    let lattice = StepLattice::of_options(&request.space, options, request.budget);
    let objective: &dyn Objective = problem.objective;
    let mut eval = Evaluator::new(objective, lattice.len(), observer).until(request.deadline);
    let mut start = 0;
    // Chunk by chunk until the lattice is done or the deadline has passed.
    while start < lattice.len() && eval.remaining() > 0 {
        let end = (start + CHUNK).min(lattice.len());
        let chunk: Vec<(Pose2, Evaluation)> = (start..end)
            .into_par_iter()
            .map(|k| {
                let pose = lattice.pose(k);
                (pose, objective.evaluate(&pose))
            })
            .collect();
        for (pose, e) in chunk {
            eval.record(pose, e);
        }
        start = end;
    }
    eval.finish(None)
        .expect("a lattice has at least one pose on every axis")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::cases::{self, PairCase};
    use crate::search::{Scored, SearchObserver};
    use crate::synthetic::rooms;

    fn tiny_case() -> PairCase {
        let world = rooms(40, 36, 0.05, 21);
        cases::views(&world, [0, 0, 40, 36], [6, 4, 30, 28], 2.1, [2.0, -1.0])
    }

    #[derive(Default)]
    struct Log(Vec<(usize, Pose2, f64)>);
    impl SearchObserver for Log {
        fn candidate(&mut self, k: usize, pose: &Pose2, e: &Evaluation, _best: &Scored) {
            self.0.push((k, *pose, e.psi));
        }
    }

    #[test]
    fn lattice_counts_the_papers_poses() {
        // 400 × 400 × 90 poses for a 400 × 400-cell box at 1 cell × 1 cell × 4°.
        let space = SearchSpace {
            pivot: [0.0, 0.0],
            x: [0.0, 399.0 * 0.05],
            y: [0.0, 399.0 * 0.05],
            theta: [0.0, 2.0 * PI],
            resolution: 0.05,
        };
        let l = StepLattice::new(&space, 1.0, 4.0);
        assert_eq!(l.shape(), [400, 400, 90]);
        assert_eq!(l.len(), 14_400_000);
        let fit = StepLattice::of_options(
            &space,
            &Options {
                fit_budget: true,
                ..Options::default()
            },
            2000,
        );
        assert!(fit.len() <= 2000 && fit.len() > 1000, "{:?}", fit.shape());
        let last = l.indices(l.len() - 1);
        assert_eq!(last, [399, 399, 89]);
        assert!((l.candidate(last)[2] - 356f64.to_radians()).abs() < 1e-12);
    }

    #[test]
    fn finds_the_lattice_optimum_of_a_serial_sweep() {
        let case = tiny_case();
        let objective = case.objective();
        let problem = case.problem(&objective);
        let options = Options {
            step_cells: 2.0,
            step_degrees: 10.0,
            fit_budget: false,
        };
        let req = case.request(1, 0);
        let mut log = Log::default();
        let r = run(&problem, &req, &options, Some(&mut log));
        // The serial sweep, written independently of the lattice type.
        let s = req.space;
        let (mut best, mut best_psi, mut n) = (Pose2::IDENTITY, f64::INFINITY, 0usize);
        let mut k = 0;
        while k * 10 < 360 {
            let theta = s.theta[0] + (k as f64 * 10.0).to_radians();
            let mut j = 0;
            while s.y[0] + j as f64 * 0.1 <= s.y[1] + 1e-9 {
                let mut i = 0;
                while s.x[0] + i as f64 * 0.1 <= s.x[1] + 1e-9 {
                    let p = s
                        .pose(s.x[0] + i as f64 * 0.1, s.y[0] + j as f64 * 0.1, theta)
                        .normalized();
                    let psi = objective.evaluate(&p).psi;
                    if psi < best_psi {
                        (best, best_psi) = (p, psi);
                    }
                    n += 1;
                    i += 1;
                }
                j += 1;
            }
            k += 1;
        }
        assert_eq!(r.evaluations, n, "the budget does not cap the lattice");
        assert_eq!(r.best.evaluation.psi, best_psi);
        assert!(r.best.pose.translation_distance(&best) < 1e-9);
        assert!(r.best.pose.rotation_distance(&best) < 1e-9);
        // The observer saw every pose once, in order, and the trace ends at the winner.
        assert_eq!(log.0.len(), n);
        assert!(log.0.iter().enumerate().all(|(i, e)| e.0 == i));
        assert_eq!(r.trace.last().map(|t| t.1), Some(best_psi));
        assert_eq!(r.found_at, r.trace.last().map(|t| t.0).unwrap_or(0));
    }

    #[test]
    fn recovers_rotations_on_the_lattice() {
        // The paper's 1 cell × 4° lattice on the standard cases (37°, 143°, 251°, 320°), in a
        // box of ±12 cells and ±8° around the truth so that the test stays fast; the box is
        // aligned so that the truth is a lattice pose. (The whole space is swept against a
        // serial sweep above.)
        for i in 0..4 {
            let case = cases::standard(i);
            let objective = case.objective();
            let problem = case.problem(&objective);
            let mut space = case.space();
            let c = space.candidate(&case.truth);
            let (d, a) = (12.0 * space.resolution, 8f64.to_radians());
            space.x = [c[0] - d, c[0] + d];
            space.y = [c[1] - d, c[1] + d];
            space.theta = [c[2] - a, c[2] + a];
            let req = SearchRequest {
                space,
                budget: 0,
                seed: 0,
                deadline: None,
            };
            let r = run(&problem, &req, &Options::default(), None);
            assert_eq!(r.evaluations, 25 * 25 * 5);
            let (cells, rad) = space.pose_error(&r.best.pose, &case.truth);
            assert!(
                cells <= 2.0 && rad <= 1f64.to_radians(),
                "case {i}: {cells} cells {rad} rad"
            );
        }
    }

    #[test]
    fn fitted_lattice_respects_the_budget_and_is_deterministic() {
        let case = tiny_case();
        let objective = case.objective();
        let problem = case.problem(&objective);
        let options = Options {
            fit_budget: true,
            ..Options::default()
        };
        let req = case.request(500, 0);
        let mut log = Log::default();
        let a = run(&problem, &req, &options, Some(&mut log));
        assert!(a.evaluations <= 500 && a.evaluations > 250);
        assert_eq!(log.0.len(), a.evaluations);
        let b = run(&problem, &req, &options, None);
        assert_eq!(a, b);
    }
}
