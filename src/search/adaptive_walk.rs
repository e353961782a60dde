//! `adaptive-walk`: the paper's contribution, the adaptive Gaussian random walk of
//! Algorithm 1 with definitions 5–7.
//!
//! **The walk** (definition 7, eq. 4). `T₀ = s_start`, drawn uniformly in S;
//! `T_k = A_k(T_{k−1}, T_{k−1} + v_k)` with `v_k ~ N(μ_k, Σ_k)`, in the scaled coordinates of
//! [`Scaled`] (cells for x and y, rotation units for θ), so one isotropic `Σ_k = σ_k²·I`
//! serves translation and rotation alike. Every candidate costs one ψ evaluation; the best
//! pose ever evaluated is the result (section 2: "store the best transformation generated so
//! far").
//!
//! **Acceptance** (definitions 5–6). A candidate that lowers ψ is taken; a worse one is taken
//! when the random selector `RS_{f_k}` says so. `f_k` is time-varying: the probability of
//! taking a worse candidate decays geometrically over the budget, from `accept_worse_start`
//! at the first evaluation to `accept_worse_end` at the last — wide exploration early, a
//! greedy walk late.
//!
//! **Adaptation** (Algorithm 1, lines 9–10). After each accepted sample, with `t_k … t_{k−M}`
//! the last `M + 1` accepted samples:
//! - if they did not decrease ψ (`ψ(t_k) ≥ ψ(t_{k−M})`), the walk is in a local-minimum region:
//!   `σ ← σ · grow` to escape it and `μ ← 0`;
//! - if they did, `σ ← σ · shrink` and `μ ← mu_gain · (t_k − t_{k−M}) / M`, the mean accepted
//!   step, "in the direction of the gradient", so the walk follows a local descent.
//!
//! Then σ is clamped to `[sigma_min, sigma_max]` — eq. 5, `ε₁·I ≤ Σ_k ≤ ε₂·I` with
//! `ε₁ = sigma_min²`, `ε₂ = sigma_max²` — and `μ` to `‖μ‖ ≤ mu_max` (eq. 6, `ε₃ = mu_max`).
//! Both bounds are what theorem 1 needs for the walk to reach the optimum eventually.
//!
//! **Restarts and polish** (two additions, both off in the paper's Algorithm 1). With
//! 2000 evaluations one walk often settles in a wrong basin: a worse sample is rarely taken
//! late, and the widening of Σ needs accepted samples to trigger it. So
//! - after [`Options::restart_after`] evaluations without a new best *of the current walk*,
//!   the walk restarts from a new uniform sample with `Σ_init` and `μ_init` — the reset to "a
//!   random value uniformly picked over S" that section 2.1 describes for multi-point hill
//!   climbing;
//! - the last [`Options::polish`] share of the budget is one walk from the best sample so far
//!   with σ = `polish_sigma` and no restarts, to refine the best basin found below the
//!   2-cell, 1° tolerance (without it, a tenth of the runs ended in the right basin but 1–4
//!   cells or 1–3° off).
//!
//! Setting `restart_after = 0` and `polish = 0` gives exactly Algorithm 1.
//!
//! **Where the paper is silent** it gives no number at all. The box scale `B` is the mean
//! extent of the box in x and y (cells; about 166 for the 80-cell test maps); `σ_init` =
//! 0.08·B, `sigma_max` = 0.25·B (a jump can still cross a quarter of the box), `sigma_min` =
//! 0.25 units (a quarter cell: below the success tolerance), `μ_init = 0`, `mu_max` = 0.05·B,
//! `M` = 8, `grow` = 1.5, `shrink` = 0.8, `mu_gain` = 0.5, the selector from 0.1 down to
//! 0.005, restarts after 100 evaluations without progress, the last 10 % of the budget
//! polishing with σ = 1 unit. `M`, `σ_init`, the restarts and the polish were chosen on a grid
//! on the standard test cases ([`super::cases::STANDARD`], 100 runs at budget 2000) and then
//! measured on 200 other seeds: 0.87 with these defaults, 0.58 for the same parameters
//! without restarts and polish (Algorithm 1 as written), 0.45 for Algorithm 1 with `M` = 4
//! and `σ_init` = 0.05·B. Restarting on *no new global best* instead of no new best of the
//! walk measured the same within noise; widening Σ after a run of rejections (instead of
//! only on accepted samples) measures worse.
//! Candidates leaving the box are reflected into it and θ wraps ([`Scaled::fold`]).

use super::scaled::gaussian;
use super::{Evaluator, Problem, Scaled, SearchObserver, SearchRequest, SearchResult};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Parameters of Algorithm 1; lengths are in scaled units, those marked "× B" are fractions
/// of the box scale (see the module docs for B and for every choice).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Options {
    /// `M`: accepted samples the updates look back on (default 8).
    pub window: usize,
    /// σ of `Σ_init = σ²·I`, × B (default 0.08).
    pub sigma_init: f64,
    /// Lower bound of σ, units: `ε₁ = sigma_min²` in eq. 5 (default 0.25).
    pub sigma_min: f64,
    /// Upper bound of σ, × B: `ε₂ = (sigma_max·B)²` in eq. 5 (default 0.25).
    pub sigma_max: f64,
    /// Upper bound of ‖μ‖, × B: `ε₃` in eq. 6 (default 0.05).
    pub mu_max: f64,
    /// Factor on σ when the last `M` accepted samples did not decrease ψ (default 1.5).
    pub grow: f64,
    /// Factor on σ when they did (default 0.8).
    pub shrink: f64,
    /// μ as a fraction of the mean accepted step over the window, when improving
    /// (default 0.5).
    pub mu_gain: f64,
    /// The random selector's probability of taking a worse candidate at the first
    /// evaluation (default 0.1)...
    pub accept_worse_start: f64,
    /// ... decaying geometrically to this at the last (default 0.005).
    pub accept_worse_end: f64,
    /// Evaluations without a new best of the current walk after which it restarts from a
    /// new uniform sample; 0 = never, as in Algorithm 1 (default 100).
    pub restart_after: usize,
    /// The share of the budget spent last on one narrow walk from the best so far, without
    /// restarts; 0 = none, as in Algorithm 1 (default 0.1).
    pub polish: f64,
    /// σ of that walk, units (default 1).
    pub polish_sigma: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            window: 8,
            sigma_init: 0.08,
            sigma_min: 0.25,
            sigma_max: 0.25,
            mu_max: 0.05,
            grow: 1.5,
            shrink: 0.8,
            mu_gain: 0.5,
            accept_worse_start: 0.1,
            accept_worse_end: 0.005,
            restart_after: 100,
            polish: 0.1,
            polish_sigma: 1.0,
        }
    }
}

/// The walk's state: the current sample `t_k`, its ψ `c_k`, `μ_k`, `σ_k` and the accepted
/// history.
struct Walk {
    t: [f64; 3],
    c: f64,
    mu: [f64; 3],
    sigma: f64,
    accepted: VecDeque<([f64; 3], f64)>,
    /// The least ψ this walk (since its last restart) has evaluated.
    best: f64,
}

impl Walk {
    /// A walk at `t` of ψ `c` with `Σ = σ²·I` and `μ = 0`, keeping `m + 1` accepted samples.
    fn at(t: [f64; 3], c: f64, sigma: f64, m: usize) -> Walk {
        let mut accepted = VecDeque::with_capacity(m + 2);
        accepted.push_back((t, c));
        Walk {
            t,
            c,
            mu: [0.0; 3],
            sigma,
            accepted,
            best: c,
        }
    }
}

/// Runs the adaptive walk with `options` until `request.budget` ψ evaluations are spent.
///
/// # Example
///
/// The paper's setting: the whole search space (every placement of map 2 touching map 1, all
/// rotations) and 2000 evaluations. Map 2 is a partial view of map 1 moved by 37° and a few
/// cells.
///
/// ```
/// use mapmerge::metric::{DistanceKind, FastPsi};
/// use mapmerge::search::{Problem, SearchRequest, SearchSpace, adaptive_walk};
/// # let case = mapmerge::search::cases::standard(0); // an 80 × 80-cell pair, 37° apart
/// # let (m1, m2, truth) = (&case.m1, &case.m2, case.truth);
///
/// let objective = FastPsi::new(m1, m2, DistanceKind::Euclidean)?; // the paper's ψ
/// let problem = Problem { m1, m2, objective: &objective };
/// let space = SearchSpace::for_maps(m1, m2);
/// let request = SearchRequest::new(space, 2000, 0);
/// let options = adaptive_walk::Options::default();
/// let result = adaptive_walk::run(&problem, &request, &options, None);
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
    let budget = request.budget.max(1);
    let mut eval = Evaluator::new(problem.objective, budget, observer).until(request.deadline);
    let ext = scaled.extent();
    let b = ((ext[0] + ext[1]) / 2.0).max(1.0);
    let sigma_min = options.sigma_min.max(1e-6);
    let sigma_max = (options.sigma_max * b).max(sigma_min);
    let sigma_init = (options.sigma_init * b).clamp(sigma_min, sigma_max);
    let mu_max = (options.mu_max * b).max(0.0);
    let m = options.window.max(1);
    let (p0, p1) = (
        options.accept_worse_start.clamp(1e-12, 1.0),
        options.accept_worse_end.clamp(1e-12, 1.0),
    );

    // A walk from a uniform sample in S with Σ_init and μ_init = 0 (Algorithm 1, lines 1–3).
    let start = |rng: &mut ChaCha8Rng, eval: &mut Evaluator| -> Option<Walk> {
        let t = scaled.uniform(rng);
        let e = eval.evaluate(scaled.pose(t))?;
        Some(Walk::at(t, e.psi, sigma_init, m))
    };
    let Some(mut w) = start(&mut rng, &mut eval) else {
        unreachable!("the budget allows one evaluation");
    };
    let mut last_progress = eval.used();
    let polish_at = budget - (options.polish.clamp(0.0, 1.0) * budget as f64).round() as usize;
    let mut polishing = false;
    while eval.remaining() > 0 {
        if !polishing && eval.used() >= polish_at {
            // The final share of the budget: one narrow walk from the best so far.
            polishing = true;
            if let Some(b) = eval.best() {
                let sigma = options.polish_sigma.clamp(sigma_min, sigma_max);
                w = Walk::at(scaled.of_pose(&b.pose), b.evaluation.psi, sigma, m);
            }
        }
        if !polishing
            && options.restart_after > 0
            && eval.used() - last_progress >= options.restart_after
        {
            match start(&mut rng, &mut eval) {
                Some(n) => w = n,
                None => break,
            }
            last_progress = eval.used();
            continue;
        }
        let v = gaussian(&mut rng, w.mu, w.sigma);
        let s = scaled.fold([w.t[0] + v[0], w.t[1] + v[1], w.t[2] + v[2]]);
        let Some(e) = eval.evaluate(scaled.pose(s)) else {
            break;
        };
        if e.psi < w.best {
            w.best = e.psi;
            last_progress = eval.used();
        }
        // The time-varying random selector f_k (definition 5), asked only for a worse sample.
        let progress = (eval.used() - 1) as f64 / budget as f64;
        let p_worse = p0 * (p1 / p0).powf(progress);
        if !(e.psi < w.c || rng.random_bool(p_worse)) {
            continue; // Algorithm 1, line 12: discard the sample.
        }
        // Accepted (Algorithm 1, line 8), then the updates of lines 9–10.
        w.t = s;
        w.c = e.psi;
        w.accepted.push_back((s, e.psi));
        if w.accepted.len() > m + 1 {
            w.accepted.pop_front();
        }
        if w.accepted.len() == m + 1 {
            let (old, c_old) = w.accepted[0];
            if w.c >= c_old {
                // No decrease over the window: a local-minimum region, widen to escape it.
                w.sigma = (w.sigma * options.grow).clamp(sigma_min, sigma_max);
                w.mu = [0.0; 3];
            } else {
                // A decrease: narrow, and point μ along the mean accepted step.
                w.sigma = (w.sigma * options.shrink).clamp(sigma_min, sigma_max);
                let d = scaled.delta(old, w.t);
                let mut mu = d.map(|x| options.mu_gain * x / m as f64);
                let norm = (mu[0] * mu[0] + mu[1] * mu[1] + mu[2] * mu[2]).sqrt();
                if norm > mu_max {
                    mu = mu.map(|x| x * mu_max / norm);
                }
                w.mu = mu;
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
        testing::check_budget_and_determinism(Algorithm::AdaptiveWalk);
    }

    #[test]
    fn success_rate_at_the_papers_budget() {
        // Measured 1.00 on these 20 runs (0.87 on 200 other seeds).
        let rates = testing::success_rates(Algorithm::AdaptiveWalk);
        rates.assert_at_least(0.9);
    }
}
