//! The scale benchmark's times under criterion (`cargo bench --bench scale`): the default merge
//! of the synthetic pairs of [`mapmerge::scale`] from 200 to 1600 cells a side and the exact
//! branch-and-bound on the 200-cell pair, each on 1 and on 2 threads, and both on the real
//! robot0 run against robot1 turned 143°, and the default merge of the E5 office floor at
//! 0.05 m (`E5_01` against `E5_02` turned 291.7° on its canvas, the development set's
//! `e5-0.05/E5_01-E5_02`) (both when `../shared` is present). Peak memory, the 3200-cell
//! pair, the fitted exponent and the plot come from `mapmerge scale`.

use criterion::{Criterion, criterion_group, criterion_main};
use mapmerge::grid::{BeliefGrid, ros};
use mapmerge::merge::{MergeOptions, merge_maps};
use mapmerge::scale::synthetic_pair;
use mapmerge::search::Algorithm;
use mapmerge::search::cases::{self, PairCase};
use std::hint::black_box;
use std::time::Duration;

/// Merges `case` with `algorithm` on `threads` threads, as one criterion benchmark.
fn bench_merge(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    case: &PairCase,
    algorithm: Algorithm,
    threads: usize,
) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool");
    let options = MergeOptions {
        algorithm,
        ..MergeOptions::default()
    };
    let maps = [case.m1.clone(), case.m2.clone()];
    g.bench_function(format!("{name}/{}/{threads}t", algorithm.name()), |b| {
        b.iter(|| pool.install(|| merge_maps(black_box(&maps), &options, None).unwrap()))
    });
}

fn synthetic(c: &mut Criterion) {
    let mut g = c.benchmark_group("scale");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(20));
    for side in [200, 400, 800, 1600] {
        let case = synthetic_pair(side);
        for threads in [1, 2] {
            bench_merge(
                &mut g,
                &format!("synthetic-{side}"),
                &case,
                Algorithm::CoarseToFine,
                threads,
            );
            if side == 200 {
                bench_merge(
                    &mut g,
                    &format!("synthetic-{side}"),
                    &case,
                    Algorithm::BranchAndBound,
                    threads,
                );
            }
        }
    }
    g.finish();
}

fn real(c: &mut Criterion) {
    let Some(dir) = mapmerge::real_data::carpin_dir() else {
        return;
    };
    let runs: Vec<BeliefGrid> = (0..2)
        .map(|k| ros::load_map(&dir.join(format!("robot{k}.yaml"))).expect("a real run"))
        .collect();
    let case = cases::real_case(&runs, 0, 1, 143f64.to_radians(), [2.5, 0.5]);
    let mut g = c.benchmark_group("scale");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(20));
    for threads in [1, 2] {
        for algorithm in [Algorithm::CoarseToFine, Algorithm::BranchAndBound] {
            bench_merge(&mut g, "carpin-robot0-robot1", &case, algorithm, threads);
        }
    }
    g.finish();
}

/// The building pair of the speed target: the E5 floor at 0.05 m (1527 × 852 cells) against
/// another map of it moved by 291.7° and (0.32, 1.29) m about its known centre, as the
/// development set's `e5-0.05/E5_01-E5_02` (b on a 2242 × 2242 canvas).
fn building(c: &mut Criterion) {
    let Some(dir) = mapmerge::real_data::real_data_dir() else {
        return;
    };
    let load = |name: &str| {
        ros::load_map(&dir.join("halmstad-e5").join(format!("{name}.yaml"))).expect("an E5 map")
    };
    let (a, b) = (load("E5_01"), load("E5_02"));
    let moved = cases::rotation_about(cases::known_centre(&b), 291.7f64.to_radians(), [0.32, 1.29]);
    let case = PairCase {
        m1: a,
        m2: cases::moved_view(&b, &moved),
        // The move alone (the refined annotation left out): the bench does not score.
        truth: moved,
    };
    let mut g = c.benchmark_group("scale");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(20));
    for threads in [1, 2] {
        bench_merge(
            &mut g,
            "e5-building",
            &case,
            Algorithm::CoarseToFine,
            threads,
        );
    }
    g.finish();
}

criterion_group!(benches, synthetic, real, building);
criterion_main!(benches);
