//! Generated RoboCup-Rescue-like arenas: rooms off a corridor, doorways, clutter by style,
//! written as ordinary world files, with every free region reachable from the starts.
//!
//! [`generate`] lays out an arena from a seed: a corridor along the long side (when the short
//! side has room for it), the floor on either side subdivided recursively into rooms, every
//! dividing wall with at least one doorway, every corridor side with at least one, and
//! clutter in the rooms by [`Style`]:
//!
//! * `yellow`: furniture — a few boxes, mostly square to the walls;
//! * `orange`: slabs and boxes at odd angles, broken polygons, zig-zag walls, 0.8–1.0 m doors;
//! * `red`: dense rubble — many small rotated boxes and polygons, some in piles, wall remains.
//!
//! Clutter keeps 0.7 m from the walls, from the other piles and from the room's start, and
//! stays out of the doorways, so the free configuration space of the larger robot stays
//! connected by construction. [`check_reachable`] then checks it on the truth grid: the cells
//! farther than the larger robot's half-width plus [`CLEARANCE_MARGIN_M`] from every occupied
//! cell, 4-connected, must form one region holding every start. A layout that fails is drawn
//! again from the next random stream of the seed.
//!
//! Every coordinate is a whole number of centimetres and every angle a whole number of
//! degrees, drawn as integers from `ChaCha8Rng`, with `libm` trigonometry, so a seed gives the
//! same world and the same text ([`to_toml`]) on every machine.

use crate::grid::CellClass;
use crate::metric::DistanceMap;
use crate::sim::robot::RobotKind;
use crate::sim::world::{
    ArenaSpec, BoxSpec, PolygonSpec, StartSpec, WallSpec, World, WorldSpec, rect_vertices,
    sat_penetration,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::fmt::Write as _;
use thiserror::Error;

/// The smallest arena side [`generate`] accepts, metres.
pub const MIN_SIDE_M: f64 = 4.0;
/// The largest arena side [`generate`] accepts, metres.
pub const MAX_SIDE_M: f64 = 60.0;
/// Resolution of the truth grid [`check_reachable`] checks on, metres per cell.
pub const CHECK_RESOLUTION_M: f64 = 0.05;
/// What [`check_reachable`] adds to the larger robot's half-width, metres.
pub const CLEARANCE_MARGIN_M: f64 = 0.05;

/// Interior wall thickness, metres.
const WALL_T: f64 = 0.1;
/// Perimeter wall thickness, metres.
const BOUNDARY_T: f64 = 0.1;
/// A doorway's edge keeps this far from the walls that meet the wall it is in, metres.
const JUNCTION_M: f64 = 0.3;
/// Clutter keeps this far from a room's start, metres.
const START_CLEAR_M: f64 = 0.6;
/// A start keeps this far from the walls of its room, metres.
const START_WALL_M: f64 = 0.6;
/// Clutter stays out of this depth in front of and behind a doorway, metres.
const DOOR_ZONE_M: f64 = 0.6;
/// Layouts tried (random streams of the seed) before [`generate`] gives up.
const MAX_ATTEMPTS: u64 = 8;

/// Errors of the arena generator and of the reachability check.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum ArenaError {
    /// A side is not finite or out of range.
    #[error(
        "arena {side} {value} m is out of range: expected a finite size from {MIN_SIDE_M} to {MAX_SIDE_M} m"
    )]
    Size {
        /// `width` or `height`.
        side: &'static str,
        /// The value given.
        value: f64,
    },
    /// A size text (`--size`) does not parse.
    #[error(
        "size `{text}`: {message} (expected WIDTHxHEIGHT in metres, e.g. 12x10, 12×10 or 12.5x8)"
    )]
    SizeText {
        /// The text given.
        text: String,
        /// What is wrong.
        message: String,
    },
    /// A style name is unknown.
    #[error("unknown arena style `{0}`: expected yellow, orange or red")]
    Style(String),
    /// The world has no start to flood-fill from.
    #[error("the world has no start: reachability is checked from the starts")]
    NoStarts,
    /// A start is not in the free configuration space.
    #[error(
        "start `{name}` at ({x:.2}, {y:.2}) is closer than {clearance_m:.2} m to an obstacle (not in the free configuration space)"
    )]
    StartBlocked {
        /// The start's name.
        name: String,
        /// Its x, metres.
        x: f64,
        /// Its y, metres.
        y: f64,
        /// The clearance checked, metres.
        clearance_m: f64,
    },
    /// The starts lie in separate regions of the free configuration space.
    #[error(
        "start `{other}` cannot be reached from start `{first}`: the starts lie in {regions} separate free regions"
    )]
    StartsApart {
        /// The first start (by name).
        first: String,
        /// A start in another region.
        other: String,
        /// How many regions hold starts.
        regions: usize,
    },
    /// Some free region of the configuration space is not connected to any start.
    #[error(
        "{regions} free region(s), {area_m2:.3} m² in all, cannot be reached from the starts (one around ({x:.2}, {y:.2}))"
    )]
    Unreachable {
        /// How many regions.
        regions: usize,
        /// Their area, m².
        area_m2: f64,
        /// A cell centre of the largest, x, metres.
        x: f64,
        /// A cell centre of the largest, y, metres.
        y: f64,
    },
    /// No layout drawn from the seed passed the checks.
    #[error("seed {seed}: no layout passed the checks in {attempts} attempts; the last: {last}")]
    Generation {
        /// The seed.
        seed: u64,
        /// Layouts tried.
        attempts: u64,
        /// Why the last one failed.
        last: String,
    },
}

/// How cluttered an arena is, after the RoboCup Rescue arenas' colours.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Style {
    /// Rooms with a little furniture; wide doorways. Easy terrain.
    #[default]
    Yellow,
    /// Slabs at odd angles, broken polygons, zig-zag walls, narrower doorways.
    Orange,
    /// Dense rubble, some in piles; narrow doorways.
    Red,
}

impl Style {
    /// Every style, from the easiest.
    pub const ALL: [Style; 3] = [Style::Yellow, Style::Orange, Style::Red];

    /// Its name: `yellow`, `orange` or `red`.
    pub fn name(self) -> &'static str {
        match self {
            Style::Yellow => "yellow",
            Style::Orange => "orange",
            Style::Red => "red",
        }
    }
}

impl std::fmt::Display for Style {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Style {
    type Err = ArenaError;
    fn from_str(s: &str) -> Result<Style, ArenaError> {
        Style::ALL
            .into_iter()
            .find(|k| k.name() == s.trim().to_ascii_lowercase())
            .ok_or_else(|| ArenaError::Style(s.to_string()))
    }
}

/// What to generate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArenaOptions {
    /// The seed: the same seed, size and style give the same arena.
    pub seed: u64,
    /// `[width, height]`, metres (rounded to whole centimetres).
    pub size: [f64; 2],
    /// The style.
    pub style: Style,
}

impl Default for ArenaOptions {
    /// Seed 0, 12 m × 10 m, yellow.
    fn default() -> Self {
        ArenaOptions {
            seed: 0,
            size: [12.0, 10.0],
            style: Style::Yellow,
        }
    }
}

/// A room (or the corridor) of a generated arena.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Room {
    /// Its name, which is also the name of its start: `room0`, `room1`, …
    pub name: String,
    /// Lower-left corner of its floor (inside its walls' faces), metres.
    pub min: [f64; 2],
    /// Upper-right corner of its floor, metres.
    pub max: [f64; 2],
    /// A start spot with room for the larger robot at any heading, metres.
    pub start: [f64; 2],
    /// Whether it is the corridor.
    pub corridor: bool,
}

/// A generated arena: the world file's contents and its rooms.
#[derive(Debug, Clone, PartialEq)]
pub struct Arena {
    /// What it was generated from.
    pub options: ArenaOptions,
    /// The world, with one start per room, named as the room.
    pub spec: WorldSpec,
    /// The rooms and the corridor, from the bottom left (by floor corner y, then x).
    pub rooms: Vec<Room>,
}

/// Parses an arena size `WIDTHxHEIGHT` in metres: `12x10`, `12×10`, `12.5X8`.
pub fn parse_size(text: &str) -> Result<[f64; 2], ArenaError> {
    let bad = |message: &str| ArenaError::SizeText {
        text: text.to_string(),
        message: message.to_string(),
    };
    let parts: Vec<&str> = text.split(['x', 'X', '×']).collect();
    if parts.len() != 2 {
        return Err(bad("needs exactly two numbers separated by x"));
    }
    let mut size = [0.0; 2];
    for (k, p) in parts.iter().enumerate() {
        size[k] = p
            .trim()
            .parse::<f64>()
            .map_err(|_| bad(&format!("`{}` is not a number", p.trim())))?;
    }
    check_size(size)?;
    Ok(size)
}

/// Checks that both sides are finite and within [`MIN_SIDE_M`]..=[`MAX_SIDE_M`] metres.
pub fn check_size(size: [f64; 2]) -> Result<(), ArenaError> {
    for (side, value) in [("width", size[0]), ("height", size[1])] {
        if !(value.is_finite() && (MIN_SIDE_M..=MAX_SIDE_M).contains(&value)) {
            return Err(ArenaError::Size { side, value });
        }
    }
    Ok(())
}

/// The clearance [`check_reachable`] uses: the larger robot's half-width plus
/// [`CLEARANCE_MARGIN_M`], metres.
pub fn default_clearance_m() -> f64 {
    [RobotKind::Papa, RobotKind::Mama]
        .iter()
        .map(|k| k.half_extents_m()[1])
        .fold(0.0, f64::max)
        + CLEARANCE_MARGIN_M
}

/// Generates an arena; the same options give the same arena on every machine.
pub fn generate(options: &ArenaOptions) -> Result<Arena, ArenaError> {
    check_size(options.size)?;
    let size = [snap(options.size[0]), snap(options.size[1])];
    let mut last = String::new();
    for attempt in 0..MAX_ATTEMPTS {
        let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
        rng.set_stream(attempt);
        let arena = layout(&mut rng, options, size);
        let checked = World::from_spec(&arena.spec, "generated")
            .map_err(|e| e.to_string())
            .and_then(|w| {
                starts_fit(&w)?;
                check_reachable(&w).map_err(|e| e.to_string())
            });
        match checked {
            Ok(_) => return Ok(arena),
            Err(e) => last = e,
        }
    }
    Err(ArenaError::Generation {
        seed: options.seed,
        attempts: MAX_ATTEMPTS,
        last,
    })
}

/// Every start fits both robots at its heading, with [`CLEARANCE_MARGIN_M`] to spare.
fn starts_fit(world: &World) -> Result<(), String> {
    for (name, pose) in &world.starts {
        for kind in [RobotKind::Papa, RobotKind::Mama] {
            let h = kind.half_extents_m();
            let half = [h[0] + CLEARANCE_MARGIN_M, h[1] + CLEARANCE_MARGIN_M];
            if world.penetration(pose, half) > 0.0 {
                return Err(format!("start `{name}` is too close to an obstacle"));
            }
        }
    }
    Ok(())
}

/// The free configuration space of a world and what of it the starts reach.
#[derive(Debug, Clone, PartialEq)]
pub struct Reachability {
    resolution: f64,
    width: usize,
    height: usize,
    /// Per cell: 0 blocked, 1 free but not reached, 2 reached.
    state: Vec<u8>,
    /// The clearance used, metres.
    pub clearance_m: f64,
    /// Area of the free configuration space, m².
    pub free_m2: f64,
    /// Area of it reached from the starts, m².
    pub reachable_m2: f64,
    /// The regions not reached: `(area m², a cell centre [x, y])`, largest first.
    pub unreachable: Vec<(f64, [f64; 2])>,
    /// Starts whose cell is not in the free configuration space.
    pub blocked_starts: Vec<String>,
    /// One start per region the starts are in (the first start by name of each): more than
    /// one means some starts cannot reach each other.
    pub start_regions: Vec<String>,
}

impl Reachability {
    /// Whether the cell holding `p` (metres) is reached from the starts.
    pub fn is_reached(&self, p: [f64; 2]) -> bool {
        self.cell(p)
            .is_some_and(|(i, j)| self.state[j * self.width + i] == 2)
    }

    /// The share of the cells whose centre lies in the rectangle `[min, max]` that are
    /// reached (0 for an empty rectangle).
    pub fn reached_share(&self, min: [f64; 2], max: [f64; 2]) -> f64 {
        let r = self.resolution;
        let range = |lo: f64, hi: f64, n: usize| {
            let a = ((lo / r - 0.5).ceil().max(0.0)) as usize;
            let b = ((hi / r - 0.5).floor().max(-1.0) + 1.0) as usize;
            a..b.min(n)
        };
        let (mut all, mut reached) = (0usize, 0usize);
        for j in range(min[1], max[1], self.height) {
            for i in range(min[0], max[0], self.width) {
                all += 1;
                reached += usize::from(self.state[j * self.width + i] == 2);
            }
        }
        if all == 0 {
            0.0
        } else {
            reached as f64 / all as f64
        }
    }

    fn cell(&self, p: [f64; 2]) -> Option<(usize, usize)> {
        let (i, j) = (p[0] / self.resolution, p[1] / self.resolution);
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.width && (j as usize) < self.height)
            .then_some((i as usize, j as usize))
    }
}

/// The free configuration space of `world` on its truth grid at `resolution`: the cells
/// whose centre is farther than `clearance_m` from every occupied cell's centre, 4-connected,
/// flood-filled from the starts.
pub fn reachability(world: &World, resolution: f64, clearance_m: f64) -> Reachability {
    let grid = world.truth_grid(resolution);
    let (w, h) = (grid.width(), grid.height());
    let occupied: Vec<bool> = (0..h)
        .flat_map(|j| (0..w).map(move |i| (i, j)))
        .map(|(i, j)| CellClass::of(grid.get(i, j)) == CellClass::Occupied)
        .collect();
    // A robot centre fits where the nearest occupied cell is farther than the clearance.
    let reach = clearance_m / resolution;
    let state: Vec<u8> = DistanceMap::euclidean(w, h, &occupied)
        .values()
        .iter()
        .map(|&d| u8::from(f64::from(d) > reach))
        .collect();
    let mut out = Reachability {
        resolution,
        width: w,
        height: h,
        state,
        clearance_m,
        free_m2: 0.0,
        reachable_m2: 0.0,
        unreachable: Vec::new(),
        blocked_starts: Vec::new(),
        start_regions: Vec::new(),
    };
    let mut reached = 0;
    for (name, pose) in &world.starts {
        match out.cell([pose.x, pose.y]) {
            Some((i, j)) if out.state[j * w + i] != 0 => {
                // A start not reached by the floods of the starts before it opens a region.
                if out.state[j * w + i] == 1 {
                    out.state[j * w + i] = 2;
                    reached += flood(&mut out.state, w, h, VecDeque::from([(i, j)]), 2);
                    out.start_regions.push(name.clone());
                }
            }
            _ => out.blocked_starts.push(name.clone()),
        }
    }
    let cell_m2 = resolution * resolution;
    out.reachable_m2 = reached as f64 * cell_m2;
    let mut free = reached;
    for s in 0..w * h {
        if out.state[s] == 1 {
            out.state[s] = 3;
            let n = flood(&mut out.state, w, h, VecDeque::from([(s % w, s / w)]), 3);
            free += n;
            let at = [
                ((s % w) as f64 + 0.5) * resolution,
                ((s / w) as f64 + 0.5) * resolution,
            ];
            out.unreachable.push((n as f64 * cell_m2, at));
        }
    }
    // 3 marked the unreached regions while they were counted: back to "free, not reached".
    for v in &mut out.state {
        if *v == 3 {
            *v = 1;
        }
    }
    out.unreachable
        .sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1[1].total_cmp(&b.1[1])));
    out.free_m2 = free as f64 * cell_m2;
    out
}

/// Flood-fills the 4-connected cells of state 1 from `queue` (already marked `mark`), marking
/// them `mark`; returns how many cells carry the mark, the seeds included.
fn flood(
    state: &mut [u8],
    w: usize,
    h: usize,
    mut queue: VecDeque<(usize, usize)>,
    mark: u8,
) -> usize {
    let mut n = queue.len();
    while let Some((i, j)) = queue.pop_front() {
        let mut visit = |a: usize, b: usize| {
            if state[b * w + a] == 1 {
                state[b * w + a] = mark;
                n += 1;
                queue.push_back((a, b));
            }
        };
        if i > 0 {
            visit(i - 1, j);
        }
        if i + 1 < w {
            visit(i + 1, j);
        }
        if j > 0 {
            visit(i, j - 1);
        }
        if j + 1 < h {
            visit(i, j + 1);
        }
    }
    n
}

/// Checks on the truth grid at [`CHECK_RESOLUTION_M`] that the free configuration space of the
/// larger robot (clearance [`default_clearance_m`]) is one region holding every start: each
/// start lies in it, the starts reach each other and every free cell is reached.
pub fn check_reachable(world: &World) -> Result<Reachability, ArenaError> {
    if world.starts.is_empty() {
        return Err(ArenaError::NoStarts);
    }
    let clearance_m = default_clearance_m();
    let r = reachability(world, CHECK_RESOLUTION_M, clearance_m);
    if let Some(name) = r.blocked_starts.first() {
        let p = world.starts[name];
        return Err(ArenaError::StartBlocked {
            name: name.clone(),
            x: p.x,
            y: p.y,
            clearance_m,
        });
    }
    if let [first, second, ..] = r.start_regions.as_slice() {
        return Err(ArenaError::StartsApart {
            first: first.clone(),
            other: second.clone(),
            regions: r.start_regions.len(),
        });
    }
    if let Some(&(_, [x, y])) = r.unreachable.first() {
        return Err(ArenaError::Unreachable {
            regions: r.unreachable.len(),
            area_m2: r.unreachable.iter().map(|u| u.0).sum(),
            x,
            y,
        });
    }
    Ok(r)
}

// ---------------------------------------------------------------------------------------
// Layout, in a frame (u, v) with u along the arena's long side; mapped to (x, y) at the end.

/// What distinguishes the styles.
struct Params {
    /// Corridor width range (floor), metres.
    corridor: [f64; 2],
    /// A region is split while its long side exceeds a value drawn from this range, metres.
    room: [f64; 2],
    /// No room side is shorter, metres.
    room_min: f64,
    /// Doorway width range (clear opening), metres.
    door: [f64; 2],
    /// Chance that a room next to the corridor has a doorway into it.
    corridor_door: f64,
    /// Clutter keeps this far from walls, starts and other piles, metres.
    gap: f64,
    /// Clutter pieces aimed at per m² of room floor.
    density: f64,
    /// Chance that a piece joins an existing pile.
    pile: f64,
    /// Chance that a large room gets a zig-zag wall.
    zigzag: f64,
}

fn params(style: Style) -> Params {
    match style {
        Style::Yellow => Params {
            corridor: [1.3, 1.6],
            room: [3.5, 5.5],
            room_min: 2.5,
            door: [0.9, 1.2],
            corridor_door: 0.8,
            gap: 0.7,
            density: 0.08,
            pile: 0.0,
            zigzag: 0.0,
        },
        Style::Orange => Params {
            corridor: [1.2, 1.4],
            room: [3.5, 5.0],
            room_min: 2.4,
            door: [0.8, 1.0],
            corridor_door: 0.6,
            gap: 0.7,
            density: 0.35,
            pile: 0.1,
            zigzag: 0.6,
        },
        Style::Red => Params {
            corridor: [1.1, 1.3],
            room: [4.0, 6.5],
            room_min: 2.5,
            door: [0.8, 0.9],
            corridor_door: 0.5,
            gap: 0.7,
            density: 1.2,
            pile: 0.35,
            zigzag: 0.0,
        },
    }
}

/// `x` rounded to whole centimetres (and never −0).
fn snap(x: f64) -> f64 {
    (x * 100.0).round() / 100.0 + 0.0
}

/// A whole number of centimetres drawn uniformly from `[lo, hi]` (`lo` if empty), metres.
fn cm(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    let a = (lo * 100.0 - 1e-6).ceil() as i64;
    let b = (hi * 100.0 + 1e-6).floor() as i64;
    if b <= a {
        return a as f64 / 100.0;
    }
    rng.random_range(a..=b) as f64 / 100.0
}

/// A whole number of degrees drawn uniformly from `[lo, hi]`.
fn degrees(rng: &mut ChaCha8Rng, lo: i32, hi: i32) -> f64 {
    f64::from(rng.random_range(lo..=hi))
}

#[derive(Debug, Clone, Copy)]
struct Rect {
    lo: [f64; 2],
    hi: [f64; 2],
}

impl Rect {
    fn len(&self, a: usize) -> f64 {
        self.hi[a] - self.lo[a]
    }
}

/// A doorway: the clear opening `open` along axis `along` in the wall at `line` on the other
/// axis.
#[derive(Debug, Clone, Copy)]
struct Door {
    along: usize,
    line: f64,
    open: [f64; 2],
}

/// A straight wall from `from` to `to` along axis `along`, at `line` on the other axis; its
/// doorways are the [`Door`]s on the same line.
#[derive(Debug, Clone, Copy)]
struct WallLine {
    along: usize,
    line: f64,
    from: f64,
    to: f64,
}

/// A clutter piece: what goes into the file and its convex parts (frame coordinates).
#[derive(Debug, Clone)]
enum Shape {
    Box {
        center: [f64; 2],
        size: [f64; 2],
        angle_deg: f64,
    },
    Polygon(Vec<[f64; 2]>),
    Zigzag(Vec<[f64; 2]>),
}

struct Piece {
    shape: Shape,
    parts: Vec<Vec<[f64; 2]>>,
    pile: usize,
}

fn same(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-6
}

fn point(along: usize, s: f64, line: f64) -> [f64; 2] {
    if along == 0 { [s, line] } else { [line, s] }
}

/// Places a doorway in the wall at `line` along `along` between `lo` and `hi`, keeping
/// [`JUNCTION_M`] from both ends.
fn place_door(
    rng: &mut ChaCha8Rng,
    p: &Params,
    along: usize,
    line: f64,
    lo: f64,
    hi: f64,
) -> Option<Door> {
    let room = snap(hi - lo - 2.0 * JUNCTION_M);
    let w = cm(rng, p.door[0], p.door[1]).min(room);
    if w < p.door[0] - 1e-9 {
        return None;
    }
    let a = cm(rng, lo + JUNCTION_M, hi - JUNCTION_M - w);
    Some(Door {
        along,
        line,
        open: [a, snap(a + w)],
    })
}

struct Plan {
    walls: Vec<WallLine>,
    doors: Vec<Door>,
}

/// Splits `rect` recursively across its long side into rooms (pushed to `rooms`), each
/// dividing wall with one doorway (two if longer than 5 m), no wall ending in a doorway.
fn subdivide(rng: &mut ChaCha8Rng, p: &Params, rect: Rect, plan: &mut Plan, rooms: &mut Vec<Rect>) {
    let a = if rect.len(0) >= rect.len(1) { 0 } else { 1 };
    let b = 1 - a;
    let target = cm(rng, p.room[0], p.room[1]);
    if rect.len(a) <= target || rect.len(a) < 2.0 * p.room_min + WALL_T {
        rooms.push(rect);
        return;
    }
    let lo = rect.lo[a] + p.room_min + WALL_T / 2.0;
    let hi = rect.hi[a] - p.room_min - WALL_T / 2.0;
    let ends = [
        snap(rect.lo[b] - WALL_T / 2.0),
        snap(rect.hi[b] + WALL_T / 2.0),
    ];
    for _ in 0..24 {
        let s = cm(rng, lo, hi);
        let clash = plan.doors.iter().any(|d| {
            d.along == a
                && ends.iter().any(|&e| same(d.line, e))
                && s + WALL_T / 2.0 + JUNCTION_M > d.open[0]
                && s - WALL_T / 2.0 - JUNCTION_M < d.open[1]
        });
        if clash {
            continue;
        }
        let span = [rect.lo[b], rect.hi[b]];
        let n = if span[1] - span[0] > 5.0 { 2 } else { 1 };
        let part = (span[1] - span[0]) / n as f64;
        for k in 0..n {
            let (x0, x1) = (
                snap(span[0] + k as f64 * part),
                snap(span[0] + (k + 1) as f64 * part),
            );
            if let Some(d) = place_door(rng, p, b, s, x0, x1) {
                plan.doors.push(d);
            }
        }
        plan.walls.push(WallLine {
            along: b,
            line: s,
            from: span[0],
            to: span[1],
        });
        let mut first = rect;
        first.hi[a] = snap(s - WALL_T / 2.0);
        let mut second = rect;
        second.lo[a] = snap(s + WALL_T / 2.0);
        subdivide(rng, p, first, plan, rooms);
        subdivide(rng, p, second, plan, rooms);
        return;
    }
    rooms.push(rect);
}

/// Lays out one arena from `rng` (no checks).
fn layout(rng: &mut ChaCha8Rng, options: &ArenaOptions, size: [f64; 2]) -> Arena {
    let p = params(options.style);
    let swap = size[1] > size[0];
    let (long, short) = if swap {
        (size[1], size[0])
    } else {
        (size[0], size[1])
    };
    let floor = Rect {
        lo: [BOUNDARY_T, BOUNDARY_T],
        hi: [snap(long - BOUNDARY_T), snap(short - BOUNDARY_T)],
    };
    let mut plan = Plan {
        walls: Vec::new(),
        doors: Vec::new(),
    };
    // The corridor along u, with the floor on one or both sides.
    let cw = cm(rng, p.corridor[0], p.corridor[1]);
    let inner = floor.len(1);
    let corridor_v = if inner >= 2.0 * p.room_min + cw + 2.0 * WALL_T {
        Some(cm(
            rng,
            floor.lo[1] + p.room_min + WALL_T,
            floor.hi[1] - p.room_min - WALL_T - cw,
        ))
    } else if inner >= p.room_min + cw + WALL_T {
        Some(if rng.random_bool(0.5) {
            floor.lo[1]
        } else {
            snap(floor.hi[1] - cw)
        })
    } else {
        None
    };
    let mut sides: Vec<(Rect, Option<f64>)> = Vec::new();
    let mut corridor = None;
    match corridor_v {
        Some(v0) => {
            let v1 = snap(v0 + cw);
            corridor = Some(Rect {
                lo: [floor.lo[0], v0],
                hi: [floor.hi[0], v1],
            });
            if v0 > floor.lo[1] + 1e-6 {
                let line = snap(v0 - WALL_T / 2.0);
                plan.walls.push(WallLine {
                    along: 0,
                    line,
                    from: floor.lo[0],
                    to: floor.hi[0],
                });
                let mut r = floor;
                r.hi[1] = snap(v0 - WALL_T);
                sides.push((r, Some(line)));
            }
            if v1 < floor.hi[1] - 1e-6 {
                let line = snap(v1 + WALL_T / 2.0);
                plan.walls.push(WallLine {
                    along: 0,
                    line,
                    from: floor.lo[0],
                    to: floor.hi[0],
                });
                let mut r = floor;
                r.lo[1] = snap(v1 + WALL_T);
                sides.push((r, Some(line)));
            }
        }
        None => sides.push((floor, None)),
    }
    let mut rooms: Vec<Rect> = Vec::new();
    for (side, line) in sides {
        let mut side_rooms = Vec::new();
        subdivide(rng, &p, side, &mut plan, &mut side_rooms);
        if let Some(line) = line {
            // Doorways into the corridor: some rooms next to it, at least one per side.
            let next: Vec<usize> = (0..side_rooms.len())
                .filter(|&k| {
                    let r = side_rooms[k];
                    same(r.hi[1] + WALL_T / 2.0, line) || same(r.lo[1] - WALL_T / 2.0, line)
                })
                .collect();
            let mut any = false;
            for &k in &next {
                if rng.random_bool(p.corridor_door)
                    && let Some(d) =
                        place_door(rng, &p, 0, line, side_rooms[k].lo[0], side_rooms[k].hi[0])
                {
                    plan.doors.push(d);
                    any = true;
                }
            }
            if !any && !next.is_empty() {
                let k = next[rng.random_range(0..next.len())];
                if let Some(d) =
                    place_door(rng, &p, 0, line, side_rooms[k].lo[0], side_rooms[k].hi[0])
                {
                    plan.doors.push(d);
                }
            }
        }
        rooms.extend(side_rooms);
    }
    // Clutter and a start in every room; the corridor gets a start only.
    let mut pieces: Vec<Piece> = Vec::new();
    let mut starts: Vec<([f64; 2], f64)> = Vec::new();
    let mut floors: Vec<(Rect, bool)> = rooms.iter().map(|r| (*r, false)).collect();
    if let Some(c) = corridor {
        floors.push((c, true));
    }
    for (room, is_corridor) in &floors {
        let start = [
            cm(rng, room.lo[0] + START_WALL_M, room.hi[0] - START_WALL_M),
            cm(rng, room.lo[1] + START_WALL_M, room.hi[1] - START_WALL_M),
        ];
        let heading = f64::from(45 * rng.random_range(-3..=4));
        starts.push((start, heading));
        if !is_corridor {
            clutter(
                rng,
                &p,
                options.style,
                room,
                start,
                &plan.doors,
                &mut pieces,
            );
        }
    }
    assemble(options, size, swap, &plan, &floors, &starts, &pieces)
}

/// Distance from `q` to the segment `a`–`b`.
fn point_segment(q: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((q[0] - a[0]) * dx + (q[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (ex, ey) = (a[0] + t * dx - q[0], a[1] + t * dy - q[1]);
    (ex * ex + ey * ey).sqrt()
}

/// Distance between two convex polygons (0 if they overlap).
fn polygon_distance(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    if sat_penetration(a, b) > 0.0 {
        return 0.0;
    }
    let one_way = |p: &[[f64; 2]], q: &[[f64; 2]]| {
        p.iter()
            .flat_map(|&v| (0..q.len()).map(move |k| point_segment(v, q[k], q[(k + 1) % q.len()])))
            .fold(f64::INFINITY, f64::min)
    };
    one_way(a, b).min(one_way(b, a))
}

/// Distance from `q` to a convex polygon (0 inside).
fn point_polygon(q: [f64; 2], poly: &[[f64; 2]]) -> f64 {
    let n = poly.len();
    let cross = |k: usize| {
        let (a, b) = (poly[k], poly[(k + 1) % n]);
        (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0])
    };
    let inside = (0..n).all(|k| cross(k) >= 0.0) || (0..n).all(|k| cross(k) <= 0.0);
    if inside {
        return 0.0;
    }
    (0..n)
        .map(|k| point_segment(q, poly[k], poly[(k + 1) % n]))
        .fold(f64::INFINITY, f64::min)
}

/// The convex pieces of a wall segment as the world loader builds them (extended by half the
/// thickness at both ends).
fn segment_part(p: [f64; 2], q: [f64; 2], t: f64) -> Vec<[f64; 2]> {
    let d = [q[0] - p[0], q[1] - p[1]];
    let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
    rect_vertices(
        [(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0],
        [len / 2.0 + t / 2.0, t / 2.0],
        libm::atan2(d[1], d[0]),
    )
    .to_vec()
}

/// Whether the points (counter-clockwise or clockwise) form a convex polygon whose every turn
/// is clearly one way and whose area is at least `min_area`.
fn clearly_convex(points: &[[f64; 2]], min_area: f64) -> bool {
    let n = points.len();
    let area2: f64 = (0..n)
        .map(|k| {
            let (p, q) = (points[k], points[(k + 1) % n]);
            p[0] * q[1] - q[0] * p[1]
        })
        .sum();
    if area2.abs() < 2.0 * min_area {
        return false;
    }
    let sign = area2.signum();
    (0..n).all(|k| {
        let (a, b, c) = (points[k], points[(k + 1) % n], points[(k + 2) % n]);
        let cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]);
        cross * sign > 1e-4
    })
}

/// A box piece centred at `c`.
fn box_piece(c: [f64; 2], size: [f64; 2], angle_deg: f64) -> Shape {
    Shape::Box {
        center: c,
        size,
        angle_deg,
    }
}

/// A convex polygon of `n` vertices on an ellipse of radii `r` turned by `turn_deg`, centred
/// at `c`, vertices rounded to centimetres.
fn polygon_piece(rng: &mut ChaCha8Rng, c: [f64; 2], n: i32, r: [f64; 2], turn_deg: f64) -> Shape {
    let step = 360 / n;
    let (st, ct) = libm::sincos(turn_deg.to_radians());
    let points = (0..n)
        .map(|k| {
            let a = f64::from(k * step + rng.random_range(-(step / 4)..=step / 4));
            let (s, co) = libm::sincos(a.to_radians());
            let (x, y) = (r[0] * co, r[1] * s);
            [snap(c[0] + ct * x - st * y), snap(c[1] + st * x + ct * y)]
        })
        .collect();
    Shape::Polygon(points)
}

fn parts_of(shape: &Shape) -> Vec<Vec<[f64; 2]>> {
    match shape {
        Shape::Box {
            center,
            size,
            angle_deg,
        } => vec![
            rect_vertices(
                *center,
                [size[0] / 2.0, size[1] / 2.0],
                angle_deg.to_radians(),
            )
            .to_vec(),
        ],
        Shape::Polygon(points) => vec![points.clone()],
        Shape::Zigzag(points) => points
            .windows(2)
            .map(|w| segment_part(w[0], w[1], WALL_T))
            .collect(),
    }
}

/// Draws a clutter piece of the style at a random place of `room` (or next to `near`).
fn draw_piece(rng: &mut ChaCha8Rng, style: Style, room: &Rect, near: Option<[f64; 2]>) -> Shape {
    let c = match near {
        Some(q) => [
            snap(q[0] + cm(rng, -0.3, 0.3)),
            snap(q[1] + cm(rng, -0.3, 0.3)),
        ],
        None => [
            cm(rng, room.lo[0], room.hi[0]),
            cm(rng, room.lo[1], room.hi[1]),
        ],
    };
    match style {
        Style::Yellow => {
            let size = [cm(rng, 0.4, 1.0), cm(rng, 0.3, 0.6)];
            let angle = if rng.random_bool(0.6) {
                f64::from(90 * rng.random_range(0..=1))
            } else {
                degrees(rng, -30, 30)
            };
            box_piece(c, size, angle)
        }
        Style::Orange => match rng.random_range(0..20) {
            0..8 => {
                // A slab leaning at an odd angle (a ramp).
                let size = [cm(rng, 0.8, 1.4), cm(rng, 0.15, 0.3)];
                let angle = degrees(rng, 15, 75) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                box_piece(c, size, angle)
            }
            8..15 => box_piece(
                c,
                [cm(rng, 0.3, 0.8), cm(rng, 0.3, 0.8)],
                degrees(rng, -89, 90),
            ),
            _ => {
                let n = rng.random_range(3..=5);
                let r = [cm(rng, 0.2, 0.45), cm(rng, 0.15, 0.35)];
                let turn = degrees(rng, 0, 179);
                polygon_piece(rng, c, n, r, turn)
            }
        },
        Style::Red => match rng.random_range(0..20) {
            0..9 => box_piece(
                c,
                [cm(rng, 0.12, 0.45), cm(rng, 0.1, 0.35)],
                degrees(rng, -89, 90),
            ),
            9..18 => {
                let n = rng.random_range(3..=6);
                let r = [cm(rng, 0.1, 0.3), cm(rng, 0.08, 0.25)];
                let turn = degrees(rng, 0, 179);
                polygon_piece(rng, c, n, r, turn)
            }
            _ => {
                // A remain of a wall, nearly square to the arena.
                let angle = f64::from(90 * rng.random_range(0..=1)) + degrees(rng, -8, 8);
                box_piece(c, [cm(rng, 0.6, 1.4), 0.1], angle)
            }
        },
    }
}

/// The centre of a piece's first part's bounding box.
fn centre_of(parts: &[Vec<[f64; 2]>]) -> [f64; 2] {
    let v = &parts[0];
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in v {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0]
}

/// A zig-zag wall along the long side of `room`, if it is large enough.
fn draw_zigzag(rng: &mut ChaCha8Rng, room: &Rect) -> Option<Shape> {
    let a = if room.len(0) >= room.len(1) { 0 } else { 1 };
    let b = 1 - a;
    if room.len(a) < 3.2 || room.len(b) < 2.4 {
        return None;
    }
    let length = snap(room.len(a) * cm(rng, 0.4, 0.6));
    let n = rng.random_range(3..=4);
    let amp = cm(rng, 0.3, 0.5);
    let s0 = cm(rng, room.lo[a], room.hi[a] - length);
    let mid = cm(rng, room.lo[b] + 1.0, room.hi[b] - 1.0);
    let points = (0..=n)
        .map(|k| {
            let s = snap(s0 + length * f64::from(k) / f64::from(n));
            let off = if k % 2 == 0 { -amp / 2.0 } else { amp / 2.0 };
            point(a, s, snap(mid + off))
        })
        .collect();
    Some(Shape::Zigzag(points))
}

/// Fills `room` with the style's clutter, away from its walls, its start and the doorways.
fn clutter(
    rng: &mut ChaCha8Rng,
    p: &Params,
    style: Style,
    room: &Rect,
    start: [f64; 2],
    doors: &[Door],
    pieces: &mut Vec<Piece>,
) {
    let zones: Vec<Vec<[f64; 2]>> = doors
        .iter()
        .map(|d| {
            let (a0, a1) = (d.open[0] - 0.1, d.open[1] + 0.1);
            let (l0, l1) = (d.line - DOOR_ZONE_M, d.line + DOOR_ZONE_M);
            vec![
                point(d.along, a0, l0),
                point(d.along, a1, l0),
                point(d.along, a1, l1),
                point(d.along, a0, l1),
            ]
        })
        .filter(|z| {
            z.iter().any(|q| {
                q[0] > room.lo[0] - 1.0
                    && q[0] < room.hi[0] + 1.0
                    && q[1] > room.lo[1] - 1.0
                    && q[1] < room.hi[1] + 1.0
            })
        })
        .collect();
    let first = pieces.len();
    let fits = |parts: &[Vec<[f64; 2]>], pile: usize, pieces: &[Piece]| {
        parts.iter().all(|part| {
            part.iter()
                .all(|q| (0..2).all(|k| q[k] >= room.lo[k] + p.gap && q[k] <= room.hi[k] - p.gap))
                && point_polygon(start, part) >= START_CLEAR_M
                && zones.iter().all(|z| sat_penetration(part, z) <= 0.0)
                && pieces[first..]
                    .iter()
                    .filter(|o| o.pile != pile)
                    .all(|o| o.parts.iter().all(|q| polygon_distance(part, q) >= p.gap))
        })
    };
    if p.zigzag > 0.0 && rng.random_bool(p.zigzag) {
        for _ in 0..10 {
            if let Some(shape) = draw_zigzag(rng, room) {
                let parts = parts_of(&shape);
                if fits(&parts, usize::MAX, pieces) {
                    let pile = pieces.len();
                    pieces.push(Piece { shape, parts, pile });
                    break;
                }
            }
        }
    }
    let area = room.len(0) * room.len(1);
    let target = (p.density * area).round() as usize;
    let mut placed = 0;
    for _ in 0..target * 30 {
        if placed >= target {
            break;
        }
        let own: Vec<usize> = (first..pieces.len())
            .filter(|&k| !matches!(pieces[k].shape, Shape::Zigzag(_)))
            .collect();
        let join = (!own.is_empty() && p.pile > 0.0 && rng.random_bool(p.pile))
            .then(|| own[rng.random_range(0..own.len())]);
        let shape = draw_piece(rng, style, room, join.map(|k| centre_of(&pieces[k].parts)));
        if let Shape::Polygon(points) = &shape
            && !clearly_convex(points, 0.004)
        {
            continue;
        }
        let pile = match join {
            Some(k) => {
                let pile = pieces[k].pile;
                if pieces[first..].iter().filter(|o| o.pile == pile).count() >= 3 {
                    continue;
                }
                pile
            }
            None => pieces.len(),
        };
        let parts = parts_of(&shape);
        if fits(&parts, pile, pieces) {
            pieces.push(Piece { shape, parts, pile });
            placed += 1;
        }
    }
}

/// The world file and rooms of a layout, mapped from the (u, v) frame to (x, y).
fn assemble(
    options: &ArenaOptions,
    size: [f64; 2],
    swap: bool,
    plan: &Plan,
    floors: &[(Rect, bool)],
    starts: &[([f64; 2], f64)],
    pieces: &[Piece],
) -> Arena {
    let xy = |q: [f64; 2]| if swap { [q[1], q[0]] } else { q };
    // A direction at `a` degrees in (u, v) is at 90° − a in (x, y) (a mirror).
    let angle = |a: f64| {
        let a = if swap { 90.0 - a } else { a };
        let a = a.rem_euclid(360.0);
        if a > 180.0 { a - 360.0 } else { a }
    };
    let mut walls = Vec::new();
    for w in &plan.walls {
        let mut open: Vec<[f64; 2]> = plan
            .doors
            .iter()
            .filter(|d| d.along == w.along && same(d.line, w.line))
            .filter(|d| d.open[0] >= w.from - 1e-6 && d.open[1] <= w.to + 1e-6)
            .map(|d| d.open)
            .collect();
        open.sort_by(|a, b| a[0].total_cmp(&b[0]));
        let mut cur = w.from;
        let mut push = |a: f64, b: f64| {
            if b - a > 0.02 {
                walls.push(WallSpec {
                    points: vec![xy(point(w.along, a, w.line)), xy(point(w.along, b, w.line))],
                    thickness: WALL_T,
                });
            }
        };
        for o in open {
            push(cur, snap(o[0] - WALL_T / 2.0));
            cur = snap(o[1] + WALL_T / 2.0);
        }
        push(cur, w.to);
    }
    let (mut boxes, mut polygons) = (Vec::new(), Vec::new());
    for piece in pieces {
        match &piece.shape {
            Shape::Box {
                center,
                size,
                angle_deg,
            } => boxes.push(BoxSpec {
                center: xy(*center),
                size: *size,
                angle_deg: angle(*angle_deg),
            }),
            Shape::Polygon(points) => polygons.push(PolygonSpec {
                points: points.iter().map(|q| xy(*q)).collect(),
            }),
            Shape::Zigzag(points) => walls.push(WallSpec {
                points: points.iter().map(|q| xy(*q)).collect(),
                thickness: WALL_T,
            }),
        }
    }
    let mut rooms: Vec<(Room, f64)> = floors
        .iter()
        .zip(starts)
        .map(|((r, corridor), (s, heading))| {
            let room = Room {
                name: String::new(),
                min: xy(r.lo),
                max: xy(r.hi),
                start: xy(*s),
                corridor: *corridor,
            };
            (room, angle(*heading))
        })
        .collect();
    rooms.sort_by(|(a, _), (b, _)| {
        a.min[1]
            .total_cmp(&b.min[1])
            .then(a.min[0].total_cmp(&b.min[0]))
    });
    let mut start_specs = std::collections::BTreeMap::new();
    let rooms: Vec<Room> = rooms
        .into_iter()
        .enumerate()
        .map(|(k, (mut room, heading))| {
            room.name = format!("room{k}");
            start_specs.insert(
                room.name.clone(),
                StartSpec {
                    x: room.start[0],
                    y: room.start[1],
                    theta_deg: heading,
                },
            );
            room
        })
        .collect();
    let n_rooms = rooms.iter().filter(|r| !r.corridor).count();
    let corridor = if rooms.iter().any(|r| r.corridor) {
        " off a corridor"
    } else {
        ""
    };
    let spec = WorldSpec {
        name: format!("{}-{}", options.style, options.seed),
        description: format!(
            "generated {} arena, {} × {} m, seed {}: {} room{}{corridor}, {} boxes, {} polygons",
            options.style,
            number(size[0]),
            number(size[1]),
            options.seed,
            n_rooms,
            if n_rooms == 1 { "" } else { "s" },
            boxes.len(),
            polygons.len()
        ),
        arena: ArenaSpec {
            width: size[0],
            height: size[1],
            boundary_thickness: BOUNDARY_T,
        },
        walls,
        boxes,
        polygons,
        starts: start_specs,
        image: None,
    };
    Arena {
        options: ArenaOptions { size, ..*options },
        spec,
        rooms,
    }
}

/// A length as the shortest text that gives it back to the centimetre: `12`, `12.5`, `0.35`.
fn number(x: f64) -> String {
    let s = format!("{:.2}", snap(x));
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// A coordinate, metres, to the centimetre.
fn coord(x: f64) -> String {
    format!("{:.2}", snap(x))
}

fn pair(p: [f64; 2]) -> String {
    format!("[{}, {}]", coord(p[0]), coord(p[1]))
}

fn points(ps: &[[f64; 2]]) -> String {
    let list: Vec<String> = ps.iter().map(|p| pair(*p)).collect();
    format!("[{}]", list.join(", "))
}

/// An angle, degrees: whole degrees as such, others to the hundredth.
fn angle_text(a: f64) -> String {
    let a = (a * 100.0).round() / 100.0 + 0.0;
    if a == a.round() {
        format!("{a:.0}")
    } else {
        format!("{a:.2}")
    }
}

/// The arena as a world file: a comment header with the seed, style, size and the command
/// that makes the file again, then the world (schema in `worlds/README.md`), coordinates to
/// the centimetre, so that the text is the same on every machine.
pub fn to_toml(arena: &Arena) -> String {
    let o = &arena.options;
    let s = &arena.spec;
    let size = format!("{}x{}", number(o.size[0]), number(o.size[1]));
    let mut t = String::new();
    let _ = writeln!(
        t,
        "# A generated RoboCup-Rescue-like arena: style {}, {} m, seed {}.",
        o.style, size, o.seed
    );
    let _ = writeln!(
        t,
        "# `mapmerge arena --seed {} --size {size} --style {} --out FILE.toml` writes this file",
        o.seed, o.style
    );
    let _ = writeln!(
        t,
        "# again, the same on any machine. It is an ordinary world file (worlds/README.md):"
    );
    let _ = writeln!(
        t,
        "# edit it freely; every free region was reachable from the starts as generated."
    );
    let _ = writeln!(t, "name = \"{}\"", s.name);
    let _ = writeln!(t, "description = \"{}\"", s.description);
    let _ = writeln!(t);
    let _ = writeln!(t, "[arena]");
    let _ = writeln!(t, "width = {}", coord(s.arena.width));
    let _ = writeln!(t, "height = {}", coord(s.arena.height));
    let _ = writeln!(
        t,
        "boundary_thickness = {}",
        coord(s.arena.boundary_thickness)
    );
    if !s.walls.is_empty() {
        let _ = writeln!(t);
        let _ = writeln!(
            t,
            "# Walls: the corridor's sides and the room dividers (doorways are the gaps), then"
        );
        let _ = writeln!(t, "# any zig-zag walls inside rooms.");
    }
    for w in &s.walls {
        let _ = writeln!(t, "[[walls]]");
        let _ = writeln!(t, "points = {}", points(&w.points));
        let _ = writeln!(t, "thickness = {}", coord(w.thickness));
    }
    if !s.boxes.is_empty() {
        let _ = writeln!(t);
        let _ = writeln!(t, "# Clutter: boxes, slabs and rubble.");
    }
    for b in &s.boxes {
        let _ = writeln!(t, "[[boxes]]");
        let _ = writeln!(t, "center = {}", pair(b.center));
        let _ = writeln!(t, "size = {}", pair(b.size));
        let _ = writeln!(t, "angle_deg = {}", angle_text(b.angle_deg));
    }
    if !s.polygons.is_empty() {
        let _ = writeln!(t);
        let _ = writeln!(t, "# Broken pieces: convex polygons.");
    }
    for p in &s.polygons {
        let _ = writeln!(t, "[[polygons]]");
        let _ = writeln!(t, "points = {}", points(&p.points));
    }
    let _ = writeln!(t);
    let _ = writeln!(
        t,
        "# One start per room, named as the room; its floor from the lower-left to the upper-right corner."
    );
    // Starts by room order (room10 after room9), then any others by name.
    let mut names: Vec<&String> = arena.rooms.iter().map(|r| &r.name).collect();
    names.extend(
        s.starts
            .keys()
            .filter(|n| !arena.rooms.iter().any(|r| &r.name == *n)),
    );
    for name in names {
        let Some(st) = s.starts.get(name) else {
            continue;
        };
        let _ = writeln!(t, "[starts.{name}]");
        if let Some(r) = arena.rooms.iter().find(|r| &r.name == name) {
            let what = if r.corridor { "the corridor" } else { "a room" };
            let _ = writeln!(
                t,
                "# {what}, floor {} to {}, {} m × {} m",
                pair(r.min),
                pair(r.max),
                number(r.max[0] - r.min[0]),
                number(r.max[1] - r.min[1])
            );
        }
        let _ = writeln!(t, "x = {}", coord(st.x));
        let _ = writeln!(t, "y = {}", coord(st.y));
        let _ = writeln!(t, "theta_deg = {}", angle_text(st.theta_deg));
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose2;

    #[test]
    fn sizes_parse_and_errors_name_the_value() {
        assert_eq!(parse_size("12x10").unwrap(), [12.0, 10.0]);
        assert_eq!(parse_size("12×10").unwrap(), [12.0, 10.0]);
        assert_eq!(parse_size(" 12.5 X 8 ").unwrap(), [12.5, 8.0]);
        for bad in ["12", "12x", "x10", "12x10x3", "twelve x 10", ""] {
            let e = parse_size(bad).unwrap_err().to_string();
            assert!(
                e.contains(&format!("`{bad}`")) && e.contains("WIDTHxHEIGHT"),
                "{e}"
            );
        }
        let e = parse_size("3x10").unwrap_err().to_string();
        assert!(
            e.contains("width 3 m") && e.contains("from 4 to 60 m"),
            "{e}"
        );
        let e = parse_size("12x100").unwrap_err().to_string();
        assert!(e.contains("height 100 m"), "{e}");
        assert!(parse_size("NaNx10").is_err() && parse_size("infx10").is_err());
        let e = generate(&ArenaOptions {
            size: [f64::NAN, 10.0],
            ..ArenaOptions::default()
        })
        .unwrap_err();
        assert!(matches!(e, ArenaError::Size { side: "width", .. }), "{e}");
    }

    #[test]
    fn styles_parse_and_print() {
        for s in Style::ALL {
            assert_eq!(s.to_string().parse::<Style>().unwrap(), s);
        }
        assert_eq!("Orange".parse::<Style>().unwrap(), Style::Orange);
        let e = "blue".parse::<Style>().unwrap_err().to_string();
        assert!(
            e.contains("`blue`") && e.contains("yellow, orange or red"),
            "{e}"
        );
    }

    #[test]
    fn polygon_distance_is_exact_for_squares() {
        let sq = |x: f64| vec![[x, 0.0], [x + 1.0, 0.0], [x + 1.0, 1.0], [x, 1.0]];
        assert!((polygon_distance(&sq(0.0), &sq(1.5)) - 0.5).abs() < 1e-12);
        assert_eq!(polygon_distance(&sq(0.0), &sq(0.5)), 0.0);
        assert!((point_polygon([3.0, 0.5], &sq(0.0)) - 2.0).abs() < 1e-12);
        assert_eq!(point_polygon([0.5, 0.5], &sq(0.0)), 0.0);
    }

    /// A wall across the arena with no doorway leaves the far side unreached; a doorway
    /// joins it; a start inside a wall is reported.
    #[test]
    fn the_check_finds_unreachable_regions_and_blocked_starts() {
        let world = |walls: &str, y: f64| {
            World::from_toml_str(
                &format!(
                    "name = \"t\"\n[arena]\nwidth = 6.0\nheight = 4.0\n{walls}\n[starts.a]\nx = 1.0\ny = {y}\n"
                ),
                "t.toml",
            )
            .unwrap()
        };
        let solid = "[[walls]]\npoints = [[3.0, 0.0], [3.0, 4.0]]";
        match check_reachable(&world(solid, 1.0)) {
            Err(ArenaError::Unreachable {
                regions,
                area_m2,
                x,
                ..
            }) => {
                assert_eq!(regions, 1);
                assert!(x > 3.0 && area_m2 > 4.0, "{x} {area_m2}");
            }
            other => panic!("{other:?}"),
        }
        // Starts on both sides of the solid wall: every cell is reached, but not from one start.
        let mut apart = world(solid, 1.0);
        apart.starts.insert("b".into(), Pose2::new(5.0, 1.0, 0.0));
        match check_reachable(&apart) {
            Err(ArenaError::StartsApart {
                first,
                other,
                regions,
            }) => {
                assert_eq!((first.as_str(), other.as_str(), regions), ("a", "b", 2));
            }
            other => panic!("{other:?}"),
        }
        let door = "[[walls]]\npoints = [[3.0, 0.0], [3.0, 1.5]]\n[[walls]]\npoints = [[3.0, 2.5], [3.0, 4.0]]";
        let r = check_reachable(&world(door, 1.0)).unwrap();
        assert!(r.unreachable.is_empty() && (r.reachable_m2 - r.free_m2).abs() < 1e-9);
        assert!(r.is_reached([5.0, 3.0]));
        // A 0.3 m opening is narrower than the 0.5 m the clearance asks for.
        let narrow = "[[walls]]\npoints = [[3.0, 0.0], [3.0, 1.8]]\n[[walls]]\npoints = [[3.0, 2.2], [3.0, 4.0]]";
        assert!(matches!(
            check_reachable(&world(narrow, 1.0)),
            Err(ArenaError::Unreachable { .. })
        ));
        assert!(matches!(
            check_reachable(&world(door, 0.05)),
            Err(ArenaError::StartBlocked { .. })
        ));
    }
}
