//! Shared checks of the strategies' unit tests: budget, observer, determinism and measured
//! success rates on the standard cases of [`super::cases`].

use super::cases::{self, PairCase};
use super::{
    Algorithm, Problem, Scored, SearchObserver, SearchRequest, SearchResult, SearchSpace, search,
};
use crate::geometry::Pose2;
use crate::grid::BeliefGrid;
use crate::metric::Evaluation;
use crate::synthetic::{keep_window, moved_copy, padded, rooms};

/// Two partial views of a 40 × 36-cell room layout (0.1 m cells), the second (the east
/// part) seen from a frame moved by (0.3 m, −0.2 m, 0.4 rad): the correlations' and the
/// pooled bounds' test pair.
pub fn views_of_rooms() -> (BeliefGrid, BeliefGrid) {
    let world = rooms(40, 36, 0.1, 5);
    let m1 = keep_window(&world, 0, 0, 28, 36)
        .crop_to_known(0)
        .expect("known cells");
    let truth = Pose2::new(0.3, -0.2, 0.4);
    let m2 = keep_window(&moved_copy(&world, &truth), 12, 0, 40, 36)
        .crop_to_known(0)
        .expect("known cells");
    (m1, m2)
}

/// The standard case `i`.
pub fn case(i: usize) -> PairCase {
    cases::standard(i)
}

/// Runs `run` on `case` in `space` with `seed` and `budget`.
pub fn run_in<F>(
    case: &PairCase,
    space: SearchSpace,
    seed: u64,
    budget: usize,
    run: F,
) -> SearchResult
where
    F: Fn(&Problem, &SearchRequest, Option<&mut dyn SearchObserver>) -> SearchResult,
{
    let objective = case.objective();
    let problem = Problem {
        m1: &case.m1,
        m2: &case.m2,
        objective: &objective,
    };
    run(
        &problem,
        &SearchRequest {
            space,
            budget,
            seed,
            deadline: None,
        },
        None,
    )
}

/// Records what the observer sees.
#[derive(Default)]
pub struct Log(pub Vec<(usize, Pose2, Evaluation)>);

impl SearchObserver for Log {
    fn candidate(&mut self, k: usize, pose: &Pose2, e: &Evaluation, _best: &Scored) {
        self.0.push((k, *pose, *e));
    }
}

/// Checks, for a stochastic strategy: the budget is used exactly (the strategies stop only
/// when it is spent), the observer sees each evaluation once in order and its best is the
/// result, the same seed gives the same run (pose, ψ, trace, observed sequence) and other
/// seeds give other runs, and every evaluated candidate lies in the search box.
pub fn check_budget_and_determinism(algorithm: Algorithm) {
    let run = |p: &Problem, q: &SearchRequest, o: Option<&mut dyn SearchObserver>| {
        search(algorithm, p, q, o)
    };
    let case = case(1);
    let objective = case.objective();
    let problem = Problem {
        m1: &case.m1,
        m2: &case.m2,
        objective: &objective,
    };
    let space = case.space();
    for budget in [1, 7, 300] {
        let req = |seed| SearchRequest {
            space,
            budget,
            seed,
            deadline: None,
        };
        let mut log_a = Log::default();
        let a = run(&problem, &req(5), Some(&mut log_a));
        assert_eq!(a.evaluations, budget, "the whole budget is used");
        assert_eq!(log_a.0.len(), budget, "one observer call per evaluation");
        assert!(log_a.0.iter().enumerate().all(|(i, e)| e.0 == i));
        let best = log_a
            .0
            .iter()
            .map(|e| e.2.psi)
            .fold(f64::INFINITY, f64::min);
        assert_eq!(a.best.evaluation.psi, best);
        assert_eq!(a.trace.last().map(|t| t.1), Some(best));
        assert!(
            a.trace
                .windows(2)
                .all(|w| w[0].0 < w[1].0 && w[0].1 > w[1].1)
        );
        for (_, pose, _) in &log_a.0 {
            let c = space.candidate(pose);
            let inside = |v: f64, r: [f64; 2]| v >= r[0] - 1e-9 && v <= r[1] + 1e-9;
            assert!(
                inside(c[0], space.x) && inside(c[1], space.y),
                "{c:?} outside the box"
            );
        }
        let mut log_b = Log::default();
        let b = run(&problem, &req(5), Some(&mut log_b));
        assert_eq!(a, b, "same seed, same result");
        assert_eq!(log_a.0, log_b.0, "same seed, same candidates");
        if budget > 1 {
            let c = run(&problem, &req(6), None);
            assert_ne!(a.best.pose, c.best.pose, "another seed, another run");
        }
    }
}

/// The success rate of a strategy over 20 seeds on the standard cases (seed k on case
/// k mod 4, so five runs per case) at the paper's budget of 2000 evaluations.
pub struct Rates {
    /// The strategy's name.
    pub name: &'static str,
    /// Successes over all runs.
    pub overall: f64,
    /// Successes per standard case (of 5 runs each).
    pub per_case: Vec<usize>,
}

impl Rates {
    /// Asserts the overall rate is at least `min`.
    pub fn assert_at_least(&self, min: f64) {
        assert!(
            self.overall >= min,
            "{}: success rate {:.2} below {min} (per case {:?} of 5)",
            self.name,
            self.overall,
            self.per_case
        );
    }
}

/// Measures (and prints) the success rate of `algorithm` with its default options; see
/// [`Rates`].
pub fn success_rates(algorithm: Algorithm) -> Rates {
    let name = algorithm.name();
    let cases: Vec<PairCase> = (0..cases::STANDARD.len()).map(case).collect();
    let (overall, per_case) =
        cases::success_rate(&cases, 0..20, 2000, |p, q| search(algorithm, p, q, None));
    eprintln!(
        "{name}: success rate {overall:.2} over 20 seeds on the 4 standard cases at budget 2000 \
         (successes per case of 5: {per_case:?})"
    );
    Rates {
        name,
        overall,
        per_case,
    }
}

/// ψ variants branch-and-bound's bounds must hold for: (cap, unknown cap) — the paper's,
/// truncated, overlap-aware.
pub const PSI_VARIANTS: [(f32, Option<f32>); 3] =
    [(f32::INFINITY, None), (4.0, None), (4.0, Some(2.0))];

/// Two partial views of one world (each ~2/3 of it), the second seen from a frame that is
/// rotated by θ about the world's centre and shifted by `shift` metres; returns the
/// views and the true pose of the second in the first (branch-and-bound's test pairs).
pub fn rotated_views(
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
