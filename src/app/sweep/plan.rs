//! What a sweep runs: one run per generated arena, its robots' starts, regions and compass
//! offsets drawn from the sweep's seed, and the world and scenario files that replay it.

use crate::arena::{Arena, ArenaOptions, Room, Style, generate, to_toml};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// One run of a sweep: which arena, how many robots, how much their assignments overlap.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunPlan {
    /// Position in the sweep's order (shards take every N-th).
    pub index: usize,
    /// The run's folder name, `<style>-<arena seed>`.
    pub id: String,
    /// The arena's style.
    pub style: String,
    /// The arena's seed (`mapmerge arena --seed`).
    pub arena_seed: u64,
    /// Arena size, metres.
    pub size: [f64; 2],
    /// Number of robots.
    pub robots: usize,
    /// How far the robots' assignments overlap, in [0, 1]: 0 gives each robot its own strip
    /// of the arena, 1 gives every robot the whole arena.
    pub spread: f64,
    /// Simulated seconds per robot.
    pub duration_s: f64,
}

/// How a sweep is laid out: what [`plan_runs`] needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepPlan {
    /// Arenas per style.
    pub arenas: usize,
    /// The sweep's seed: arena `i` of every style has seed `seed + i`.
    pub seed: u64,
    /// The styles, in order.
    pub styles: Vec<String>,
    /// Fewest and most robots per run; run `i` has `min + i mod (max − min + 1)`.
    pub robots: (usize, usize),
    /// Arena size, metres.
    pub size: [f64; 2],
    /// Simulated seconds per robot.
    pub duration_s: f64,
}

/// Every run of the sweep, styles in order, arenas by seed within each.
pub fn plan_runs(plan: &SweepPlan) -> Vec<RunPlan> {
    let (lo, hi) = plan.robots;
    let counts = hi - lo + 1;
    let mut out = Vec::new();
    for style in &plan.styles {
        let s = style.parse::<Style>().map_or(0, style_index);
        for i in 0..plan.arenas {
            let arena_seed = plan.seed.wrapping_add(i as u64);
            let mut rng = run_rng(arena_seed, s, 0);
            out.push(RunPlan {
                index: out.len(),
                id: format!("{style}-{arena_seed}"),
                style: style.clone(),
                arena_seed,
                size: plan.size,
                robots: lo + i % counts,
                spread: round(rng.random_range(0.0..1.0), 100.0),
                duration_s: plan.duration_s,
            });
        }
    }
    out
}

/// A random stream of one run: `purpose` 0 draws the plan's spread, 1 the placement (rooms,
/// headings, compass offsets); the arena's own stream is the generator's.
fn run_rng(arena_seed: u64, style_index: usize, purpose: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(arena_seed);
    rng.set_stream(1 + purpose * 16 + style_index as u64);
    rng
}

/// The position of a style among the styles (for the run's random streams).
fn style_index(style: Style) -> usize {
    [Style::Yellow, Style::Orange, Style::Red]
        .iter()
        .position(|s| *s == style)
        .unwrap_or(0)
}

fn round(x: f64, per_unit: f64) -> f64 {
    (x * per_unit).round() / per_unit
}

/// One robot of a run as the scenario file states it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlacedRobot {
    /// Its name (`r0`, `r1`, …).
    pub name: String,
    /// `papa` or `mama` (alternating).
    pub kind: &'static str,
    /// The room it starts in.
    pub room: String,
    /// Start position (world, metres) and heading, degrees.
    pub start: [f64; 3],
    /// Its explorer's assignment, world metres: `[min, max]`.
    pub region: [[f64; 2]; 2],
    /// Its compass's calibration offset, degrees: the map frame's turn against the world.
    pub compass_offset_deg: f64,
}

/// The arena of a run and where its robots start.
pub struct PlacedRun {
    /// The generated arena.
    pub arena: Arena,
    /// Its robots.
    pub robots: Vec<PlacedRobot>,
}

/// Generates the run's arena and places its robots: the arena is cut into as many strips as
/// robots along its longer side; robot `k` starts in a room whose start lies in strip `k`
/// (another room if the strip has none left) and explores its strip widened by `spread`
/// towards the whole arena. Compass offsets are drawn over the full circle, so the maps are
/// turned against each other by arbitrary angles.
pub fn place(run: &RunPlan) -> Result<PlacedRun, String> {
    let style: Style = run.style.parse().map_err(|e| format!("style: {e}"))?;
    let arena = generate(&ArenaOptions {
        seed: run.arena_seed,
        size: run.size,
        style,
    })
    .map_err(|e| format!("arena {}: {e}", run.id))?;
    if arena.rooms.len() < run.robots {
        return Err(format!(
            "arena {} has {} rooms, fewer than its {} robots",
            run.id,
            arena.rooms.len(),
            run.robots
        ));
    }
    let mut rng = run_rng(run.arena_seed, style_index(style), 1);
    let [w, h] = run.size;
    let along_x = w >= h;
    let long = if along_x { w } else { h };
    let coordinate = |p: [f64; 2]| if along_x { p[0] } else { p[1] };
    let n = run.robots as f64;
    let mut taken = vec![false; arena.rooms.len()];
    let mut robots = Vec::new();
    for k in 0..run.robots {
        let (a, b) = (long * k as f64 / n, long * (k + 1) as f64 / n);
        let inside: Vec<usize> = (0..arena.rooms.len())
            .filter(|&r| !taken[r] && (a..b).contains(&coordinate(arena.rooms[r].start)))
            .collect();
        let room = if inside.is_empty() {
            // The free room whose start is nearest the strip's middle.
            let mid = (a + b) / 2.0;
            (0..arena.rooms.len())
                .filter(|&r| !taken[r])
                .min_by(|&p, &q| {
                    let d = |r: usize| (coordinate(arena.rooms[r].start) - mid).abs();
                    d(p).total_cmp(&d(q))
                })
                .ok_or_else(|| format!("arena {}: no room left for robot {k}", run.id))?
        } else {
            inside[rng.random_range(0..inside.len())]
        };
        taken[room] = true;
        let Room { name, start, .. } = &arena.rooms[room];
        let widen = run.spread * (long - (b - a)) / 2.0;
        // The strip widened, and always holding the start (a room taken from another strip).
        let at = coordinate(*start);
        let lo = (a - widen).max(0.0).min(at - 0.5).max(0.0);
        let hi = (b + widen).min(long).max(at + 0.5).min(long);
        let region = if along_x {
            [[lo, 0.0], [hi, h]]
        } else {
            [[0.0, lo], [w, hi]]
        };
        robots.push(PlacedRobot {
            name: format!("r{k}"),
            kind: if k % 2 == 0 { "papa" } else { "mama" },
            room: name.clone(),
            start: [
                start[0],
                start[1],
                round(rng.random_range(-180.0..180.0), 1.0),
            ],
            region: [
                [round(region[0][0], 100.0), round(region[0][1], 100.0)],
                [round(region[1][0], 100.0), round(region[1][1], 100.0)],
            ],
            compass_offset_deg: round(rng.random_range(-180.0..180.0), 10.0),
        });
    }
    Ok(PlacedRun { arena, robots })
}

/// The run's world file (the generator's text).
pub fn world_toml(placed: &PlacedRun) -> String {
    to_toml(&placed.arena)
}

/// What a sweep's runs change of the default merge (`None`: the default).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MergeSettings<'a> {
    /// The strategy's command-line name.
    pub algorithm: Option<&'a str>,
    /// The smallest accepted confidence.
    pub min_confidence: Option<f64>,
}

/// The run's scenario file: the world beside it (`world.toml`), its robots, the merge (the
/// default but for `merge`), the sweep's seed. `mapmerge run` on it replays the run.
pub fn scenario_toml(run: &RunPlan, placed: &PlacedRun, merge: MergeSettings<'_>) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Sweep run {id}: {n} robots in the generated {style} arena of seed {seed}, assignments\n\
         # spread {spread:.2}. Replay: mapmerge run scenario.toml (writes a recording).\n\
         description = \"sweep run {id}\"\n\
         world = \"world.toml\"\n\
         seed = {seed}\n\
         duration_s = {dur}\n\n\
         [mapping]\n\
         resolution_m = 0.05\n",
        id = run.id,
        n = run.robots,
        style = run.style,
        seed = run.arena_seed,
        spread = run.spread,
        dur = run.duration_s,
    );
    for r in &placed.robots {
        let _ = writeln!(
            s,
            "[[robots]]\n\
             name = \"{name}\"\n\
             type = \"{kind}\"\n\
             start = {{ x = {x}, y = {y}, theta_deg = {t} }}   # in {room}\n\
             region = {{ min = [{x0}, {y0}], max = [{x1}, {y1}] }}\n\
             [robots.controller]\n\
             kind = \"explore\"\n\
             [robots.sensors.compass]\n\
             offset_deg = {off}\n",
            name = r.name,
            kind = r.kind,
            x = r.start[0],
            y = r.start[1],
            t = r.start[2],
            room = r.room,
            x0 = r.region[0][0],
            y0 = r.region[0][1],
            x1 = r.region[1][0],
            y1 = r.region[1][1],
            off = r.compass_offset_deg,
        );
    }
    let _ = writeln!(s, "[merge]\nseed = 1");
    if let Some(a) = merge.algorithm {
        let _ = writeln!(s, "algo = \"{a}\"");
    }
    if let Some(c) = merge.min_confidence {
        let _ = writeln!(s, "\n[merge.acceptance]\nmin_confidence = {c:?}");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(arenas: usize) -> SweepPlan {
        SweepPlan {
            arenas,
            seed: 40,
            styles: vec!["yellow".into(), "red".into()],
            robots: (2, 4),
            size: [12.0, 10.0],
            duration_s: 60.0,
        }
    }

    #[test]
    fn runs_follow_styles_seeds_and_robot_counts() {
        let runs = plan_runs(&sweep(4));
        assert_eq!(runs.len(), 8);
        let ids: Vec<&str> = runs.iter().map(|r| r.id.as_str()).collect();
        assert_eq!(
            ids[..5],
            ["yellow-40", "yellow-41", "yellow-42", "yellow-43", "red-40"]
        );
        let robots: Vec<usize> = runs.iter().map(|r| r.robots).collect();
        assert_eq!(robots, [2, 3, 4, 2, 2, 3, 4, 2]);
        assert!(runs.iter().enumerate().all(|(i, r)| r.index == i));
        assert!(runs.iter().all(|r| (0.0..1.0).contains(&r.spread)));
        // The same plan twice; the first runs do not depend on how many arenas follow.
        assert_eq!(plan_runs(&sweep(4)), runs);
        assert_eq!(plan_runs(&sweep(2))[..2], runs[..2]);
    }

    #[test]
    fn robots_start_in_different_rooms_inside_their_regions() {
        for run in plan_runs(&sweep(6)) {
            let placed = place(&run).unwrap();
            assert_eq!(placed.robots.len(), run.robots);
            let mut rooms: Vec<&str> = placed.robots.iter().map(|r| r.room.as_str()).collect();
            rooms.sort_unstable();
            rooms.dedup();
            assert_eq!(rooms.len(), run.robots, "{}: distinct rooms", run.id);
            for r in &placed.robots {
                let [lo, hi] = r.region;
                assert!(
                    (lo[0]..=hi[0]).contains(&r.start[0]) && (lo[1]..=hi[1]).contains(&r.start[1]),
                    "{}: {} starts outside its region",
                    run.id,
                    r.name
                );
            }
            let text = scenario_toml(&run, &placed, MergeSettings::default());
            assert!(text.contains("world = \"world.toml\"") && text.contains("[[robots]]"));
        }
    }
}
