//! `hill-climb`: multi-point hill climbing, the paper's Algorithm 2 (section 2.1).
//!
//! `numBestSamples` starting samples are drawn uniformly in S. Each step expands every sample
//! by every possible position/rotation change Δs — ±`step_cells` along x, ±`step_cells`
//! along y, ±`step_rotation` rotation units along θ (six neighbours, in the scaled
//! coordinates of [`Scaled`]) — keeps the neighbours that improve on their parent
//! (`c_ns < c_s`), sorts them and keeps the best `numBestSamples`. When no sample has an
//! improving neighbour the set empties (every sample is a local minimum), or after
//! `max_steps` steps, the climb restarts from new uniform samples — the reset of μ to "a
//! random value uniformly picked over S" of section 2.1 — until the budget is spent. The best
//! sample ever seen is the result.
//!
//! **Where the paper is silent.** It gives neither `numBestSamples`, `numSteps` nor the size
//! of Δs. Δs is one cell and one rotation unit (the rotation that moves map 2's farthest known
//! cell by one cell), the resolution of the problem. `numBestSamples` = 2: 1, 2 and 4 measured
//! success rates 0.37, 0.33 and 0.23 on the standard test cases ([`super::cases::STANDARD`],
//! 100 runs at budget 2000) — fewer samples climb farther per evaluation and restart more
//! often — and 1 would no longer be multi-point. `numSteps` is unlimited: a climb ends when it
//! converges.
//!
//! **Details.** A neighbour generated twice within one climb (from two parents, or again in a
//! later step) is evaluated once: ψ is deterministic, so this only saves budget and does not
//! change the algorithm. Candidates leaving the box are reflected into it and θ wraps
//! ([`Scaled::fold`]).

use super::scaled::{Sample, key};
use super::{Evaluator, Problem, Scaled, SearchObserver, SearchRequest, SearchResult};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Parameters of Algorithm 2; see the module docs for the choices.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Options {
    /// `numBestSamples`: samples kept per step, and drawn at each (re)start (default 2).
    pub num_best_samples: usize,
    /// Δs along x and y, cells of map 1 (default 1).
    pub step_cells: f64,
    /// Δs along θ, rotation units ([`Scaled`]; default 1).
    pub step_rotation: f64,
    /// `numSteps`: steps per climb before a restart; 0 = until the climb converges
    /// (default 0).
    pub max_steps: usize,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            num_best_samples: 2,
            step_cells: 1.0,
            step_rotation: 1.0,
            max_steps: 0,
        }
    }
}

/// Runs Algorithm 2 with `options` until `request.budget` ψ evaluations are spent.
///
/// # Example
///
/// Map 2 is a partial view of map 1 moved by 37° and a few cells; the search box spans 60 × 60
/// cells and 180° around a guess, and 3000 evaluations of climbs and restarts find the pose.
///
/// ```
/// use mapmerge::metric::{DistanceKind, FastPsi};
/// use mapmerge::search::{Problem, SearchRequest, SearchSpace, hill_climb};
/// use std::f64::consts::FRAC_PI_2;
/// # let case = mapmerge::search::cases::standard(0); // an 80 × 80-cell pair, 37° apart
/// # let (m1, m2, truth) = (&case.m1, &case.m2, case.truth);
/// # let t = case.space().candidate(&truth);
/// # let guess = [t[0] + 0.12, t[1] - 0.08, t[2] + 5f64.to_radians()];
///
/// let objective = FastPsi::new(m1, m2, DistanceKind::Euclidean)?; // the paper's ψ
/// let problem = Problem { m1, m2, objective: &objective };
/// // Within 1.5 m and 90° of a guess (cx, cy, θ): where map 2's centre lands, its rotation.
/// let [cx, cy, theta] = guess;
/// let space = SearchSpace {
///     x: [cx - 1.5, cx + 1.5],
///     y: [cy - 1.5, cy + 1.5],
///     theta: [theta - FRAC_PI_2, theta + FRAC_PI_2],
///     ..SearchSpace::for_maps(m1, m2)
/// };
/// let request = SearchRequest::new(space, 3000, 0);
/// let result = hill_climb::run(&problem, &request, &hill_climb::Options::default(), None);
/// assert_eq!(result.evaluations, 3000);
/// // Map 2's centre within 2 cells of where it truly lands, the rotation within 1°.
/// assert!(space.is_near(&result.best.pose, &truth, 2.0, 1.0));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn run(
    problem: &Problem,
    request: &SearchRequest,
    options: &Options,
    observer: Option<&mut dyn SearchObserver>,
) -> SearchResult {
    let scaled = Scaled::new(problem, &request.space);
    let mut rng = ChaCha8Rng::seed_from_u64(request.seed);
    let budget = request.budget.max(1);
    let mut eval = Evaluator::new(problem.objective, budget, observer).until(request.deadline);
    let n_best = options.num_best_samples.max(1);
    let (dc, dr) = (options.step_cells, options.step_rotation);
    let deltas = [
        [dc, 0.0, 0.0],
        [-dc, 0.0, 0.0],
        [0.0, dc, 0.0],
        [0.0, -dc, 0.0],
        [0.0, 0.0, dr],
        [0.0, 0.0, -dr],
    ];
    'climbs: while eval.remaining() > 0 {
        // A (re)start: numBestSamples samples uniformly in S, sorted by ψ.
        let mut seen: HashMap<[i64; 3], f64> = HashMap::new();
        let mut samples = Vec::with_capacity(n_best);
        for _ in 0..n_best {
            let u = scaled.uniform(&mut rng);
            let Some(e) = eval.evaluate(scaled.pose(u)) else {
                break 'climbs;
            };
            seen.insert(key(u), e.psi);
            samples.push(Sample { u, psi: e.psi });
        }
        samples.sort_by(|a, b| a.psi.total_cmp(&b.psi));
        let mut step = 0;
        while !samples.is_empty() && (options.max_steps == 0 || step < options.max_steps) {
            let mut new_samples: Vec<Sample> = Vec::new();
            let mut added: HashMap<[i64; 3], ()> = HashMap::new();
            for s in &samples {
                for d in &deltas {
                    let u = scaled.fold([s.u[0] + d[0], s.u[1] + d[1], s.u[2] + d[2]]);
                    let k = key(u);
                    let psi = match seen.get(&k) {
                        Some(&psi) => psi,
                        None => {
                            let Some(e) = eval.evaluate(scaled.pose(u)) else {
                                break 'climbs;
                            };
                            seen.insert(k, e.psi);
                            e.psi
                        }
                    };
                    if psi < s.psi && added.insert(k, ()).is_none() {
                        new_samples.push(Sample { u, psi });
                    }
                }
            }
            step += 1;
            new_samples.sort_by(|a, b| a.psi.total_cmp(&b.psi));
            new_samples.truncate(n_best);
            samples = new_samples;
        }
    }
    eval.finish(None).expect("the budget allows one evaluation")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::Algorithm;
    use crate::search::testing::{self, Rates};

    #[test]
    fn one_climb_descends_to_the_truth_from_nearby() {
        // The descent itself: in a box of ±6 cells and ±5.7° around the truth (standard case
        // 0, 37°), where every start lies in the truth's basin, 400 evaluations of climbs
        // from uniform starts end within the tolerance.
        let case = testing::case(0);
        let mut space = case.space();
        let c = space.candidate(&case.truth);
        space.x = [c[0] - 0.3, c[0] + 0.3];
        space.y = [c[1] - 0.3, c[1] + 0.3];
        space.theta = [c[2] - 0.1, c[2] + 0.1];
        let r = testing::run_in(&case, space, 7, 400, |p, q, o| {
            run(p, q, &Options::default(), o)
        });
        let (cells, rad) = space.pose_error(&r.best.pose, &case.truth);
        assert!(cells <= 2.0 && rad <= 1f64.to_radians(), "{cells} {rad}");
    }

    #[test]
    fn budget_determinism_and_seeds() {
        testing::check_budget_and_determinism(Algorithm::HillClimb);
    }

    #[test]
    fn success_rate_at_the_papers_budget() {
        // Measured 0.30 on these 20 runs (0.39 on 200 other seeds): most climbs end in a
        // wrong basin; the restarts are what succeeds.
        let rates: Rates = testing::success_rates(Algorithm::HillClimb);
        rates.assert_at_least(0.25);
    }
}
