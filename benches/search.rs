//! The five strategies of the paper's Table 1 at its budget of 2000 ψ evaluations, on the
//! 200 × 200 pair of the tests ([`cases::paper_size_pair`], the paper's ψ) and on robot0
//! against a moved robot1 from the real maps (truncated ψ, when `../shared` is present).
//! `cargo bench --bench search`. Also the merge's default, coarse-to-fine on the merge's
//! overlap-aware ψ, and the exact branch-and-bound on that ψ (the lattice optimum brute force
//! would return, with the runner-up margin), on both pairs.
//!
//! Brute force appears twice: with its lattice coarsened to fit the budget (comparable with
//! the others), and the paper's 1 cell × 4° lattice on a 40 × 40-cell, one-rotation slice of
//! the space, whose time per pose extrapolates to the full lattice (14.4 M poses for the
//! paper's maps). Success rates at this budget are measured by the `#[ignore]`d tests of
//! `tests/search_strategies.rs`.

use criterion::{Criterion, criterion_group, criterion_main};
use mapmerge::grid::{BeliefGrid, ros};
use mapmerge::merge::MergeOptions;
use mapmerge::metric::{DEFAULT_TRUNCATION_CELLS, FastPsi};
use mapmerge::search::cases::{self, PairCase};
use mapmerge::search::{self, Algorithm, brute_force};
use std::hint::black_box;

fn real_pair() -> Option<PairCase> {
    let dir = mapmerge::real_data::carpin_dir()?;
    let runs: Vec<BeliefGrid> = (0..2)
        .map(|k| ros::load_map(&dir.join(format!("robot{k}.yaml"))).ok())
        .collect::<Option<_>>()?;
    Some(cases::real_case(
        &runs,
        0,
        1,
        37f64.to_radians(),
        [2.5, 0.5],
    ))
}

fn bench_case(c: &mut Criterion, name: &str, case: &PairCase, objective: &FastPsi) {
    let problem = case.problem(objective);
    let request = case.request(2000, 0);
    let mut g = c.benchmark_group(name);
    g.sample_size(10);
    g.bench_function("hill-climb", |b| {
        b.iter(|| search::search(Algorithm::HillClimb, &problem, black_box(&request), None))
    });
    g.bench_function("annealing", |b| {
        b.iter(|| search::search(Algorithm::Annealing, &problem, black_box(&request), None))
    });
    g.bench_function("random-walk", |b| {
        b.iter(|| search::search(Algorithm::RandomWalk, &problem, black_box(&request), None))
    });
    g.bench_function("adaptive-walk", |b| {
        b.iter(|| search::search(Algorithm::AdaptiveWalk, &problem, black_box(&request), None))
    });
    let fitted = brute_force::Options {
        fit_budget: true,
        ..brute_force::Options::default()
    };
    g.bench_function("brute-force/lattice-fitted-to-2000", |b| {
        b.iter(|| brute_force::run(&problem, black_box(&request), &fitted, None))
    });
    let mut slice = request;
    let centre = slice.space.candidate(&case.truth);
    let half = 19.5 * slice.space.resolution;
    slice.space.x = [centre[0] - half, centre[0] + half];
    slice.space.y = [centre[1] - half, centre[1] + half];
    slice.space.theta = [centre[2], centre[2]];
    g.bench_function("brute-force/paper-lattice-1600-pose-slice", |b| {
        b.iter(|| search::search(Algorithm::BruteForce, &problem, black_box(&slice), None))
    });
    g.finish();
}

/// The merge's default, coarse-to-fine, and the exact branch-and-bound on the merge's
/// objective (overlap-aware ψ).
fn bench_default(c: &mut Criterion, name: &str, case: &PairCase) {
    let objective = MergeOptions::default()
        .objective(&case.m1, &case.m2)
        .expect("a valid pair");
    let problem = case.problem(&objective);
    let request = case.request(2000, 0);
    let mut g = c.benchmark_group(name);
    g.sample_size(10);
    g.bench_function("coarse-to-fine/merge-objective", |b| {
        b.iter(|| search::search(Algorithm::CoarseToFine, &problem, black_box(&request), None))
    });
    g.bench_function("branch-and-bound/merge-objective", |b| {
        b.iter(|| {
            search::search(
                Algorithm::BranchAndBound,
                &problem,
                black_box(&request),
                None,
            )
        })
    });
    g.finish();
}

fn benches(c: &mut Criterion) {
    let pair = cases::paper_size_pair();
    bench_case(c, "search_200x200", &pair, &pair.objective());
    bench_default(c, "search_200x200", &pair);
    match real_pair() {
        Some(case) => {
            let objective = case.truncated_objective(DEFAULT_TRUNCATION_CELLS);
            bench_case(c, "search_real_robot0_robot1", &case, &objective);
            bench_default(c, "search_real_robot0_robot1", &case);
        }
        None => eprintln!("skipping the real-map benchmarks: ../shared/data/real/carpin is absent"),
    }
}

criterion_group!(search, benches);
criterion_main!(search);
