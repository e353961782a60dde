//! Development aid: runs a scenario and prints per-robot statistics.
use mapmerge::scenario::Scenario;
use mapmerge::sim::{NoObserver, simulate};
use std::path::Path;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mut s = match args.get(1) {
        Some(p) => Scenario::load(Path::new(p)).unwrap_or_else(|e| panic!("{e}")),
        None => Scenario::builtin_default(),
    };
    if let Some(d) = args.get(2) {
        let d: f64 = d.parse().unwrap();
        for r in &mut s.robots {
            r.duration_s = d;
        }
    }
    let t = std::time::Instant::now();
    let out = simulate(&s, &mut NoObserver).unwrap();
    println!("{:.3} s wall", t.elapsed().as_secs_f64());
    for r in &out.robots {
        let c = r.map.counts();
        let last = r.true_trajectory.last().unwrap().pose;
        let est = r.estimated_trajectory.last().unwrap().pose;
        let dist: f64 = r
            .true_trajectory
            .windows(2)
            .map(|w| w[0].pose.translation_distance(&w[1].pose))
            .sum();
        println!(
            "{}: map {}x{} free {} occ {}; driven {:.1} m; final true ({:.2},{:.2},{:.2}) est ({:.2},{:.2},{:.2}) frame {:?}",
            r.name,
            r.map.width(),
            r.map.height(),
            c.free,
            c.occupied,
            dist,
            last.x,
            last.y,
            last.theta,
            est.x,
            est.y,
            est.theta,
            r.frame_in_world
        );
    }
}
