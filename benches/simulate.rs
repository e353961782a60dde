//! Benchmarks: ten simulated minutes of two robots (laser 10 Hz, physics 60 Hz) in the
//! built-in 10 m arena, where 600× real time is < 1 s; and, with the real E5 map under
//! `../shared` (skipped with a message when absent), a world built from its 1585 × 1585
//! image — load, rectangle cover, collider insertion — and ten minutes of two robots in
//! that building (explorers, or loops), where 200× real time is < 3 s. Also ten minutes of
//! two robots in a generated 12 m × 10 m yellow arena, and the generation of arenas (layout,
//! world, reachability check).

use criterion::{Criterion, criterion_group, criterion_main};
use mapmerge::arena::{ArenaOptions, Style, generate, to_toml};
use mapmerge::real_data::real_data_dir;
use mapmerge::scenario::Scenario;
use mapmerge::sim::image_walls::{UnknownCells, WallImage};
use mapmerge::sim::world::World;
use mapmerge::sim::{NoObserver, simulate};
use rapier2d::prelude::ColliderSet;
use std::hint::black_box;
use std::path::{Path, PathBuf};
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

/// A world file for `E5_01` 35 cm inside an 80 m arena, with `unknown` (`"wall"` closes the
/// building).
fn e5_world(dir: &Path, data: &Path, unknown: &str) -> std::io::Result<PathBuf> {
    let file = dir.join(if unknown == "wall" {
        "e5.toml".to_string()
    } else {
        format!("e5_{unknown}.toml")
    });
    std::fs::write(
        &file,
        format!(
            "name = \"e5\"\n[arena]\nwidth = 80.0\nheight = 80.0\n[image]\nmap = {:?}\n\
             offset = [0.35, 0.35]\nunknown = \"{unknown}\"\n",
            data.join("halmstad-e5/E5_01.yaml").display().to_string()
        ),
    )?;
    Ok(file)
}

/// Two robots in the closed E5 building for ten minutes, exploring from the main hall
/// (`tests/e5_pair.toml`); with [`E5_LOOPS`], each drives a loop in the hall instead (the
/// simulator without the explorer's planning).
const E5_PAIR: &str = include_str!("../tests/e5_pair.toml");

const E5_LOOPS: &str = r#"
[robots.controller]
kind = "waypoints"
repeat = true
"#;

fn e5_building(c: &mut Criterion) {
    let Some(data) = real_data_dir() else { return };
    let dir = tempfile::tempdir().expect("a temporary folder");
    let yaml = data.join("halmstad-e5/E5_01.yaml");
    let mut g = c.benchmark_group("e5_world");
    g.sample_size(10).measurement_time(Duration::from_secs(5));
    for (unknown, mode) in [("free", UnknownCells::Free), ("wall", UnknownCells::Wall)] {
        let file = e5_world(dir.path(), &data, unknown).expect("the E5 world written");
        g.bench_function(format!("load_image_{unknown}"), |b| {
            b.iter(|| WallImage::load(&yaml, mode).map(|w| w.wall_cells()))
        });
        let img = WallImage::load(&yaml, mode).expect("E5_01 loads");
        g.bench_function(format!("rectangles_{unknown}"), |b| {
            b.iter(|| img.rectangles().len())
        });
        g.bench_function(format!("world_file_{unknown}"), |b| {
            b.iter(|| World::load(&file).map(|w| w.obstacles.len()))
        });
        let world = World::load(&file).expect("the E5 world loads");
        g.bench_function(format!("add_colliders_{unknown}"), |b| {
            b.iter(|| {
                let mut set = ColliderSet::new();
                world.add_colliders(&mut set);
                black_box(set.len())
            })
        });
        eprintln!(
            "E5_01, unknown = \"{unknown}\": {} wall cells, {} rectangles",
            img.wall_cells(),
            img.rectangles().len()
        );
    }
    g.finish();
    let explore = E5_PAIR.to_string();
    let mut loops = E5_PAIR.to_string();
    for (name, points) in [
        (
            "mama",
            "[[36.0, 40.75], [36.0, 47.0], [29.15, 47.0], [29.15, 40.75]]",
        ),
        (
            "papa",
            "[[45.0, 45.25], [45.0, 38.0], [40.15, 38.0], [40.15, 45.25]]",
        ),
    ] {
        let at = loops
            .find(&format!("name = \"{name}\""))
            .expect("the robot");
        let end = loops[at..].find("\n[[").map_or(loops.len(), |k| at + k);
        loops.insert_str(end, &format!("{E5_LOOPS}points = {points}\n"));
    }
    let mut g = c.benchmark_group("simulate");
    g.sample_size(10).measurement_time(Duration::from_secs(60));
    for (name, text) in [
        ("e5_two_robots_600s", explore),
        ("e5_two_loops_600s", loops),
    ] {
        let file = dir.path().join(format!("{name}.toml"));
        std::fs::write(&file, text).expect("the E5 scenario written");
        let scenario = Scenario::load(&file).unwrap_or_else(|e| panic!("{e}"));
        g.bench_function(name, |b| {
            b.iter(|| simulate(&scenario.sim, &mut NoObserver).map(|o| o.robots.len()))
        });
    }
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

criterion_group!(
    benches,
    ten_minutes,
    e5_building,
    generated_arena,
    generation
);
criterion_main!(benches);
