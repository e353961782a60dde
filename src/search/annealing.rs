//! `annealing`: simulated annealing, the paper's Algorithm 3 (section 2.1), with the
//! *temperature profile embedded in the random selector*.
//!
//! Algorithm 3 is Algorithm 2 (multi-point hill climbing, see [`super::hill_climb`]) with two
//! changes: the position/rotation changes shrink with the step, `ns ← s + Δs/step`, and a
//! step ends the run once the best sample stops improving by more than `fitnessRatio`
//! (`lastFitness / bestFitness ≤ fitnessRatio`). Section 2.1 adds the annealing proper: a
//! neighbour that does not improve on its parent is not always discarded but kept with
//! probability `exp(−Δψ / T_step)` (the random selector of definition 5 with the temperature
//! profile inside it), `T_step` decreasing.
//!
//! **Schedule.** Steps are numbered from 1 (Algorithm 3 starts at 0 but divides by the
//! step). The temperature falls geometrically over the whole budget, across restarts:
//! `T = T₀ · cooling^(e / budget)` after `e` evaluations, from `T₀` to `cooling · T₀`.
//! `T₀ = temperature · ψ̄₀`, a fraction of the mean ψ of a run's starting samples, so the
//! schedule does not depend on the units of ψ. (In practice the temperature matters little
//! here: a worse neighbour survives only while fewer than `numBestSamples` neighbours improve,
//! and with `fitnessRatio` = 1 a run ends at the first step whose best sample is no better;
//! the measured rate is the same within noise for `temperature` from 0.01 to 0.2 and
//! `cooling` from 0.001 to 0.1.)
//!
//! **Restarts.** When a run stops — the fitness ratio, `numSteps`, or no sample left — and
//! budget remains, a new run starts from new uniform samples, as multi-point hill climbing
//! does; the best sample ever seen is the result.
//!
//! **Where the paper is silent** (it gives no value): `numBestSamples` = 2, as for hill
//! climbing; `Δs` at step 1 = 0.15·B along every axis, B the mean extent of the box in x and y
//! in cells (about 25 cells and 25 rotation units for the 80-cell test maps), so early steps
//! explore and steps reach one cell by step ~25; `fitnessRatio` = 1 (the smallest the
//! algorithm allows: stop when the best sample has not improved in a step); `numSteps`
//! unlimited; `temperature` = 0.05, `cooling` = 0.01. Δs was the one choice that mattered:
//! 0.10, 0.125, 0.15, 0.2, 0.25, 0.3 × B measured success rates 0.27, 0.49, 0.69, 0.64, 0.45,
//! 0.28 on the standard test cases ([`super::cases::STANDARD`], 100 runs at budget 2000).
//! Candidates leaving the box are reflected into it and θ wraps ([`Scaled::fold`]); neighbours
//! generated twice in a run are evaluated once.

use super::scaled::{Sample, key};
use super::{Evaluator, Problem, Scaled, SearchObserver, SearchRequest, SearchResult};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Parameters of Algorithm 3 and its temperature profile; see the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Options {
    /// `numBestSamples`: samples kept per step and drawn at each (re)start (default 2).
    pub num_best_samples: usize,
    /// Δs at step 1 along each axis (x, y in cells, θ in rotation units, see [`Scaled`]), as a
    /// fraction of the box scale B, the mean extent of the box in x and y (default 0.2);
    /// step k uses Δs / k.
    pub step: f64,
    /// `fitnessRatio` ≥ 1: a run continues while `lastFitness / bestFitness` exceeds it
    /// (default 1).
    pub fitness_ratio: f64,
    /// `numSteps`: steps per run; 0 = unlimited (default 0).
    pub max_steps: usize,
    /// `T₀` as a fraction of the mean ψ of the starting samples (default 0.05).
    pub temperature: f64,
    /// The final temperature as a fraction of `T₀` (default 0.01).
    pub cooling: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            num_best_samples: 2,
            step: 0.2,
            fitness_ratio: 1.0,
            max_steps: 0,
            temperature: 0.05,
            cooling: 0.01,
        }
    }
}

/// Runs Algorithm 3 with `options` until `request.budget` ψ evaluations are spent.
///
/// # Example
///
/// Map 2 is a partial view of map 1 moved by 37° and a few cells; the search box spans 60 × 60
/// cells and 180° around a guess, and 3000 evaluations find the pose.
///
/// ```
/// use mapmerge::metric::{DistanceKind, FastPsi};
/// use mapmerge::search::{Problem, SearchRequest, SearchSpace, annealing};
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
/// let result = annealing::run(&problem, &request, &annealing::Options::default(), None);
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
    let ratio = options.fitness_ratio.max(1.0);
    let ext = scaled.extent();
    let delta0 = options.step.max(0.0) * ((ext[0] + ext[1]) / 2.0).max(1.0);
    'runs: while eval.remaining() > 0 {
        let mut seen: HashMap<[i64; 3], f64> = HashMap::new();
        let mut samples = Vec::with_capacity(n_best);
        for _ in 0..n_best {
            let u = scaled.uniform(&mut rng);
            let Some(e) = eval.evaluate(scaled.pose(u)) else {
                break 'runs;
            };
            seen.insert(key(u), e.psi);
            samples.push(Sample { u, psi: e.psi });
        }
        samples.sort_by(|a, b| a.psi.total_cmp(&b.psi));
        let mean_psi = samples.iter().map(|s| s.psi).sum::<f64>() / samples.len() as f64;
        let t0 = (options.temperature * mean_psi).max(1e-12);
        let mut step = 1usize;
        let mut best_fitness = samples[0].psi;
        let mut last_fitness = f64::INFINITY;
        while !samples.is_empty()
            && (options.max_steps == 0 || step <= options.max_steps)
            && last_fitness / best_fitness > ratio
        {
            let progress = (eval.used() as f64 / budget as f64).min(1.0);
            let temperature = t0 * options.cooling.clamp(1e-12, 1.0).powf(progress);
            let (dc, dr) = (delta0 / step as f64, delta0 / step as f64);
            let deltas = [
                [dc, 0.0, 0.0],
                [-dc, 0.0, 0.0],
                [0.0, dc, 0.0],
                [0.0, -dc, 0.0],
                [0.0, 0.0, dr],
                [0.0, 0.0, -dr],
            ];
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
                                break 'runs;
                            };
                            seen.insert(k, e.psi);
                            e.psi
                        }
                    };
                    // The acceptance function with the temperature in the random selector.
                    let keep = psi < s.psi
                        || rng.random_bool((-(psi - s.psi) / temperature).exp().clamp(0.0, 1.0));
                    if keep && added.insert(k, ()).is_none() {
                        new_samples.push(Sample { u, psi });
                    }
                }
            }
            step += 1;
            new_samples.sort_by(|a, b| a.psi.total_cmp(&b.psi));
            new_samples.truncate(n_best);
            samples = new_samples;
            if let Some(first) = samples.first() {
                last_fitness = best_fitness;
                best_fitness = first.psi;
            }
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
        testing::check_budget_and_determinism(Algorithm::Annealing);
    }

    #[test]
    fn success_rate_at_the_papers_budget() {
        // Measured 0.70 on these 20 runs (0.65 on 200 other seeds).
        let rates = testing::success_rates(Algorithm::Annealing);
        rates.assert_at_least(0.6);
    }
}
