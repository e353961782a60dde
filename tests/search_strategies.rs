//! The five strategies of the paper's Table 1 on the real maps of `../shared/data/real/carpin`
//! and on the 200 × 200 pair of the benchmarks: recovery of known poses (within 2 cells and
//! 1°) and success rates at the paper's budget of 2000 ψ evaluations.
//!
//! The real cases are a run against a moved copy of itself (robot0) and of another run
//! (robot1 against a moved robot0). The runs are stored only roughly in one frame, 2.5–9
//! cells and up to 2° apart; the truths include that measured alignment
//! ([`cases::REAL_ALIGNMENT`]). The real cases minimise truncated ψ (distances capped at
//! [`DEFAULT_TRUNCATION_CELLS`], what `mapmerge bench` minimises): with the paper's ψ the
//! optimum of robot1 against moved robot0 lies 2.5 cells and 1.75° from the truth, outside the
//! tolerance, so no strategy could pass there.
//!
//! The real-map tests skip with a message when `../shared` is absent and fail under CI
//! ([`mapmerge::real_data`]). Each default test runs a few seeds; the
//! 20-seed measurements are `#[ignore]`d (minutes in the dev profile):
//! `cargo test --test search_strategies -- --ignored --nocapture`.

use mapmerge::grid::{BeliefGrid, ros};
use mapmerge::merge::MergeOptions;
use mapmerge::metric::DEFAULT_TRUNCATION_CELLS;
use mapmerge::search::branch_and_bound;
use mapmerge::search::cases::{self, PairCase};
use mapmerge::search::clamped::clamped_tables;
use mapmerge::search::correlate::{Correlation, CorrelationCells, TranslationBox, correlate};
use mapmerge::search::lattice::Lattice;
use mapmerge::search::{Algorithm, SearchRequest, search};
use rayon::prelude::*;
use std::path::PathBuf;

const STOCHASTIC: [(&str, Algorithm); 4] = [
    ("hill-climb", Algorithm::HillClimb),
    ("annealing", Algorithm::Annealing),
    ("random-walk", Algorithm::RandomWalk),
    ("adaptive-walk", Algorithm::AdaptiveWalk),
];

fn real_dir() -> Option<PathBuf> {
    mapmerge::real_data::carpin_dir()
}

/// robot0 against a moved copy of itself, robot1 against a moved copy of robot0.
fn real_cases() -> Option<Vec<(&'static str, PairCase)>> {
    let d = real_dir()?;
    let runs: Vec<BeliefGrid> = (0..2)
        .map(|k| ros::load_map(&d.join(format!("robot{k}.yaml"))).expect("a readable real map"))
        .collect();
    Some(vec![
        (
            "robot0 vs moved robot0",
            cases::real_case(&runs, 0, 0, 251f64.to_radians(), [1.5, -2.0]),
        ),
        (
            "robot1 vs moved robot0",
            cases::real_case(&runs, 1, 0, 143f64.to_radians(), [-2.0, 1.0]),
        ),
    ])
}

/// The success rate of `run` (default options) on `case` over `seeds` at budget 2000, printed.
fn rate(label: &str, name: &str, case: &PairCase, cap: f32, seeds: u64, run: Algorithm) -> f64 {
    let (r, _) =
        cases::success_rate_with(std::slice::from_ref(case), cap, 0..seeds, 2000, |p, q| {
            search(run, p, q, None)
        });
    eprintln!("{label}: {name}: success rate {r:.2} over {seeds} seeds at budget 2000");
    r
}

#[test]
fn brute_force_recovers_the_real_poses() {
    // The paper's 1 cell × 4° lattice in a box of ±10 cells and ±8° around the truth (the
    // whole 450 × 300 space is ~40 M poses), the truth's rotation on the lattice.
    let Some(cases) = real_cases() else { return };
    for (name, case) in &cases {
        let objective = case.truncated_objective(DEFAULT_TRUNCATION_CELLS);
        let problem = case.problem(&objective);
        let mut space = case.space();
        let c = space.candidate(&case.truth);
        let (d, a) = (10.0 * space.resolution, 8f64.to_radians());
        space.x = [c[0] - d, c[0] + d];
        space.y = [c[1] - d, c[1] + d];
        space.theta = [c[2] - a, c[2] + a];
        let request = SearchRequest {
            space,
            budget: 0,
            seed: 0,
            deadline: None,
        };
        let r = search(Algorithm::BruteForce, &problem, &request, None);
        assert_eq!(r.evaluations, 21 * 21 * 5);
        assert!(
            case.is_recovered(&r.best.pose, 2.0, 1.0),
            "{name}: {:?} vs {:?}",
            r.best.pose,
            case.truth
        );
    }
}

/// Coarse-to-fine (the merge default, deterministic) on the merge's objective: the real cases
/// (when present), the built synthetic cases and the 200 × 200 pair, within 2 cells and 1°.
#[test]
fn coarse_to_fine_recovers_real_and_built_poses() {
    let mut all: Vec<(String, PairCase)> = real_cases()
        .unwrap_or_default()
        .into_iter()
        .map(|(n, c)| (n.to_string(), c))
        .collect();
    for i in 0..4 {
        all.push((format!("standard case {i}"), cases::standard(i)));
    }
    all.push(("paper-size pair".into(), cases::paper_size_pair()));
    let options = MergeOptions::default();
    for (name, case) in &all {
        let objective = options.objective(&case.m1, &case.m2).unwrap();
        let problem = case.problem(&objective);
        let request = case.request(2000, 0);
        let r = search(Algorithm::CoarseToFine, &problem, &request, None);
        assert!(
            case.is_recovered(&r.best.pose, 2.0, 1.0),
            "{name}: found {:?}, truth {:?}",
            r.best.pose,
            case.truth
        );
        let margin = r.runner_up_margin.expect("coarse-to-fine reports a margin");
        eprintln!(
            "coarse-to-fine: {name}: recovered with {} evaluations, runner-up margin {margin:.3}",
            r.evaluations
        );
    }
}

/// Exact branch-and-bound on the merge's objective: the real cases (when present), the
/// 200 × 200 pair and the spurious scenario's simulated pair (a flat ψ landscape, where an
/// incumbent from the bounds alone is 0.6 above the optimum and the search does not end in
/// minutes), within 2 cells and 1° (3 cells and 2° for the spurious pair), with a runner-up margin, and
/// with at least 1000 times fewer ψ evaluations than its lattice has poses.
#[test]
fn branch_and_bound_recovers_real_and_built_poses() {
    // (name, case, tolerance: cells and degrees)
    let mut all: Vec<(String, PairCase, [f64; 2])> = real_cases()
        .unwrap_or_default()
        .into_iter()
        .map(|(n, c)| (n.to_string(), c, [2.0, 1.0]))
        .collect();
    all.push((
        "paper-size pair".into(),
        cases::paper_size_pair(),
        [2.0, 1.0],
    ));
    // The spurious scenario's pair, prepared as the merge prepares its maps.
    let spurious = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/spurious.toml");
    let simulated = mapmerge::bench::cases_from_scenario(std::path::Path::new(spurious))
        .expect("the library's scenario simulates");
    let merge = MergeOptions::default();
    let prepared = |m: &BeliefGrid| merge.prepared(&m.crop_to_known(0).expect("known cells"));
    let first = &simulated[0];
    // Its spurious returns put ψ's optimum 2.2 cells and 0.4° off the truth (where map 2's
    // centre lands): the bench's tolerance, 3 cells and 2°.
    all.push((
        "spurious scenario".into(),
        PairCase {
            m1: prepared(&first.m1),
            m2: prepared(&first.m2),
            truth: first.truth,
        },
        [3.0, 2.0],
    ));
    let options = MergeOptions::default();
    for (name, case, [cells, degrees]) in &all {
        let objective = options.objective(&case.m1, &case.m2).unwrap();
        let problem = case.problem(&objective);
        let request = case.request(2000, 0);
        let (r, stats) = branch_and_bound::run_with_stats(
            &problem,
            &request,
            &branch_and_bound::Options::default(),
            None,
        );
        assert!(
            case.is_recovered(&r.best.pose, *cells, *degrees),
            "{name}: found {:?}, truth {:?}, off by {:?} (cells, radians)",
            r.best.pose,
            case.truth,
            case.space().pose_error(&r.best.pose, &case.truth)
        );
        assert!(r.runner_up_margin.is_some());
        assert!(
            r.evaluations as u64 * 1000 < stats.lattice_size,
            "{name}: {} evaluations, {} poses",
            r.evaluations,
            stats.lattice_size
        );
        eprintln!(
            "branch-and-bound: {name}: {} evaluations of {} lattice poses, margin {:.3}",
            r.evaluations,
            stats.lattice_size,
            r.runner_up_margin.unwrap()
        );
    }
}

/// The lattice optimum of branch-and-bound is the least ψ over its whole lattice: every
/// pose of the 200 × 200 pair's lattice (115 M) scored by correlation.
#[test]
#[ignore = "every pose of a 112 M-pose lattice: 80 s in release on two cores, minutes in the dev profile"]
fn branch_and_bound_equals_the_exhaustive_correlation_on_the_paper_size_pair() {
    let case = cases::paper_size_pair();
    let objective = MergeOptions::default()
        .objective(&case.m1, &case.m2)
        .unwrap();
    let problem = case.problem(&objective);
    let request = case.request(2000, 0);
    let (_, stats) = branch_and_bound::run_with_stats(
        &problem,
        &request,
        &branch_and_bound::Options::default(),
        None,
    );
    let best = stats.lattice_best.expect("a lattice winner").evaluation.psi;
    let lattice = Lattice::new(&request.space, &case.m1, &case.m2);
    let tables = clamped_tables::<f32>(&objective).expect("overlap-aware");
    let all = TranslationBox::all(&lattice);
    let cells = CorrelationCells::new(&objective, all, 1);
    // The correlation's least ψ per rotation, and where.
    let minima: Vec<(f64, usize, usize)> = (0..lattice.ntheta)
        .into_par_iter()
        .map(|k| {
            let correlation = Correlation {
                fast: &objective,
                tables: &tables,
                lattice: &lattice,
                k,
                cells: &cells,
            };
            let psi = correlate(&correlation);
            let (n, &v) = psi
                .iter()
                .enumerate()
                .min_by(|x, y| x.1.total_cmp(y.1))
                .expect("poses");
            (v, k, n)
        })
        .collect();
    let &(correlated, k, n) = minima
        .iter()
        .min_by(|x, y| x.0.total_cmp(&y.0))
        .expect("rotations");
    let pose = lattice.pose(k, n % all.na(), n / all.na());
    let exact = mapmerge::metric::Objective::evaluate(&objective, &pose).psi;
    eprintln!(
        "branch-and-bound lattice optimum {best}, exhaustive correlation {correlated} (its pose: {exact})"
    );
    // No lattice pose beats the branch-and-bound optimum, and the correlation agrees with it
    // (the correlation adds in f32 and may land a cell within rounding of an edge differently).
    assert!(best <= exact, "{best} > {exact}");
    assert!((best - correlated).abs() < 1e-3, "{best} vs {correlated}");
}

#[test]
fn adaptive_walk_recovers_the_real_poses() {
    // Four seeds per case (each run is ~1 s in the dev profile): 3 of 4 recover robot0
    // against its moved copy, 1 of 4 robot1 against moved robot0 (20 seeds: 0.65 and 0.30,
    // see `success_rates_on_the_real_maps`).
    let Some(cases) = real_cases() else { return };
    for ((name, case), min) in cases.iter().zip([0.5, 0.25]) {
        let r = rate(
            "adaptive-walk",
            name,
            case,
            DEFAULT_TRUNCATION_CELLS,
            4,
            Algorithm::AdaptiveWalk,
        );
        assert!(r >= min, "adaptive-walk on {name}: {r} < {min}");
    }
}

#[test]
#[ignore = "20 seeds × 4 strategies × 2 real cases: about 3 minutes; run with --ignored"]
fn success_rates_on_the_real_maps() {
    // Measured (truncated ψ, budget 2000, seeds 0..20):
    //
    // | case | hill-climb | annealing | random-walk | adaptive-walk |
    // | --- | --- | --- | --- | --- |
    // | robot0 vs moved robot0 | 0.00 | 0.00 | 0.00 | 0.65 |
    // | robot1 vs moved robot0 | 0.00 | 0.05 | 0.05 | 0.30 |
    //
    // The real search space is large (about 980 × 780 cells × 1700 rotation units) and
    // truncated ψ's basin narrow (a few cells): at the paper's budget only the adaptive walk
    // finds it. Hill climbing's one-cell steps do not even finish one climb.
    // Asserted: the adaptive walk's rate reaches its minimum, and no other strategy does
    // better than a fifth of it or than 0.15.
    let Some(cases) = real_cases() else { return };
    for ((name, case), min) in cases.iter().zip([0.55, 0.2]) {
        let rates = stochastic_rates(name, case, DEFAULT_TRUNCATION_CELLS);
        let walk = rates[3];
        assert!(walk >= min, "adaptive-walk on {name}: {walk} < {min}");
        for ((label, _), r) in STOCHASTIC.iter().zip(rates).take(3) {
            assert!(r <= 0.15, "{label} on {name}: {r} > 0.15");
        }
    }
}

/// The success rates of the four stochastic strategies (in `STOCHASTIC`'s order) over 20
/// seeds.
fn stochastic_rates(name: &str, case: &PairCase, cap: f32) -> Vec<f64> {
    STOCHASTIC
        .iter()
        .map(|(label, run)| rate(label, name, case, cap, 20, *run))
        .collect()
}

#[test]
fn adaptive_walk_on_the_paper_size_pair() {
    // The 200 × 200 pair of the benchmarks with the paper's ψ, eight seeds: measured 5 of 8
    // (0.85 over 20 seeds, see `success_rates_on_the_paper_size_pair`).
    let case = cases::paper_size_pair();
    let r = rate(
        "adaptive-walk",
        "200 × 200 pair",
        &case,
        f32::INFINITY,
        8,
        Algorithm::AdaptiveWalk,
    );
    assert!(r >= 0.5, "{r}");
}

#[test]
#[ignore = "20 seeds × 4 strategies × 2 objectives on the 200 × 200 pair: about 2 minutes"]
fn success_rates_on_the_paper_size_pair() {
    // Measured (budget 2000, seeds 0..20):
    //
    // | ψ | hill-climb | annealing | random-walk | adaptive-walk |
    // | --- | --- | --- | --- | --- |
    // | the paper's | 0.20 | 0.70 | 0.40 | 0.85 |
    // | truncated at 6 cells | 0.15 | 0.15 | 0.00 | 0.55 |
    //
    // Asserted: each rate reaches its minimum (random walk under truncated ψ: at most 0.1,
    // below the adaptive walk's), and the adaptive walk beats every other strategy.
    let case = cases::paper_size_pair();
    let minimum = [
        (f32::INFINITY, [0.1, 0.6, 0.3, 0.75]),
        (DEFAULT_TRUNCATION_CELLS, [0.05, 0.05, -1.0, 0.45]),
    ];
    for (cap, mins) in minimum {
        let rates = stochastic_rates(&format!("200 × 200 pair, cap {cap}"), &case, cap);
        for (((label, _), r), min) in STOCHASTIC.iter().zip(&rates).zip(mins) {
            if min < 0.0 {
                assert!(*r <= 0.1, "{label}, cap {cap}: {r} > 0.1");
            } else {
                assert!(*r >= min, "{label}, cap {cap}: {r} < {min}");
            }
            assert!(
                *label == "adaptive-walk" || *r < rates[3],
                "{label}, cap {cap}: {r} is not below the adaptive walk's {}",
                rates[3]
            );
        }
    }
}
