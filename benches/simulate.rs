//! Benchmark: ten simulated minutes of two robots (laser 10 Hz, physics 60 Hz) in the built-in
//! scenario's 10 m arena and in a generated 12 m × 10 m yellow arena; 600× real time is < 1 s.
//! Also the generation of arenas (layout, world, reachability check).

use criterion::{Criterion, criterion_group, criterion_main};
use mapmerge::arena::{ArenaOptions, Style, generate, to_toml};
use mapmerge::scenario::Scenario;
use mapmerge::sim::{NoObserver, simulate};
use std::time::{Duration, Instant};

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

/// Two robots exploring a generated 12 m × 10 m yellow arena for 600 s, from its first and
/// last rooms; prints the real-time factor of one run before the measurement.
fn generated_arena(c: &mut Criterion) {
    let arena = generate(&ArenaOptions {
        seed: 1,
        size: [12.0, 10.0],
        style: Style::Yellow,
    })
    .expect("seed 1 generates");
    let dir = tempfile::tempdir().expect("a temporary folder");
    std::fs::write(dir.path().join("world.toml"), to_toml(&arena)).expect("world written");
    let last = &arena.rooms[arena.rooms.len() - 1].name;
    let text = format!(
        r#"world = "world.toml"
seed = 1
duration_s = 600.0
[mapping]
resolution_m = 0.05
[[robots]]
name = "papa"
type = "papa"
start = "room0"
[robots.controller]
kind = "explore"
[[robots]]
name = "mama"
type = "mama"
start = "{last}"
[robots.controller]
kind = "explore"
max_speed_mps = 0.25
"#
    );
    let scenario =
        Scenario::from_toml_str(&text, "bench:generated", dir.path()).expect("a valid scenario");
    let t = Instant::now();
    simulate(&scenario.sim, &mut NoObserver).expect("the run");
    let s = t.elapsed().as_secs_f64();
    eprintln!(
        "generated yellow 12 × 10 m, two robots, 600 s simulated: {s:.3} s, {:.0}× real time",
        600.0 / s
    );
    let mut g = c.benchmark_group("simulate");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    g.bench_function("generated_yellow_12x10_two_robots_600s", |b| {
        b.iter(|| simulate(&scenario.sim, &mut NoObserver).map(|o| o.robots.len()))
    });
    g.finish();
}

fn generation(c: &mut Criterion) {
    let mut g = c.benchmark_group("arena");
    for (style, size) in [(Style::Yellow, [12.0, 10.0]), (Style::Red, [30.0, 20.0])] {
        let options = ArenaOptions {
            seed: 1,
            size,
            style,
        };
        g.bench_function(format!("generate_{style}_{}x{}", size[0], size[1]), |b| {
            b.iter(|| generate(&options).map(|a| a.spec.boxes.len()))
        });
    }
    g.finish();
}

criterion_group!(benches, ten_minutes, generated_arena, generation);
criterion_main!(benches);
