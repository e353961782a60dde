//! Distance maps and ψ (reference vs fast) on the paper's map size (200 × 200) and on the real
//! 450 × 300 maps (when ../shared is present). `cargo bench --bench metric`.

use criterion::{Criterion, criterion_group, criterion_main};
use mapmerge::geometry::Pose2;
use mapmerge::grid::{BeliefGrid, CellClass, ros};
use mapmerge::metric::{DistanceKind, DistanceMap, FastPsi, Objective, psi_reference};
use mapmerge::synthetic::{keep_window, moved_copy, rooms};
use std::hint::black_box;

/// Two half-overlapping views of one 200 × 200 world, the second moved (the paper's case).
fn paper_pair() -> (BeliefGrid, BeliefGrid, Pose2) {
    let world = rooms(200, 200, 0.05, 42);
    let truth = Pose2::new(0.4, -0.3, 0.5);
    let m1 = keep_window(&world, 0, 0, 130, 200);
    let m2 = keep_window(&moved_copy(&world, &truth), 70, 0, 200, 200);
    (m1, m2, truth)
}

fn real_pair() -> Option<(BeliefGrid, BeliefGrid, Pose2)> {
    let dir = mapmerge::real_data::carpin_dir()?;
    let a = ros::load_map(&dir.join("robot0.yaml")).ok()?;
    let b = ros::load_map(&dir.join("robot1.yaml")).ok()?;
    Some((a, b, Pose2::new(0.2, -0.1, 0.05)))
}

fn bench_pair(c: &mut Criterion, name: &str, m1: &BeliefGrid, m2: &BeliefGrid, pose: &Pose2) {
    let mut g = c.benchmark_group(name);
    for (label, kind) in [
        ("manhattan", DistanceKind::Manhattan),
        ("euclidean", DistanceKind::Euclidean),
    ] {
        g.bench_function(format!("distance_map/{label}"), |b| {
            b.iter(|| DistanceMap::of_grid(black_box(m1), CellClass::Occupied, kind))
        });
        let fast = FastPsi::new(m1, m2, kind).expect("comparable maps");
        g.bench_function(format!("psi_fast/{label}"), |b| {
            b.iter(|| fast.evaluate(black_box(pose)))
        });
        g.bench_function(format!("psi_reference/{label}"), |b| {
            b.iter(|| psi_reference(black_box(m1), black_box(m2), black_box(pose), kind))
        });
        g.bench_function(format!("psi_fast_prepare/{label}"), |b| {
            b.iter(|| FastPsi::new(black_box(m1), black_box(m2), kind))
        });
    }
    g.finish();
}

fn benches(c: &mut Criterion) {
    let (m1, m2, truth) = paper_pair();
    bench_pair(c, "200x200", &m1, &m2, &truth);
    match real_pair() {
        Some((a, b, p)) => bench_pair(c, "real_450x300", &a, &b, &p),
        None => eprintln!("skipping the real-map benchmarks: ../shared/data/real/carpin is absent"),
    }
}

criterion_group! {
    name = metric;
    config = Criterion::default().sample_size(30);
    targets = benches
}
criterion_main!(metric);
