//! Worlds whose walls come from an occupancy image (`[image]`): the truth grid is the image's
//! wall cells, the laser's ranges are ray marches on the image, starts inside image walls
//! and bad image files are errors naming the key, and a real 1585 × 1585 map (E5, under
//! `../shared`; skipped when absent) loads into few colliders and can be explored.

use mapmerge::geometry::Pose2;
use mapmerge::grid::ros::save_map;
use mapmerge::grid::{BeliefGrid, MAX_BELIEF};
use mapmerge::real_data::real_data_dir;
use mapmerge::scenario::Scenario;
use mapmerge::sim::audit::{PoseWindow, alignment_to_truth, with_perfect_sensors};
use mapmerge::sim::image_walls::{UnknownCells, WallImage};
use mapmerge::sim::sensors::{Laser, Stream, sensor_rng};
use mapmerge::sim::world::World;
use mapmerge::sim::{ScanFrame, SimObserver, simulate};
use std::path::Path;
use std::time::Instant;

const RES: f64 = 0.05;
/// The synthetic floor's lower-left corner in the world: (10, 5) cells.
const OFFSET: [f64; 2] = [0.5, 0.25];

/// A 6 m × 5 m floor (120 × 100 cells): a closed 2-cell border, a wall with a doorway
/// splitting it, a half wall with a doorway, a diagonal wall, a round pillar, speckles and
/// an unknown patch.
fn floor() -> BeliefGrid {
    let (w, h) = (120usize, 100usize);
    let mut g = BeliefGrid::new(w, h, RES, [0.0, 0.0]).unwrap();
    let mut wall = |i: usize, j: usize| g.set(i, j, -i32::from(MAX_BELIEF));
    for j in 0..h {
        for i in 0..w {
            let border = i < 2 || j < 2 || i >= w - 2 || j >= h - 2;
            let split = (60..63).contains(&i) && !(40..56).contains(&j);
            let half = (50..53).contains(&j) && i >= 63 && !(90..106).contains(&i);
            let pillar = (i as f64 - 30.0).powi(2) + (j as f64 - 25.0).powi(2) <= 25.0;
            if border || split || half || pillar {
                wall(i, j);
            }
        }
    }
    for k in 0..30 {
        let (i, j) = (10 + k, 70 + (k * 4) / 5);
        for (di, dj) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            wall(i + di, j + dj);
        }
    }
    let mut x: u64 = 7;
    for _ in 0..15 {
        x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
        wall(100 + (x >> 33) as usize % 16, 5 + (x >> 45) as usize % 40);
    }
    for j in 0..h {
        for i in 0..w {
            if g.get(i, j) == 0 {
                g.set(i, j, i32::from(MAX_BELIEF));
            }
        }
    }
    for j in 70..90 {
        for i in 100..115 {
            g.set(i, j, 0);
        }
    }
    g
}

/// A world file with the floor beside a box, in `dir` (with `floor.yaml`), read back.
fn floor_world(dir: &Path, unknown: &str) -> World {
    save_map(&floor(), &dir.join("floor.yaml")).unwrap();
    let text = format!(
        r#"
name = "floor"
[arena]
width = 7.5
height = 6.0
[image]
map = "floor.yaml"
offset = [{}, {}]
unknown = "{unknown}"
[[boxes]]
center = [7.0, 3.0]
size = [0.2, 0.3]
[starts.west]
x = 1.25
y = 2.5
"#,
        OFFSET[0], OFFSET[1]
    );
    let file = dir.join("floor.toml");
    std::fs::write(&file, text).unwrap();
    World::load(&file).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn truth_grid_is_the_image_beside_the_hand_written_obstacles() {
    let dir = tempfile::tempdir().unwrap();
    let img = floor();
    for unknown in ["free", "wall"] {
        let world = floor_world(dir.path(), unknown);
        let truth = world.truth_grid(RES);
        let mut plain = world.clone();
        let hand = 4 + 1; // perimeter, box
        plain.obstacles.truncate(hand);
        let without = plain.truth_grid(RES);
        let (di, dj) = (10, 5);
        let mut walls = 0;
        for j in 0..truth.height() {
            for i in 0..truth.width() {
                let inside =
                    (di..di + img.width()).contains(&i) && (dj..dj + img.height()).contains(&j);
                let expected = if inside {
                    let b = img.get(i - di, j - dj);
                    b < 0 || (b == 0 && unknown == "wall")
                } else {
                    without.get(i, j) < 0
                };
                walls += usize::from(inside && expected);
                assert_eq!(truth.get(i, j) < 0, expected, "{unknown}: cell ({i}, {j})");
            }
        }
        let rects = world.obstacles.len() - hand;
        assert!(walls > 1000, "{walls}");
        assert!(
            rects * 8 < walls,
            "{unknown}: {rects} rectangles for {walls} wall cells"
        );
    }
}

struct FirstScan(Option<(Pose2, Vec<Option<f64>>)>);

impl SimObserver for FirstScan {
    fn on_scan(&mut self, s: &ScanFrame) {
        self.0.get_or_insert_with(|| (s.truth, s.ranges.to_vec()));
    }
}

/// The distance from `p` (world metres) along angle `a` to the first wall cell of `img`
/// (placed at `OFFSET`), by stepping from cell to cell; `None` if the ray leaves the image.
fn march(img: &BeliefGrid, p: [f64; 2], a: f64) -> Option<f64> {
    let (dx, dy) = (a.cos(), a.sin());
    let u = [(p[0] - OFFSET[0]) / RES, (p[1] - OFFSET[1]) / RES];
    let mut cell = [u[0].floor() as i64, u[1].floor() as i64];
    let d = [dx, dy];
    let step = d.map(|v| if v > 0.0 { 1 } else { -1 });
    let mut next = [0.0; 2];
    let mut delta = [f64::INFINITY; 2];
    for k in 0..2 {
        if d[k] != 0.0 {
            delta[k] = 1.0 / d[k].abs();
            let edge = if d[k] > 0.0 {
                cell[k] as f64 + 1.0
            } else {
                cell[k] as f64
            };
            next[k] = (edge - u[k]) / d[k];
        } else {
            next[k] = f64::INFINITY;
        }
    }
    let mut t = 0.0;
    loop {
        let [i, j] = cell;
        if i < 0 || j < 0 || i >= img.width() as i64 || j >= img.height() as i64 {
            return None;
        }
        if img.get(i as usize, j as usize) < 0 {
            return Some(t * RES);
        }
        let k = usize::from(next[1] < next[0]);
        t = next[k];
        next[k] += delta[k];
        cell[k] += step[k];
    }
}

fn floor_scenario(dir: &Path, start: [f64; 3]) -> Result<Scenario, String> {
    floor_world(dir, "free");
    let text = format!(
        r#"
world = "floor.toml"
duration_s = 0.1
[sensors.laser]
fov_deg = 360.0
beams = 240
max_range_m = 10.0
range_noise_m = 0.0
spurious_prob = 0.0
dropout_prob = 0.0
quantisation_m = 0.0
[[robots]]
name = "a"
type = "mama"
start = {{ x = {}, y = {}, theta_deg = {} }}
[robots.controller]
kind = "idle"
"#,
        start[0], start[1], start[2]
    );
    Scenario::from_toml_str(&text, "floor_scenario.toml", dir).map_err(|e| e.to_string())
}

#[test]
fn laser_ranges_are_ray_marches_on_the_image() {
    let dir = tempfile::tempdir().unwrap();
    let img = floor();
    let mut beams = 0;
    for start in [
        [1.25, 2.5, 0.0],
        [2.0, 4.0, 33.0],
        [1.0, 3.0, -100.0],
        [4.75, 1.5, 71.0],
        [4.5, 4.0, 180.0],
    ] {
        let s = floor_scenario(dir.path(), start).unwrap();
        let mut scan = FirstScan(None);
        simulate(&s.sim, &mut scan).unwrap();
        let (truth, ranges) = scan.0.unwrap();
        let laser = Laser::new(
            s.sim.robots[0].sensors.laser.clone(),
            sensor_rng(0, 0, Stream::Laser),
        );
        let sensor = laser.sensor_pose(&truth);
        for (a, r) in laser.angles().iter().zip(&ranges) {
            let a = sensor.theta + a;
            let expected = march(&img, [sensor.x, sensor.y], a)
                .unwrap_or_else(|| panic!("{start:?}: the ray at {a} leaves the floor"));
            let r = r.unwrap_or_else(|| panic!("{start:?}: no return at {a}"));
            assert!(
                (r - expected).abs() < RES / 5.0,
                "{start:?}, beam at {a} rad: laser {r} m, march {expected} m"
            );
            beams += 1;
        }
    }
    assert_eq!(beams, 5 * 240);
}

#[test]
fn a_start_inside_an_image_wall_names_the_key() {
    let dir = tempfile::tempdir().unwrap();
    // On the dividing wall (cells 60–62: x 3.5–3.65) and on the pillar.
    for start in [[3.57, 1.25, 0.0], [2.0, 1.5, 45.0]] {
        let e = floor_scenario(dir.path(), start).unwrap_err();
        assert!(
            e.contains("robots[0].start") && e.contains("inside a wall"),
            "{start:?}: {e}"
        );
    }
    // Half a metre off the wall the same robot is fine.
    floor_scenario(dir.path(), [3.0, 1.25, 0.0]).unwrap();
}

#[test]
fn bad_images_are_errors_naming_the_world_the_key_and_the_image() {
    let dir = tempfile::tempdir().unwrap();
    let world = |image: &str| {
        let file = dir.path().join("w.toml");
        std::fs::write(
            &file,
            format!("name = \"w\"\n[arena]\nwidth = 3.0\nheight = 3.0\n[image]\n{image}\n"),
        )
        .unwrap();
        World::load(&file).map(|_| ()).unwrap_err().to_string()
    };
    let file = dir.path().join("w.toml").display().to_string();
    let e = world("map = \"nowhere/missing.yaml\"");
    assert!(
        e.contains(&file) && e.contains("image.map") && e.contains("nowhere/missing.yaml"),
        "{e}"
    );
    std::fs::write(dir.path().join("bad.yaml"), "image: [1, 2\n").unwrap();
    let e = world("map = \"bad.yaml\"");
    assert!(e.contains("image.map") && e.contains("bad.yaml"), "{e}");
    std::fs::write(dir.path().join("noimg.yaml"), "image: gone.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    let e = world("map = \"noimg.yaml\"");
    assert!(e.contains("image.map") && e.contains("gone.pgm"), "{e}");
    // The 6 m × 5 m floor does not fit a 3 m arena.
    save_map(&floor(), &dir.path().join("floor.yaml")).unwrap();
    let e = world("map = \"floor.yaml\"");
    assert!(e.contains(": image: ") && e.contains("does not fit"), "{e}");
    let e = world("map = \"floor.yaml\"\nunknown = \"maybe\"");
    assert!(e.contains("maybe") && e.contains("wall"), "{e}");
    // Without a file to be relative to, a relative path is an error; an absolute one works.
    let text = "name = \"w\"\n[arena]\nwidth = 7.0\nheight = 6.0\n[image]\nmap = \"floor.yaml\"\n";
    let e = World::from_toml_str(text, "text").unwrap_err().to_string();
    assert!(
        e.contains("text: image.map") && e.contains("relative"),
        "{e}"
    );
    let abs = dir.path().join("floor.yaml");
    let text = text.replace(
        "\"floor.yaml\"",
        &format!("{:?}", abs.display().to_string()),
    );
    assert!(World::from_toml_str(&text, "text").is_ok(), "{text}");
    World::from_toml_str_in(
        "name = \"w\"\n[arena]\nwidth = 7.0\nheight = 6.0\n[image]\nmap = \"floor.yaml\"\n",
        "text",
        dir.path(),
    )
    .unwrap();
}

/// `E5_01` (1585 × 1585 cells of 5 cm) 35 cm inside an 80 m arena, with `unknown`.
fn e5_world_text(data: &Path, unknown: &str) -> String {
    format!(
        "name = \"e5\"\n[arena]\nwidth = 80.0\nheight = 80.0\n[image]\nmap = {:?}\n\
         offset = [0.35, 0.35]\nunknown = \"{unknown}\"\n",
        data.join("halmstad-e5/E5_01.yaml").display().to_string()
    )
}

#[test]
fn the_e5_image_loads_into_few_rectangles_with_an_exact_truth_grid() {
    let Some(data) = real_data_dir() else { return };
    let img = WallImage::load(&data.join("halmstad-e5/E5_01.yaml"), UnknownCells::Free).unwrap();
    assert_eq!((img.width(), img.height()), (1585, 1585));
    let t0 = Instant::now();
    let world = World::from_toml_str(&e5_world_text(&data, "free"), "e5").unwrap();
    let built = t0.elapsed();
    let rects = world.obstacles.len() - 4;
    let cells = img.wall_cells();
    eprintln!("E5_01: {cells} wall cells, {rects} rectangles, world built in {built:?}");
    assert!(rects * 3 < cells, "{rects} rectangles for {cells} cells");
    let truth = world.truth_grid(RES);
    for j in 0..truth.height() {
        for i in 0..truth.width() {
            let image = i >= 7 && j >= 7 && img.is_wall(i - 7, j - 7);
            let perimeter = i < 2 || j < 2 || i >= 1598 || j >= 1598;
            assert_eq!(truth.get(i, j) < 0, image || perimeter, "({i}, {j})");
        }
    }
}

#[test]
fn two_robots_map_the_e5_building_where_the_truth_says() {
    let Some(data) = real_data_dir() else { return };
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("e5.toml"), e5_world_text(&data, "wall")).unwrap();
    let text = include_str!("e5_pair.toml");
    let mut s = Scenario::from_toml_str(text, "e5_pair.toml", dir.path()).unwrap();
    for r in &mut s.sim.robots {
        r.duration_s = 20.0;
    }
    let setup = with_perfect_sensors(s.sim);
    let out = simulate(&setup, &mut mapmerge::sim::NoObserver).unwrap();
    let lattice = PoseWindow {
        radius_cells: 2,
        half_angle: 0.5f64.to_radians(),
        angle_step: 0.5f64.to_radians(),
    };
    for (k, r) in out.robots.iter().enumerate() {
        let c = r.map.counts();
        assert!(c.free > 2000 && c.occupied > 200, "{}: {c:?}", r.name);
        let a = alignment_to_truth(&out, k, &lattice).unwrap();
        assert!(
            a.max_offset_cells() <= 1 && a.offset_angle.abs() < 0.6f64.to_radians(),
            "{}: {a:?}",
            r.name
        );
    }
}
