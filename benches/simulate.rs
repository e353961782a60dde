//! Benchmark: the built-in scenario (two robots in the 10 m arena, laser 10 Hz, physics
//! 60 Hz) for ten simulated minutes; 600× real time is < 1 s.

use criterion::{Criterion, criterion_group, criterion_main};
use mapmerge::scenario::Scenario;
use mapmerge::sim::{NoObserver, simulate};
use std::time::Duration;

fn ten_minutes(c: &mut Criterion) {
    let mut scenario = Scenario::builtin_default();
    for r in &mut scenario.sim.robots {
        r.duration_s = 600.0;
    }
    let mut g = c.benchmark_group("simulate");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    g.bench_function("default_two_robots_600s", |b| {
        b.iter(|| simulate(&scenario.sim, &mut NoObserver).map(|o| o.robots.len()))
    });
    g.finish();
}

criterion_group!(benches, ten_minutes);
criterion_main!(benches);
