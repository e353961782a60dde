//! The search stage: strategies that find the pose of map 2 in map 1's frame minimising ψ
//! (the paper's section 2), one strategy per file, behind one interface.
//!
//! **The search space.** The paper searches S = [−N, N] × [−M, M] × [0, 2π). We search the
//! same space in a parametrisation that decouples rotation from translation: a candidate is
//! `(cx, cy, θ)`, the place (metres, map 1's frame) where the centre of map 2's known cells
//! lands and the rotation about that centre. [`SearchSpace::for_maps`] bounds `(cx, cy)` by
//! map 1's known cells grown by the radius of map 2's known cells, so every placement in which
//! the two maps' known cells can touch is inside; for two 200 × 200 maps at 1 cell × 1 cell ×
//! 4° this is the paper's 14.4 M-pose lattice.
//!
//! **The strategies.** The five of the paper's Table 1 — [`brute_force`], [`hill_climb`]
//! (Algorithm 2), [`annealing`] (Algorithm 3), [`random_walk`] and [`adaptive_walk`]
//! (Algorithm 1, definitions 5–7) — and [`branch_and_bound`] and [`coarse_to_fine`]. Each
//! has an `Options` struct whose `Default` is documented there and one entry point,
//! `run(problem, request, options, observer)`; [`search_with`] dispatches on an
//! [`Algorithm`] ([`search`] with the default options). Every strategy evaluates
//! through an [`Evaluator`], so a budget counts ψ evaluations everywhere, and seeds a
//! `ChaCha8Rng` from `request.seed`, so a seed reproduces a run on any machine. The stochastic
//! ones work in the scaled coordinates of [`Scaled`] (cells, and rotation units that move map
//! 2's farthest known cell by one cell).
//!
//! **Shared pieces.** The exact strategies share the cell-anchored pose [`lattice`], the map
//! `pyramid` (halving and the windows of finer levels), the [`clamped`] distance tables and
//! the [`correlate`] (ψ of a rotation's translations at once) that read them, the `coarse`
//! modes (every pose of the halved maps scored) and the `compass` search below the
//! lattice. Strategies depend on these, not on each other, except [`coarse_to_fine`], which
//! is built from [`branch_and_bound`]. [`cases`] builds problems with a known answer and
//! measures success rates on them (a test fixture).

use crate::geometry::Pose2;
use crate::grid::BeliefGrid;
use crate::metric::{Evaluation, FastPsi, Objective};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::time::Instant;

/// The box of candidates `(cx, cy, θ)`; see the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SearchSpace {
    /// The centre of map 2's known cells in map 2's frame, metres: the rotation centre.
    pub pivot: [f64; 2],
    /// Range of `cx`, metres in map 1's frame.
    pub x: [f64; 2],
    /// Range of `cy`, metres in map 1's frame.
    pub y: [f64; 2],
    /// Range of θ, radians (normally `[0, 2π)`).
    pub theta: [f64; 2],
    /// The cell size of the maps, metres: the natural translation step.
    pub resolution: f64,
}

impl SearchSpace {
    /// The space of every placement of `m2` whose known cells can touch those of `m1`, over
    /// all rotations.
    pub fn for_maps(m1: &BeliefGrid, m2: &BeliefGrid) -> SearchSpace {
        let (lo1, hi1) = known_box(m1);
        let (lo2, hi2) = known_box(m2);
        let pivot = [(lo2[0] + hi2[0]) / 2.0, (lo2[1] + hi2[1]) / 2.0];
        let radius = ((hi2[0] - lo2[0]).powi(2) + (hi2[1] - lo2[1]).powi(2)).sqrt() / 2.0;
        SearchSpace {
            pivot,
            x: [lo1[0] - radius, hi1[0] + radius],
            y: [lo1[1] - radius, hi1[1] + radius],
            theta: [0.0, 2.0 * PI],
            resolution: m1.resolution(),
        }
    }

    /// The pose of map 2 in map 1 for the candidate `(cx, cy, θ)`: map 2's pivot lands on
    /// `(cx, cy)` after a rotation by θ about it.
    pub fn pose(&self, cx: f64, cy: f64, theta: f64) -> Pose2 {
        let r = Pose2::new(0.0, 0.0, theta).rotate(self.pivot);
        Pose2::new(cx - r[0], cy - r[1], theta)
    }

    /// The candidate `(cx, cy, θ)` of a pose (inverse of [`SearchSpace::pose`]).
    pub fn candidate(&self, pose: &Pose2) -> [f64; 3] {
        let c = pose.apply(self.pivot);
        [c[0], c[1], pose.theta]
    }

    /// How far `found` is from `truth` as this space measures it: the distance, in cells,
    /// between the places where map 2's pivot (the centre of its known cells) lands, and the
    /// rotation difference in radians (in [0, π]). "Within 2 cells and 1°" in the tests and
    /// benchmarks means `cells <= 2 && radians <= 1°` here.
    pub fn pose_error(&self, found: &Pose2, truth: &Pose2) -> (f64, f64) {
        (
            found.distance_at(truth, self.pivot) / self.resolution,
            found.rotation_distance(truth),
        )
    }

    /// Whether `found` is within `cells` cells and `degrees` degrees of `truth`
    /// (see [`SearchSpace::pose_error`]).
    pub fn is_near(&self, found: &Pose2, truth: &Pose2, cells: f64, degrees: f64) -> bool {
        let (d, r) = self.pose_error(found, truth);
        d <= cells && r <= degrees.to_radians()
    }

    /// Whether `(cx, cy)` lies in the translation box (θ wraps, so any θ is inside).
    pub fn contains(&self, cx: f64, cy: f64) -> bool {
        (self.x[0]..=self.x[1]).contains(&cx) && (self.y[0]..=self.y[1]).contains(&cy)
    }
}

/// Lower-left and upper-right corners (metres) of the known cells; the whole grid if none.
fn known_box(g: &BeliefGrid) -> ([f64; 2], [f64; 2]) {
    let (i0, j0, i1, j1) = g
        .known_bounds()
        .unwrap_or((0, 0, g.width() - 1, g.height() - 1));
    let r = g.resolution();
    let o = g.origin();
    (
        [o[0] + i0 as f64 * r, o[1] + j0 as f64 * r],
        [o[0] + (i1 + 1) as f64 * r, o[1] + (j1 + 1) as f64 * r],
    )
}

/// Sees every candidate a strategy evaluates, in order (for plots and rerun recordings).
pub trait SearchObserver {
    /// Called after evaluation number `k` (0-based) of `pose`, with the best so far.
    fn candidate(&mut self, k: usize, pose: &Pose2, evaluation: &Evaluation, best: &Scored);

    /// Called for pose number `k` of a correlation that scored it with ψ alone, no ω (the
    /// correlation windows of [`coarse_to_fine`]); by default nothing is done.
    fn correlated(&mut self, _k: usize, _pose: &Pose2, _psi: f64) {}
}

/// An observer that numbers what it forwards from `offset` on: searches made of several
/// searches (coarse-to-fine's windows) number their poses on one timeline.
pub(crate) struct Numbered<'a> {
    pub(crate) inner: &'a mut dyn SearchObserver,
    pub(crate) offset: usize,
}

impl SearchObserver for Numbered<'_> {
    fn candidate(&mut self, k: usize, pose: &Pose2, evaluation: &Evaluation, best: &Scored) {
        self.inner
            .candidate(self.offset + k, pose, evaluation, best);
    }

    fn correlated(&mut self, k: usize, pose: &Pose2, psi: f64) {
        self.inner.correlated(self.offset + k, pose, psi);
    }
}

/// A pose with its evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scored {
    /// The pose of map 2 in map 1.
    pub pose: Pose2,
    /// ψ, ω and overlap there.
    pub evaluation: Evaluation,
}

/// What a search asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchRequest {
    /// Where to search.
    pub space: SearchSpace,
    /// At most this many ψ evaluations (the paper compares strategies at 2000).
    pub budget: usize,
    /// Seed of the strategy's portable generator (ChaCha8): same seed, same run.
    pub seed: u64,
    /// Stop by this moment (`None`: no limit). The walks, brute force and branch-and-bound stop
    /// there with the best pose found (after at least one evaluation), and the result says so
    /// ([`SearchResult::unfinished`]); coarse-to-fine's work is set by the maps' sizes and it
    /// does not stop early.
    pub deadline: Option<Instant>,
}

impl SearchRequest {
    /// A request without a deadline.
    pub fn new(space: SearchSpace, budget: usize, seed: u64) -> SearchRequest {
        SearchRequest {
            space,
            budget,
            seed,
            deadline: None,
        }
    }
}

/// Whether `deadline` is set and has passed.
pub(crate) fn past(deadline: Option<Instant>) -> bool {
    deadline.is_some_and(|d| Instant::now() >= d)
}

/// What a search that stopped before it finished leaves open.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Unfinished {
    /// Where the strategy bounds ψ (branch-and-bound): ψ of the best pose found minus the
    /// least lower bound of the lattice poses it had not ruled out (at least 0): the lattice
    /// optimum is within this of the best pose's ψ. `None` for a strategy without bounds, or
    /// one that did not run.
    pub gap: Option<f64>,
    /// Why it stopped.
    #[serde(default)]
    pub cause: StopCause,
}

impl Unfinished {
    /// Stopped at the request's deadline, with the strategy's gap.
    pub fn at_deadline(gap: Option<f64>) -> Unfinished {
        Unfinished {
            gap,
            cause: StopCause::Deadline,
        }
    }
}

/// Why a search stopped before it finished ([`Unfinished::cause`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopCause {
    /// It reached [`SearchRequest::deadline`].
    #[default]
    Deadline,
    /// It was not run: the merge declined the pair on the evidence of the default search's
    /// best pose, whose confidence is below what the exact search is run for
    /// (`MergeOptions::exact_min_confidence`).
    DeclinedBeforeProof,
}

/// What a search found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SearchResult {
    /// The best pose found and its evaluation.
    pub best: Scored,
    /// ψ evaluations used.
    pub evaluations: usize,
    /// The evaluation number (1-based) at which the final best was found.
    pub found_at: usize,
    /// Best ψ so far after each improvement: `(evaluation number, ψ)`.
    pub trace: Vec<(usize, f64)>,
    /// ψ of the best pose far from the winner minus the winner's ψ, where the strategy knows
    /// it (branch-and-bound): a small margin means an ambiguous match.
    pub runner_up_margin: Option<f64>,
    /// The best poses of other modes, far from the winner (best first), where the strategy
    /// keeps several (coarse-to-fine's finalists); empty otherwise. The merge's acceptance
    /// compares the winner with them ([`crate::merge::evidence`]).
    #[serde(default)]
    pub alternatives: Vec<Scored>,
    /// Wall time of the search's stages, where the strategy has them.
    #[serde(default)]
    pub times: SearchTimes,
    /// Set when the search stopped at `request.deadline` before it finished: the best pose is
    /// then the best found, not the strategy's full answer (for branch-and-bound: not proven
    /// optimal).
    #[serde(default)]
    pub unfinished: Option<Unfinished>,
}

/// Wall time of the stages of a coarse-to-fine search, seconds (zero for a strategy without
/// them): halving the maps and building each level's distance maps, scoring the coarsest
/// lattice, and the windows of the finer levels with the final refinement.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SearchTimes {
    /// The map pyramid: halvings, and the distance maps and tables of the coarser levels.
    pub pyramid: f64,
    /// The coarse scan: every pose of the coarsest lattice scored, the distinct modes kept.
    pub coarse_scan: f64,
    /// The windows of the finer levels, and the refinement below the finest lattice.
    pub windows: f64,
}

impl SearchResult {
    /// The result of a search that ran after `earlier` evaluations of the same search: its
    /// evaluation numbers (count, `found_at`, trace) moved onto the whole search's timeline,
    /// as [`Numbered`] moves an observer's.
    pub(crate) fn after(mut self, earlier: usize) -> SearchResult {
        self.evaluations += earlier;
        self.found_at += earlier;
        for t in &mut self.trace {
            t.0 += earlier;
        }
        self
    }
}

/// Counts evaluations, keeps the best and the trace, and feeds the observer: every strategy
/// evaluates through one of these so that budgets and traces mean the same everywhere.
pub struct Evaluator<'a, 'o> {
    objective: &'a dyn Objective,
    observer: Option<&'o mut dyn SearchObserver>,
    budget: usize,
    used: usize,
    best: Option<Scored>,
    found_at: usize,
    trace: Vec<(usize, f64)>,
    deadline: Option<Instant>,
    /// Whether an evaluation was refused at the deadline.
    stopped: std::cell::Cell<bool>,
}

impl<'a, 'o> Evaluator<'a, 'o> {
    /// An evaluator of `objective` allowing `budget` evaluations.
    pub fn new(
        objective: &'a dyn Objective,
        budget: usize,
        observer: Option<&'o mut dyn SearchObserver>,
    ) -> Self {
        Evaluator {
            objective,
            observer,
            budget,
            used: 0,
            best: None,
            found_at: 0,
            trace: Vec::new(),
            deadline: None,
            stopped: std::cell::Cell::new(false),
        }
    }

    /// The evaluator refusing evaluations (after the first) once `deadline` has passed.
    pub fn until(mut self, deadline: Option<Instant>) -> Self {
        self.deadline = deadline;
        self
    }

    /// Whether the deadline has passed with something evaluated (and so whether evaluations
    /// are refused); noted for [`Evaluator::finish`].
    fn out_of_time(&self) -> bool {
        let out = self.used > 0 && past(self.deadline);
        if out {
            self.stopped.set(true);
        }
        out
    }

    /// Evaluations left (0 once the deadline has passed).
    pub fn remaining(&self) -> usize {
        if self.out_of_time() {
            return 0;
        }
        self.budget - self.used
    }

    /// Evaluations used so far.
    pub fn used(&self) -> usize {
        self.used
    }

    /// The best so far.
    pub fn best(&self) -> Option<&Scored> {
        self.best.as_ref()
    }

    /// Evaluates `pose` (θ wrapped), or `None` when the budget is spent or the deadline has
    /// passed.
    pub fn evaluate(&mut self, pose: Pose2) -> Option<Evaluation> {
        if self.used >= self.budget || self.out_of_time() {
            return None;
        }
        let pose = pose.normalized();
        let e = self.objective.evaluate(&pose);
        self.record(pose, e);
        Some(e)
    }

    /// Records an evaluation made elsewhere (e.g. in parallel) as if made here; it counts
    /// against the budget like any other.
    pub fn record(&mut self, pose: Pose2, e: Evaluation) {
        self.used += 1;
        if self.best.is_none_or(|b| e.psi < b.evaluation.psi) {
            self.best = Some(Scored {
                pose,
                evaluation: e,
            });
            self.found_at = self.used;
            self.trace.push((self.used, e.psi));
        }
        if let (Some(o), Some(b)) = (self.observer.as_deref_mut(), self.best.as_ref()) {
            o.candidate(self.used - 1, &pose, &e, b);
        }
    }

    /// The result; `None` if nothing was evaluated.
    /// The result is marked [`SearchResult::unfinished`] (without a gap) if an evaluation was
    /// refused at the deadline.
    pub fn finish(self, runner_up_margin: Option<f64>) -> Option<SearchResult> {
        Some(SearchResult {
            best: self.best?,
            evaluations: self.used,
            found_at: self.found_at,
            trace: self.trace,
            runner_up_margin,
            alternatives: Vec::new(),
            times: SearchTimes::default(),
            unfinished: self.stopped.get().then_some(Unfinished::at_deadline(None)),
        })
    }
}

/// A fast ψ's ψ alone ([`FastPsi::psi_only`]: the ψ of [`Objective::evaluate`], bit for bit,
/// without ω and overlap, which read every known cell; reported as 0).
struct PsiOnly<'a>(&'a FastPsi);

impl Objective for PsiOnly<'_> {
    fn evaluate(&self, pose: &Pose2) -> Evaluation {
        Evaluation {
            psi: self.0.psi_only(pose),
            omega: 0.0,
            overlap: 0,
        }
    }
}

/// What a search ranks its trials by: ψ alone ([`PsiOnly`]) unless an observer watches (an
/// observer sees every trial's ω and overlap, so it gets the whole objective); the trials the
/// search reports are made whole by [`Trials::whole`].
pub(crate) struct Trials<'a> {
    objective: &'a dyn Objective,
    psi_only: Option<PsiOnly<'a>>,
}

impl<'a> Trials<'a> {
    /// The trials of `objective` (whose fast ψ is `fast`), `observed` or not.
    pub(crate) fn new(objective: &'a dyn Objective, fast: &'a FastPsi, observed: bool) -> Self {
        Trials {
            objective,
            psi_only: (!observed).then_some(PsiOnly(fast)),
        }
    }

    /// The objective to evaluate trials with.
    pub(crate) fn objective(&self) -> &dyn Objective {
        match &self.psi_only {
            Some(p) => p,
            None => self.objective,
        }
    }

    /// `s` with its whole evaluation (ω and overlap), evaluated again where trials carry ψ alone.
    pub(crate) fn whole(&self, s: Scored) -> Scored {
        if self.psi_only.is_some() {
            Scored {
                pose: s.pose,
                evaluation: self.objective.evaluate(&s.pose),
            }
        } else {
            s
        }
    }
}

pub mod adaptive_walk;
pub mod annealing;
pub mod branch_and_bound;
pub mod brute_force;
#[doc(hidden)]
pub mod cases;
pub mod clamped;
pub(crate) mod coarse;
pub mod coarse_to_fine;
pub(crate) mod compass;
pub mod correlate;
pub mod hill_climb;
pub mod lattice;
pub(crate) mod pyramid;
pub mod random_walk;
pub(crate) mod scaled;
#[cfg(test)]
#[doc(hidden)]
pub mod testing;

pub use scaled::Scaled;

/// One merging problem: the two maps, the objective to minimise and where to search.
#[derive(Clone, Copy)]
pub struct Problem<'a> {
    /// Map 1, the reference frame.
    pub m1: &'a BeliefGrid,
    /// Map 2, the map that is moved.
    pub m2: &'a BeliefGrid,
    /// ψ reference, ψ fast or another evaluator.
    pub objective: &'a dyn Objective,
}

/// The strategies, by their command-line names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    /// The paper's adaptive Gaussian random walk (Algorithm 1, definitions 5–7).
    AdaptiveWalk,
    /// Gaussian random walk with fixed μ, Σ and random-selector probability.
    RandomWalk,
    /// Multi-point hill climbing (Algorithm 2).
    HillClimb,
    /// Simulated annealing (Algorithm 3).
    Annealing,
    /// Every pose of a lattice (1 cell × 1 cell × 4° in the paper), in parallel.
    BruteForce,
    /// Exact branch-and-bound over a pose lattice, refined below it.
    BranchAndBound,
    /// Exhaustive on coarsened maps, several candidates refined by windowed branch-and-bound.
    CoarseToFine,
}

impl Algorithm {
    /// Every strategy, in the order of the paper's Table 1, then branch-and-bound.
    pub const ALL: [Algorithm; 7] = [
        Algorithm::BruteForce,
        Algorithm::HillClimb,
        Algorithm::Annealing,
        Algorithm::RandomWalk,
        Algorithm::AdaptiveWalk,
        Algorithm::BranchAndBound,
        Algorithm::CoarseToFine,
    ];

    /// The command-line name (`adaptive-walk`, …).
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::AdaptiveWalk => "adaptive-walk",
            Algorithm::RandomWalk => "random-walk",
            Algorithm::HillClimb => "hill-climb",
            Algorithm::Annealing => "annealing",
            Algorithm::BruteForce => "brute-force",
            Algorithm::BranchAndBound => "branch-and-bound",
            Algorithm::CoarseToFine => "coarse-to-fine",
        }
    }

    /// Whether runs with different seeds can differ.
    pub fn is_stochastic(self) -> bool {
        !matches!(
            self,
            Algorithm::BruteForce | Algorithm::BranchAndBound | Algorithm::CoarseToFine
        )
    }
}

impl std::fmt::Display for Algorithm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Algorithm {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Algorithm::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Algorithm::ALL.iter().map(|a| a.name()).collect();
                format!(
                    "unknown algorithm '{s}', expected one of {}",
                    names.join(", ")
                )
            })
    }
}

/// The options of every strategy, e.g. from a TOML table with one sub-table per strategy
/// (`[hill-climb]`, `[adaptive-walk]`, …); `Default` gives each strategy's documented defaults.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, rename_all = "kebab-case")]
pub struct StrategyOptions {
    /// [`brute_force::Options`].
    pub brute_force: brute_force::Options,
    /// [`hill_climb::Options`].
    pub hill_climb: hill_climb::Options,
    /// [`annealing::Options`].
    pub annealing: annealing::Options,
    /// [`random_walk::Options`].
    pub random_walk: random_walk::Options,
    /// [`adaptive_walk::Options`].
    pub adaptive_walk: adaptive_walk::Options,
    /// [`branch_and_bound::Options`].
    pub branch_and_bound: branch_and_bound::Options,
    /// [`coarse_to_fine::Options`].
    pub coarse_to_fine: coarse_to_fine::Options,
}

/// Runs `algorithm` on `problem` with each strategy's default options (what
/// [`search_with`] does with [`StrategyOptions::default`]).
pub fn search(
    algorithm: Algorithm,
    problem: &Problem,
    request: &SearchRequest,
    observer: Option<&mut dyn SearchObserver>,
) -> SearchResult {
    search_with(
        algorithm,
        problem,
        request,
        &StrategyOptions::default(),
        observer,
    )
}

/// Runs `algorithm` on `problem` with its options from `options`: the one dispatch over
/// the strategies, each called as `run(problem, request, options, observer)`.
pub fn search_with(
    algorithm: Algorithm,
    problem: &Problem,
    request: &SearchRequest,
    options: &StrategyOptions,
    observer: Option<&mut dyn SearchObserver>,
) -> SearchResult {
    let (p, r, o) = (problem, request, observer);
    match algorithm {
        Algorithm::AdaptiveWalk => adaptive_walk::run(p, r, &options.adaptive_walk, o),
        Algorithm::RandomWalk => random_walk::run(p, r, &options.random_walk, o),
        Algorithm::HillClimb => hill_climb::run(p, r, &options.hill_climb, o),
        Algorithm::Annealing => annealing::run(p, r, &options.annealing, o),
        Algorithm::BruteForce => brute_force::run(p, r, &options.brute_force, o),
        Algorithm::BranchAndBound => branch_and_bound::run(p, r, &options.branch_and_bound, o),
        Algorithm::CoarseToFine => coarse_to_fine::run(p, r, &options.coarse_to_fine, o),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A walk past its deadline stops after its first evaluation and says it is unfinished
    /// (without a gap: it bounds nothing); without a deadline it spends its budget.
    #[test]
    fn a_walk_stops_at_its_deadline() {
        let case = cases::standard(0);
        let objective = crate::metric::PsiSettings::default()
            .objective(&case.m1, &case.m2)
            .unwrap();
        let problem = case.problem(&objective);
        let request = case.request(500, 0);
        let whole = search(Algorithm::AdaptiveWalk, &problem, &request, None);
        assert_eq!((whole.evaluations, whole.unfinished), (500, None));
        let past = SearchRequest {
            deadline: Some(Instant::now()),
            ..request
        };
        for algorithm in [
            Algorithm::AdaptiveWalk,
            Algorithm::RandomWalk,
            Algorithm::HillClimb,
            Algorithm::Annealing,
            Algorithm::BruteForce,
        ] {
            let r = search(algorithm, &problem, &past, None);
            assert_eq!(
                r.unfinished,
                Some(Unfinished::at_deadline(None)),
                "{algorithm:?}"
            );
            // A walk stops after one evaluation, brute force after its first chunk.
            let most = if algorithm == Algorithm::BruteForce {
                1 << 14
            } else {
                1
            };
            assert!(r.evaluations <= most, "{algorithm:?}: {}", r.evaluations);
        }
    }

    #[test]
    fn strategy_options_read_from_toml_and_default_to_search() {
        let o: StrategyOptions =
            toml::from_str("[adaptive-walk]\nwindow = 5\n[hill-climb]\nnum_best_samples = 3\n")
                .unwrap();
        assert_eq!(o.adaptive_walk.window, 5);
        assert_eq!(o.hill_climb.num_best_samples, 3);
        assert_eq!(o.annealing, annealing::Options::default());
        assert!(toml::from_str::<StrategyOptions>("[random-walk]\nsigmaa = 1.0\n").is_err());
        let case = cases::standard(0);
        let objective = case.objective();
        let problem = case.problem(&objective);
        let request = case.request(50, 3);
        for a in [Algorithm::AdaptiveWalk, Algorithm::Annealing] {
            assert_eq!(
                search(a, &problem, &request, None),
                search_with(a, &problem, &request, &StrategyOptions::default(), None)
            );
        }
    }

    #[test]
    fn pose_error_is_measured_at_the_pivot() {
        let space = SearchSpace {
            pivot: [2.0, 1.0],
            x: [0.0, 4.0],
            y: [0.0, 2.0],
            theta: [0.0, 2.0 * PI],
            resolution: 0.1,
        };
        let truth = space.pose(1.0, 1.5, 0.3);
        let found = space.pose(1.3, 1.1, 0.3 + 1f64.to_radians());
        let (cells, rad) = space.pose_error(&found, &truth);
        assert!((cells - 5.0).abs() < 1e-9 && (rad - 1f64.to_radians()).abs() < 1e-12);
        assert!(space.is_near(&found, &truth, 5.0 + 1e-9, 1.0 + 1e-9));
        assert!(!space.is_near(&found, &truth, 4.9, 1.0 + 1e-9));
    }
}
