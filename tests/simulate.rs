//! Simulated rescue arena: laser, odometry and compass models against analytic truth, robots
//! that never enter walls, reproducible maps (golden hashes), and `mapmerge simulate`'s outputs.

use mapmerge::geometry::Pose2;
use mapmerge::grid::BeliefGrid;
use mapmerge::scenario::Scenario;
use mapmerge::sim::{NoObserver, ScanFrame, SimObserver, SimOutput, grid_hash, simulate};
use std::path::Path;

fn load(name: &str) -> Scenario {
    Scenario::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(name),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

fn with_duration(mut s: Scenario, d: f64) -> Scenario {
    for r in &mut s.sim.robots {
        r.duration_s = d;
    }
    s
}

/// Noise-free sensors for every robot.
fn perfect(mut s: Scenario) -> Scenario {
    s.sim = mapmerge::sim::audit::with_perfect_sensors(s.sim);
    s
}

struct Penetration<'a> {
    scenario: &'a Scenario,
    worst: f64,
    steps: usize,
}

impl SimObserver for Penetration<'_> {
    fn on_physics_step(&mut self, _t: f64, poses: &[Pose2]) {
        self.steps += 1;
        for (r, p) in self.scenario.sim.robots.iter().zip(poses) {
            let d = self
                .scenario
                .sim
                .world
                .penetration(p, r.kind.half_extents_m());
            self.worst = self.worst.max(d);
        }
    }
}

fn assert_never_inside_walls(name: &str, seconds: f64) {
    let s = with_duration(load(name), seconds);
    let mut obs = Penetration {
        scenario: &s,
        worst: 0.0,
        steps: 0,
    };
    let out = simulate(&s.sim, &mut obs).unwrap();
    assert_eq!(obs.steps, (seconds * 60.0).round() as usize);
    // Rapier allows a few millimetres of contact overlap; passing through would be ≥ 5 cm.
    assert!(
        obs.worst < 0.015,
        "{name}: a footprint went {} m into a wall",
        obs.worst
    );
    // And the robots did move around.
    for r in &out.robots {
        let driven: f64 = r
            .true_trajectory
            .windows(2)
            .map(|w| w[0].pose.translation_distance(&w[1].pose))
            .sum();
        assert!(driven > 2.0, "{name}: {} drove only {driven} m", r.name);
    }
}

#[test]
fn no_robot_ever_inside_a_wall_orange() {
    assert_never_inside_walls("orange_pair.toml", 60.0);
}

#[test]
fn no_robot_ever_inside_a_wall_red() {
    assert_never_inside_walls("red_pair.toml", 60.0);
}

const SQUARE_ROOM: &str = r#"
name = "square"
[arena]
width = 4.0
height = 4.0
boundary_thickness = 0.1
"#;

struct Scans(Vec<(usize, Vec<Option<f64>>, Pose2)>);

impl SimObserver for Scans {
    fn on_scan(&mut self, s: &ScanFrame) {
        self.0.push((s.robot, s.ranges.to_vec(), s.truth));
    }
}

/// Distance from `p` along direction `a` to the inner faces of the square room.
fn room_distance(p: [f64; 2], a: f64) -> f64 {
    let (s, c) = a.sin_cos();
    let mut best = f64::INFINITY;
    for (lo, hi, d, v) in [(0.1, 3.9, c, p[0]), (0.1, 3.9, s, p[1])] {
        if d > 1e-12 {
            best = best.min((hi - v) / d);
        } else if d < -1e-12 {
            best = best.min((lo - v) / d);
        }
    }
    best
}

fn room_scenario(extra_robot: bool, quantisation: f64) -> Scenario {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("square.toml"), SQUARE_ROOM).unwrap();
    let mut text = format!(
        r#"
world = "square.toml"
duration_s = 0.5
[sensors.laser]
range_noise_m = 0.0
spurious_prob = 0.0
dropout_prob = 0.0
quantisation_m = {quantisation}
max_range_m = 5.0
[[robots]]
name = "a"
type = "mama"
start = {{ x = 1.3, y = 1.7, theta_deg = 20.0 }}
[robots.controller]
kind = "idle"
"#
    );
    if extra_robot {
        text.push_str(
            r#"
[[robots]]
name = "b"
type = "papa"
start = { x = 2.8035, y = 2.2472, theta_deg = 20.0 }
[robots.controller]
kind = "idle"
"#,
        );
    }
    Scenario::from_toml_str(&text, "room.toml", dir.path()).unwrap()
}

#[test]
fn laser_ranges_match_analytic_distances() {
    for q in [0.0, 0.01] {
        let s = room_scenario(false, q);
        let mut scans = Scans(Vec::new());
        simulate(&s.sim, &mut scans).unwrap();
        assert!(scans.0.len() >= 5);
        let (_, ranges, truth) = &scans.0[0];
        assert_eq!(ranges.len(), 91);
        let sensor = truth.compose(&Pose2::new(0.1, 0.0, 0.0));
        for (k, r) in ranges.iter().enumerate() {
            let a = sensor.theta + (-81.0 + 1.8 * k as f64).to_radians();
            let expected = room_distance([sensor.x, sensor.y], a);
            let r = r.unwrap_or_else(|| panic!("beam {k} has no return"));
            let tol = if q > 0.0 { 0.005 + 1e-4 } else { 2e-4 };
            assert!(
                (r - expected).abs() <= tol,
                "q={q} beam {k}: measured {r}, exact {expected}"
            );
            if q > 0.0 {
                assert!(((r / q).round() * q - r).abs() < 1e-9, "quantised to 1 cm");
            }
        }
    }
}

#[test]
fn laser_sees_the_other_robot_but_not_itself() {
    let s = room_scenario(true, 0.0);
    let mut scans = Scans(Vec::new());
    simulate(&s.sim, &mut scans).unwrap();
    let (_, ranges, truth) = scans.0.iter().find(|(r, _, _)| *r == 0).unwrap();
    // The middle beam (0°) points along the robot's heading at the papa goose, which has
    // the same heading and sits on that line: it hits b's rear face, 0.225 m behind b's centre.
    let sensor = truth.compose(&Pose2::new(0.1, 0.0, 0.0));
    let b = s.sim.robots[1].start;
    let (sn, cs) = sensor.theta.sin_cos();
    let along = (b.x - sensor.x) * cs + (b.y - sensor.y) * sn;
    let mid = ranges[45].unwrap();
    assert!(
        (mid - (along - 0.225)).abs() < 0.01,
        "hit {mid}, expected {}",
        along - 0.225
    );
    // Without robot b the same beam reaches the far wall.
    assert!(room_distance([sensor.x, sensor.y], sensor.theta) > along + 0.5);
    // No beam returns a near-zero range (its own body is excluded).
    assert!(ranges.iter().flatten().all(|&r| r > 0.3));
}

#[test]
fn wheel_bias_drifts_the_heading_with_the_expected_sign_and_size() {
    let text = r#"
world = "yellow"
duration_s = 40.0
[sensors.odometry]
trans_noise = 0.0
rot_noise_per_rot = 0.0
rot_noise_per_dist = 0.0
wheel_radius_bias = 0.01
[sensors.compass]
weight = 0.0
noise_deg = 0.0
[[robots]]
name = "p"
type = "papa"
start = { x = 0.8, y = 4.0, theta_deg = 0.0 }
[robots.controller]
kind = "waypoints"
points = [[10.0, 4.0]]
"#;
    let s = Scenario::from_toml_str(text, "bias.toml", Path::new(".")).unwrap();
    let out = simulate(&s.sim, &mut NoObserver).unwrap();
    let r = &out.robots[0];
    let t = r.true_trajectory.last().unwrap().pose;
    let e = r.estimated_trajectory.last().unwrap().pose;
    let driven = t.x - 0.8;
    assert!(driven > 8.0, "drove {driven} m");
    // Heading error: estimate minus truth, the map frame being the start frame here.
    let err = e.theta - t.theta;
    let expected = -0.01 / 0.36 * driven;
    assert!(
        (err - expected).abs() < 0.25 * expected.abs(),
        "heading drift {err} rad, expected about {expected}"
    );
}

#[test]
fn odometry_noise_scales_the_error_over_seeds() {
    let base = r#"
world = "yellow"
duration_s = 25.0
[sensors.odometry]
trans_noise = NOISE
rot_noise_per_rot = 0.0
rot_noise_per_dist = 0.0
wheel_radius_bias = 0.0
[sensors.compass]
weight = 0.0
noise_deg = 0.0
[[robots]]
name = "p"
type = "papa"
start = { x = 0.8, y = 4.0, theta_deg = 0.0 }
[robots.controller]
kind = "waypoints"
points = [[7.0, 4.0]]
"#;
    let spread = |noise: f64| {
        let mut errs = Vec::new();
        for seed in 0..12 {
            let mut s = Scenario::from_toml_str(
                &base.replace("NOISE", &noise.to_string()),
                "n.toml",
                Path::new("."),
            )
            .unwrap();
            s.sim.seed = seed;
            let out = simulate(&s.sim, &mut NoObserver).unwrap();
            let r = &out.robots[0];
            let t = r.true_trajectory.last().unwrap().pose;
            let e = r.estimated_trajectory.last().unwrap().pose;
            errs.push((t.x - 0.8) - e.x);
        }
        (errs.iter().map(|x| x * x).sum::<f64>() / errs.len() as f64).sqrt()
    };
    let small = spread(0.01);
    let large = spread(0.04);
    // ~6 m driven: expected σ = k·√6.
    assert!(large > 2.5 * small, "{small} vs {large}");
    assert!((large - 0.04 * 6f64.sqrt()).abs() < 0.05, "σ {large}");
}

/// Fraction of a map's occupied cells that land on (or next to) occupied truth cells when
/// placed in the world by `frame`.
fn occupied_agreement(map: &BeliefGrid, truth: &BeliefGrid, frame: &Pose2) -> f64 {
    let mut hit = 0;
    let mut total = 0;
    for j in 0..map.height() {
        for i in 0..map.width() {
            if map.get(i, j) >= 0 {
                continue;
            }
            total += 1;
            let p = frame.apply(map.cell_center(i, j));
            let Some((ti, tj)) = truth.cell_at(p) else {
                continue;
            };
            let near = (-1i64..=1).any(|di| {
                (-1i64..=1).any(|dj| {
                    let (a, b) = (ti as i64 + di, tj as i64 + dj);
                    a >= 0
                        && b >= 0
                        && (a as usize) < truth.width()
                        && (b as usize) < truth.height()
                        && truth.get(a as usize, b as usize) < 0
                })
            });
            hit += near as usize;
        }
    }
    assert!(total > 100, "map has only {total} occupied cells");
    hit as f64 / total as f64
}

#[test]
fn compass_offset_rotates_the_map_by_the_offset() {
    let mut s = perfect(with_duration(Scenario::builtin_default(), 60.0));
    s.sim.robots.truncate(1);
    s.sim.robots[0].sensors.compass.offset_deg = 15.0;
    s.sim.robots[0].sensors.compass.weight = 0.5;
    let out = simulate(&s.sim, &mut NoObserver).unwrap();
    let r = &out.robots[0];
    let start = s.sim.robots[0].start;
    let f = r.frame_in_world;
    assert!((f.theta - (-15f64).to_radians()).abs() < 1e-9, "{f:?}");
    assert!((f.x - start.x).abs() < 1e-12 && (f.y - start.y).abs() < 1e-12);
    let good = occupied_agreement(&r.map, &out.truth, &f);
    // Ignoring the rotation (placing with θ = 0) or rotating the wrong way does not fit.
    let unrotated = occupied_agreement(&r.map, &out.truth, &Pose2::new(f.x, f.y, 0.0));
    let wrong = occupied_agreement(&r.map, &out.truth, &Pose2::new(f.x, f.y, -f.theta));
    assert!(unrotated < good - 0.4, "{unrotated} vs {good}");
    assert!(wrong < good - 0.4, "{wrong} vs {good}");
}

#[test]
fn noisy_maps_still_fit_the_truth_roughly() {
    let s = with_duration(Scenario::builtin_default(), 60.0);
    let out = simulate(&s.sim, &mut NoObserver).unwrap();
    for r in &out.robots {
        let fit = occupied_agreement(&r.map, &out.truth, &r.frame_in_world);
        assert!(fit > 0.6, "{}: {fit}", r.name);
    }
}

fn hashes(out: &SimOutput) -> Vec<u64> {
    out.robots.iter().map(|r| grid_hash(&r.map)).collect()
}

#[test]
fn maps_are_reproducible_golden_hash() {
    let s = with_duration(Scenario::builtin_default(), 30.0);
    let a = simulate(&s.sim, &mut NoObserver).unwrap();
    let b = simulate(&s.sim, &mut NoObserver).unwrap();
    assert_eq!(hashes(&a), hashes(&b));
    for (ra, rb) in a.robots.iter().zip(&b.robots) {
        assert_eq!(ra.map, rb.map);
        assert_eq!(ra.estimated_trajectory, rb.estimated_trajectory);
    }
    let mut other = s.clone();
    other.sim.seed += 1;
    let c = simulate(&other.sim, &mut NoObserver).unwrap();
    assert_ne!(hashes(&a), hashes(&c), "the seed must matter");
    // Golden values: a change here means the simulation changed (update deliberately).
    assert_eq!(hashes(&a), GOLDEN.to_vec(), "golden hashes changed");
}

const GOLDEN: [u64; 2] = [17186898309791168541, 12784634890384492289];

#[test]
fn split_world_maps_do_not_overlap() {
    let s = with_duration(load("split_pair.toml"), 60.0);
    assert_eq!(s.expect.as_ref().and_then(|e| e.declined), Some(true));
    assert_eq!(s.merge.as_ref().and_then(|m| m.budget), Some(20000));
    let out = simulate(&s.sim, &mut NoObserver).unwrap();
    for (k, r) in out.robots.iter().enumerate() {
        let m = &r.map;
        for j in 0..m.height() {
            for i in 0..m.width() {
                if m.get(i, j) == 0 {
                    continue;
                }
                let p = r.frame_in_world.apply(m.cell_center(i, j));
                // Known cells stay on the robot's side of the 0.3 m wall at x = 6 (a spurious
                // ray can't pass it; allow the cells of the wall itself and drift).
                if k == 0 {
                    assert!(p[0] < 6.4, "west map reaches x = {}", p[0]);
                } else {
                    assert!(p[0] > 5.6, "east map reaches x = {}", p[0]);
                }
            }
        }
    }
}

#[test]
fn observer_sees_scans_and_maps() {
    struct Count {
        scans: usize,
        maps: usize,
        hits: usize,
    }
    impl SimObserver for Count {
        fn wants_scans(&self) -> bool {
            true
        }
        fn on_scan(&mut self, s: &ScanFrame) {
            self.scans += 1;
            assert_eq!(s.hits_world.len(), s.hits_map.len());
            self.hits += s.hits_world.len();
        }
        fn on_map(&mut self, _robot: usize, _t: f64, _map: &BeliefGrid) {
            self.maps += 1;
        }
    }
    let s = with_duration(Scenario::builtin_default(), 5.0);
    let mut c = Count {
        scans: 0,
        maps: 0,
        hits: 0,
    };
    simulate(&s.sim, &mut c).unwrap();
    assert_eq!(c.scans, 2 * 51);
    assert_eq!(c.maps, 2 * (1 + 5 + 1));
    assert!(c.hits > 1000);
}

// ---- the CLI ----

#[test]
fn simulate_cli_writes_maps_and_consistent_truth() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("short.toml");
    std::fs::write(
        &scenario,
        std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml"),
        )
        .unwrap()
        .replace("duration_s = 240.0", "duration_s = 8.0"),
    )
    .unwrap();
    let out = dir.path().join("out");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_mapmerge"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["simulate"])
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .args(["--seed", "77", "--quiet"])
        .status()
        .unwrap();
    assert!(status.success());
    for f in [
        "robot0.yaml",
        "robot0.png",
        "robot1.yaml",
        "robot1.png",
        "world.yaml",
        "world.png",
        "truth.json",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("truth.json")).unwrap()).unwrap();
    assert_eq!(truth["seed"], 77);
    assert_eq!(truth["resolution"], 0.05);
    let pose = |v: &serde_json::Value| {
        Pose2::new(
            v["x"].as_f64().unwrap(),
            v["y"].as_f64().unwrap(),
            v["theta"].as_f64().unwrap(),
        )
    };
    let maps = truth["maps"].as_array().unwrap();
    assert_eq!(maps.len(), 2);
    assert_eq!(maps[0]["file"], "robot0.yaml");
    assert_eq!(maps[1]["name"], "mama");
    let f0 = pose(&maps[0]["frame_in_world"]);
    let f1 = pose(&maps[1]["frame_in_world"]);
    // Compass offsets +12° and −20° (noise 2°): frames rotated by about −12° and +20°.
    assert!((f0.theta.to_degrees() + 12.0).abs() < 8.0, "{f0:?}");
    assert!((f1.theta.to_degrees() - 20.0).abs() < 8.0, "{f1:?}");
    let rel = truth["relative"].as_array().unwrap();
    let r0 = pose(&rel[0]);
    assert!(r0.x.abs() < 1e-12 && r0.y.abs() < 1e-12 && r0.theta.abs() < 1e-12);
    // relative[1] maps map-1 coordinates into map-0 coordinates: f0 ∘ rel1 = f1.
    let composed = f0.compose(&pose(&rel[1]));
    assert!(composed.translation_distance(&f1) < 1e-9 && composed.rotation_distance(&f1) < 1e-9);
    let q = [0.7, -1.3];
    let via_rel = f0.apply(pose(&rel[1]).apply(q));
    let direct = f1.apply(q);
    assert!((via_rel[0] - direct[0]).abs() < 1e-9 && (via_rel[1] - direct[1]).abs() < 1e-9);
}

/// With perfect sensors a map must sit exactly where its frame truth says: the truncated-ψ
/// optimum against the world truth within 1 cell and 0.5° of `frame_in_world`. (Before the
/// explorer kept clear of walls, contact pushes the odometry could not sense put mama's map
/// 8 cells off; before the compass frame was taken as −offset, the first reading's noise
/// rotated the maps.)
#[test]
fn perfect_sensors_give_maps_consistent_with_their_frame_truth() {
    use mapmerge::sim::audit::{PoseWindow, alignment_to_truth};
    let s = perfect(with_duration(Scenario::builtin_default(), 120.0));
    let out = simulate(&s.sim, &mut NoObserver).unwrap();
    for (k, r) in out.robots.iter().enumerate() {
        let a = alignment_to_truth(&out, k, &PoseWindow::default()).unwrap();
        assert!(
            a.max_offset_cells() <= 1 && a.offset_angle.abs() <= 0.5f64.to_radians() + 1e-9,
            "{}: best alignment {:?} cells {:.2}° off frame_in_world",
            r.name,
            a.offset_cells,
            a.offset_angle.to_degrees()
        );
        let (e, _) = mapmerge::sim::audit::final_odometry_error(r).unwrap();
        // Within a cell: contact pushes the wheels cannot sense remain (mama: 0.045 m since
        // the mapping's occupied delta became 48 and her route changed with her map).
        assert!(e < 0.05, "{}: perfect odometry drifted {e} m", r.name);
    }
}

/// In the default scenario each explorer maps most of its region: the fraction of the
/// region's true free cells its map knows as free (measured in the world by the frame
/// truth) is at least 70 % for papa and 50 % for mama (measured 77 % / 57 % at seed
/// 2006; mama's region includes the strip west of the central wall it rarely visits and
/// gaps behind furniture no laser reaches).
#[test]
fn default_explorers_cover_their_regions() {
    use mapmerge::sim::audit::region_coverage;
    let s = Scenario::builtin_default();
    let out = simulate(&s.sim, &mut NoObserver).unwrap();
    for (r, (spec, min)) in out.robots.iter().zip(s.sim.robots.iter().zip([0.70, 0.50])) {
        let c = region_coverage(&out.truth, r, spec.region.as_ref());
        assert!(
            c >= min,
            "{} covers {:.0} % of its region",
            r.name,
            100.0 * c
        );
    }
}
