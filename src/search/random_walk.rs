//! `random-walk`: the Gaussian random walk of definition 7 (eq. 4) *without* adaptive
//! components — "a random walk algorithm without adaptive components" of section 4.2.
//!
//! `T₀ = s_start`, drawn uniformly in S; `T_k = A(T_{k−1}, T_{k−1} + v_k)` with
//! `v_k ~ N(μ, Σ)`, fixed `μ = 0` and fixed `Σ = σ²·I` in the scaled coordinates of
//! [`Scaled`] (cells for x and y, rotation units for θ). The acceptance function `A` of
//! definition 6 takes the candidate when it lowers ψ and otherwise asks the random selector
//! of definition 5, here a fixed Bernoulli mass distribution: the worse candidate is taken
//! with probability `accept_worse`, whatever its ψ. Every candidate costs one evaluation;
//! the best pose ever evaluated is the result (section 2: "store the best transformation
//! generated so far").
//!
//! **Where the paper is silent.** It says only that its random walk had "an appropriate
//! selection of the parameters" and that good values "are very much instance dependent". We
//! chose σ = 2 units and `accept_worse` = 0.1, the best of the grid σ ∈ {2, 4, 8, 16, 32} ×
//! p ∈ {0, 0.02, 0.1} on the standard test cases ([`super::cases::STANDARD`], 100 runs at
//! budget 2000): 0.33 at σ = 2, falling to 0.21 at σ = 8 and 0.02 at σ = 32, with p mattering
//! little. A narrow walk refines but explores little of S; a wide one explores but cannot
//! refine to the 2-cell, 1° tolerance — the dilemma the adaptive walk addresses. Tuned like
//! the paper's, this is an optimistic baseline.
//!
//! Candidates leaving the box are reflected into it and θ wraps ([`Scaled::fold`]).

use super::scaled::gaussian;
use super::{Evaluator, Problem, Scaled, SearchObserver, SearchRequest, SearchResult};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Parameters of the fixed random walk; see the module docs for the choices.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Options {
    /// Standard deviation of each component of the step `v_k`, scaled units (Σ = σ²·I;
    /// default 2).
    pub sigma: f64,
    /// The random selector's fixed probability of taking a worse candidate (default 0.1).
    pub accept_worse: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            sigma: 2.0,
            accept_worse: 0.1,
        }
    }
}

/// Runs the fixed Gaussian random walk with `options` until `request.budget` ψ evaluations
/// are spent.
///
/// # Example
///
/// Map 2 is a partial view of map 1 moved by 37° and a few cells. A fixed walk explores little,
/// so it is given a box of 40 × 40 cells and 90° around a guess; 2000 steps find the pose.
///
/// ```
/// use mapmerge::metric::{DistanceKind, FastPsi};
/// use mapmerge::search::{Problem, SearchRequest, SearchSpace, random_walk};
/// use std::f64::consts::FRAC_PI_4;
/// # let case = mapmerge::search::cases::standard(0); // an 80 × 80-cell pair, 37° apart
/// # let (m1, m2, truth) = (&case.m1, &case.m2, case.truth);
/// # let t = case.space().candidate(&truth);
/// # let guess = [t[0] + 0.12, t[1] - 0.08, t[2] + 5f64.to_radians()];
///
/// let objective = FastPsi::new(m1, m2, DistanceKind::Euclidean)?; // the paper's ψ
/// let problem = Problem { m1, m2, objective: &objective };
/// // Within 1 m and 45° of a guess (cx, cy, θ): where map 2's centre lands, its rotation.
/// let [cx, cy, theta] = guess;
/// let space = SearchSpace {
///     x: [cx - 1.0, cx + 1.0],
///     y: [cy - 1.0, cy + 1.0],
///     theta: [theta - FRAC_PI_4, theta + FRAC_PI_4],
///     ..SearchSpace::for_maps(m1, m2)
/// };
/// let request = SearchRequest::new(space, 2000, 1);
/// let result = random_walk::run(&problem, &request, &random_walk::Options::default(), None);
/// assert_eq!(result.evaluations, 2000);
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
    let mut eval =
        Evaluator::new(problem.objective, request.budget.max(1), observer).until(request.deadline);
    let p_worse = options.accept_worse.clamp(0.0, 1.0);
    let sigma = options.sigma.max(0.0);
    let mut t = scaled.uniform(&mut rng);
    let mut c = match eval.evaluate(scaled.pose(t)) {
        Some(e) => e.psi,
        None => unreachable!("the budget allows one evaluation"),
    };
    while eval.remaining() > 0 {
        let v = gaussian(&mut rng, [0.0; 3], sigma);
        let s = scaled.fold([t[0] + v[0], t[1] + v[1], t[2] + v[2]]);
        let Some(e) = eval.evaluate(scaled.pose(s)) else {
            break;
        };
        if e.psi < c || rng.random_bool(p_worse) {
            (t, c) = (s, e.psi);
        }
    }
    eval.finish(None).expect("the budget allows one evaluation")
}

#[cfg(test)]
mod tests {
    use crate::search::Algorithm;
    use crate::search::testing;

    #[test]
    fn budget_determinism_and_seeds() {
        testing::check_budget_and_determinism(Algorithm::RandomWalk);
    }

    #[test]
    fn success_rate_at_the_papers_budget() {
        // Measured 0.30 on these 20 runs (0.28 on 200 other seeds).
        let rates = testing::success_rates(Algorithm::RandomWalk);
        rates.assert_at_least(0.25);
    }
}
