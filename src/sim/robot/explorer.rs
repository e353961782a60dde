//! The frontier explorer, working on the robot's own map.
//!
//! **Explorer.** At most every `replan_period_s` (and when its target is reached) the
//! explorer searches its belief grid breadth-first (8-connected) from its *estimated* cell,
//! through free cells at least `half width + clearance_m` from every occupied cell, for the
//! nearest *frontier* (a free cell next to an unknown one), and follows the path with a
//! pure-pursuit law. With a `region` (the operator's assignment, world metres) only frontiers
//! inside it count; membership is tested in world coordinates by converting map coordinates
//! with the *true* pose of the map frame — the simulator stands in for the operator who draws
//! the region on the robot's own map. The search stays inside the box of the known cells
//! (and the start), and the clearances (chamfer distances to the occupied cells) are kept from
//! plan to plan, redone only near cells whose occupancy changed since — the same values as one
//! chamfer pass over the whole map.
//!
//! **Getting stuck.** A robot commanded forward whose estimate moved less than 5 cm in
//! `stuck_time_s`, or touching something for `contact_time_s`, backs off (reverses while
//! turning) for `backoff_time_s`, blacklists its target and replans. A target not reached in
//! `give_up_s` is blacklisted too. A plan that finds nothing is followed by a 2 s turn in
//! place (new frontiers may appear); after three such plans in a row the blacklist is
//! forgiven (the map has grown, a target given up may be reachable now), and only when
//! three plans find nothing with an empty blacklist does the explorer stop.
//!
//! **Keeping clear.** Contacts make the body slide sideways, which no wheel encoder sees,
//! so the explorer avoids them: it plans through cells that leave room to turn in place
//! (the footprint's swept radius + `clearance_m` + 5 cm) and falls back to the tight
//! corridor (half width + `clearance_m`) only when no frontier is reachable otherwise; it
//! slows down when its own map shows an obstacle less than 0.4 m ahead of (or, reversing,
//! behind) the footprint and stops 8 cm short; touching anything for `contact_time_s`
//! (0.3 s) makes it back off.

use super::drive::{ControlInput, DriveCommand, StuckMonitor, steer};
use super::kind::RobotKind;
use crate::grid::BeliefGrid;
use crate::metric::distance::{CHAMFER_ORTHOGONAL, chamfer};
use crate::sim::mapping::MapChanges;
use crate::sim::norm;
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use std::collections::VecDeque;

/// An axis-aligned rectangle of the world, metres: the operator's assignment.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// Lower-left corner `[x, y]`, metres.
    pub min: [f64; 2],
    /// Upper-right corner `[x, y]`, metres.
    pub max: [f64; 2],
}

impl Region {
    /// Whether the world point `p` (metres) is inside.
    pub fn contains(&self, p: [f64; 2]) -> bool {
        p[0] >= self.min[0] && p[0] <= self.max[0] && p[1] >= self.min[1] && p[1] <= self.max[1]
    }
}

/// Parameters of the frontier explorer.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExploreParams {
    /// Top speed, m/s.
    pub max_speed_mps: f64,
    /// Top turn rate, rad/s.
    pub max_turn_rps: f64,
    /// Time between plans, seconds.
    pub replan_period_s: f64,
    /// Extra clearance kept from occupied cells beyond half the robot's width, metres.
    pub clearance_m: f64,
    /// Frontiers closer than this are ignored, metres.
    pub min_frontier_distance_m: f64,
    /// Pure-pursuit look-ahead, metres.
    pub lookahead_m: f64,
    /// Commanded forward but no progress for this long means stuck, seconds.
    pub stuck_time_s: f64,
    /// Touching something for this long means stuck, seconds.
    pub contact_time_s: f64,
    /// Reversing time after getting stuck, seconds.
    pub backoff_time_s: f64,
    /// A target not reached in this time is given up, seconds.
    pub give_up_s: f64,
}

impl Default for ExploreParams {
    fn default() -> Self {
        ExploreParams {
            max_speed_mps: 0.3,
            max_turn_rps: 1.0,
            replan_period_s: 1.5,
            clearance_m: 0.06,
            min_frontier_distance_m: 0.3,
            lookahead_m: 0.35,
            stuck_time_s: 3.0,
            contact_time_s: 0.3,
            backoff_time_s: 1.2,
            give_up_s: 40.0,
        }
    }
}

/// The frontier explorer (see the module docs).
#[derive(Debug, Clone)]
pub struct Explorer {
    params: ExploreParams,
    half_width: f64,
    half_length: f64,
    region: Option<Region>,
    rng: ChaCha8Rng,
    monitor: StuckMonitor,
    last: DriveCommand,
    /// Path to follow, map frame, metres; the last point is the target.
    path: Vec<[f64; 2]>,
    target_since: f64,
    next_plan: f64,
    blacklist: Vec<[f64; 2]>,
    /// Plans in a row that found no frontier (each followed by a turn in place).
    failures: u32,
    done: bool,
    spin_until: f64,
    clearance: Clearance,
    // Reused planning buffers, over the search window with a border of one cell: each
    // cell's [`Reach`], and for reached cells the distance in steps from the start and the
    // cell it was reached from.
    reach: Vec<Reach>,
    visits: Vec<Visit>,
    queue: VecDeque<u32>,
}

/// Whether the breadth-first search may enter a cell of its window, and whether it has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
enum Reach {
    /// Not looked at yet.
    Unseen,
    /// Too close to a wall, not known free, or the window's border.
    Blocked,
    /// Reached (queued or done).
    Reached,
}

/// A reached cell's distance in steps from the start and the cell it was reached from.
#[derive(Clone, Copy, Debug, Default)]
struct Visit {
    dist: u32,
    parent: u32,
}

/// The clearance of every cell of a map: the chamfer distance ([`chamfer`], 1/10 cell) to
/// the nearest occupied cell, at most `cap`; brought up to date from the mapper's
/// [`MapChanges`] by redoing only the tiles near an occupancy change. A cell's capped
/// distance depends only on the occupied cells within `cap / CHAMFER_ORTHOGONAL` cells of
/// it, and the chamfer passes over any rectangle holding a cell and those occupied cells give
/// it exactly, so each value equals that of one pass over the whole map.
#[derive(Debug, Clone, Default)]
struct Clearance {
    /// Row-major from the bottom row, one value per map cell.
    values: Vec<u16>,
    width: usize,
    height: usize,
    cap: u16,
    /// The mapper's update the values reflect.
    update: u32,
    /// Tiles to redo, and the rectangle being redone.
    dirty: Vec<bool>,
    scratch: Vec<u16>,
}

impl Clearance {
    /// Brings the values up to date with `map`, whose changes are `changes`, capped at `cap`.
    fn update(&mut self, map: &BeliefGrid, changes: &MapChanges, cap: u16) {
        let (w, h) = (map.width(), map.height());
        if (w, h, cap) != (self.width, self.height, self.cap) || changes.updates() < self.update {
            // Another map (or cap): every value from scratch.
            self.values.clear();
            self.values.resize(w * h, cap);
            (self.width, self.height, self.cap, self.update) = (w, h, cap, 0);
        }
        let tile = MapChanges::TILE;
        let reach = usize::from(cap.div_ceil(CHAMFER_ORTHOGONAL));
        let spread = reach.div_ceil(tile);
        let (tw, th) = changes.tiles();
        self.dirty.clear();
        self.dirty.resize(tw * th, false);
        for tj in 0..th {
            for ti in 0..tw {
                if changes.occupancy_changed(ti, tj) > self.update {
                    for b in tj.saturating_sub(spread)..=(tj + spread).min(th - 1) {
                        for a in ti.saturating_sub(spread)..=(ti + spread).min(tw - 1) {
                            self.dirty[b * tw + a] = true;
                        }
                    }
                }
            }
        }
        let cells = map.cells();
        for tj in 0..th {
            let mut ti = 0;
            while ti < tw {
                if !self.dirty[tj * tw + ti] {
                    ti += 1;
                    continue;
                }
                let first = ti;
                while ti < tw && self.dirty[tj * tw + ti] {
                    ti += 1;
                }
                // Tiles first..ti of row tj, and the rectangle reach cells around them.
                let (x0, x1) = (first * tile, (ti * tile).min(w) - 1);
                let (y0, y1) = (tj * tile, ((tj + 1) * tile).min(h) - 1);
                let (ox0, ox1) = (x0.saturating_sub(reach), (x1 + reach).min(w - 1));
                let (oy0, oy1) = (y0.saturating_sub(reach), (y1 + reach).min(h - 1));
                let ow = ox1 - ox0 + 1;
                self.scratch.clear();
                for y in oy0..=oy1 {
                    let row = &cells[y * w + ox0..=y * w + ox1];
                    self.scratch
                        .extend(row.iter().map(|&v| if v < 0 { 0 } else { cap }));
                }
                chamfer(&mut self.scratch, ow, oy1 - oy0 + 1);
                for y in y0..=y1 {
                    let from = (y - oy0) * ow + (x0 - ox0);
                    self.values[y * w + x0..=y * w + x1]
                        .copy_from_slice(&self.scratch[from..=from + (x1 - x0)]);
                }
            }
        }
        self.update = changes.updates();
    }
}

impl Explorer {
    pub(super) fn new(
        params: ExploreParams,
        kind: RobotKind,
        region: Option<Region>,
        rng: ChaCha8Rng,
    ) -> Self {
        Explorer {
            params,
            half_width: kind.footprint_m()[1] / 2.0,
            half_length: kind.footprint_m()[0] / 2.0,
            region,
            rng,
            monitor: StuckMonitor::default(),
            last: DriveCommand::default(),
            path: Vec::new(),
            target_since: 0.0,
            next_plan: 0.0,
            blacklist: Vec::new(),
            failures: 0,
            done: false,
            spin_until: 0.0,
            clearance: Clearance::default(),
            reach: Vec::new(),
            visits: Vec::new(),
            queue: VecDeque::new(),
        }
    }

    /// Whether the explorer has given up finding frontiers.
    pub fn is_done(&self) -> bool {
        self.done
    }

    pub(super) fn command(&mut self, input: &ControlInput) -> DriveCommand {
        let cmd = self.decide(input);
        // The stuck monitor judges the wish: a robot held still by its guard in front of
        // an obstacle is as stuck as one pushing against it.
        self.last = cmd;
        let guarded = self.guard(input, cmd);
        if cmd.v > 0.0 { guarded } else { cmd }
    }

    fn decide(&mut self, input: &ControlInput) -> DriveCommand {
        let t = input.t;
        let p = self.params.clone();
        if let Some(c) = self.monitor.backing_off(t) {
            return self.guard(input, c);
        }
        if self.done {
            return DriveCommand::default();
        }
        if self
            .monitor
            .stuck(input, self.last, p.stuck_time_s, p.contact_time_s)
        {
            if let Some(target) = self.path.last() {
                self.blacklist.push(*target);
            }
            self.path.clear();
            self.monitor
                .start_backoff(t, p.backoff_time_s, &mut self.rng);
            self.next_plan = t + p.backoff_time_s;
            let c = self.monitor.backing_off(t).unwrap_or_default();
            return self.guard(input, c);
        }
        let est = input.estimate;
        // Drop path points already reached.
        while self.path.len() > 1 {
            let q = self.path[0];
            if norm(q[0] - est.x, q[1] - est.y) < p.lookahead_m {
                self.path.remove(0);
            } else {
                break;
            }
        }
        let reached = self
            .path
            .last()
            .is_some_and(|q| self.path.len() == 1 && norm(q[0] - est.x, q[1] - est.y) < 0.15);
        if let Some(target) = self.path.last()
            && t - self.target_since > p.give_up_s
        {
            self.blacklist.push(*target);
            self.path.clear();
        }
        let spinning = self.path.is_empty() && t < self.spin_until;
        if !spinning && (reached || self.path.is_empty() || t >= self.next_plan) {
            self.next_plan = t + p.replan_period_s;
            let old_target = self.path.last().copied();
            match self.plan(input) {
                Some(path) => {
                    let new_target = path.last().copied();
                    let same = match (old_target, new_target) {
                        (Some(a), Some(b)) => norm(a[0] - b[0], a[1] - b[1]) < 0.3,
                        _ => false,
                    };
                    if !same {
                        self.target_since = t;
                    }
                    self.path = path;
                    self.failures = 0;
                }
                None => {
                    self.path.clear();
                    self.failures += 1;
                    if self.failures >= 3 {
                        if self.blacklist.is_empty() {
                            self.done = true;
                            return DriveCommand::default();
                        }
                        // The map has grown since: blacklisted targets may be reachable.
                        self.blacklist.clear();
                        self.failures = 0;
                        self.next_plan = t;
                    }
                    // Look around: a turn in place may reveal new frontiers.
                    self.spin_until = t + 2.0;
                }
            }
        }
        if t < self.spin_until && self.path.is_empty() {
            return DriveCommand { v: 0.0, omega: 0.6 };
        }
        match self.path.first() {
            Some(&q) => steer(&est, q, p.max_speed_mps, p.max_turn_rps, 0.5),
            None => DriveCommand::default(),
        }
    }

    /// Radius of the circle the footprint sweeps when turning in place, metres.
    fn swept_radius(&self) -> f64 {
        norm(self.half_length, self.half_width)
    }

    /// Limits a command by what the robot's own map shows around its estimated pose: the
    /// forward (or, reversing, the backward) speed falls linearly from 0.4 m to 0.08 m of
    /// free corridor ahead of the footprint and is 0 below it, so the robot slows near
    /// obstacles and stops short of them instead of touching them (contacts make the body
    /// slide sideways, which no wheel encoder sees). The turn rate is kept.
    fn guard(&self, input: &ControlInput, cmd: DriveCommand) -> DriveCommand {
        if cmd.v == 0.0 {
            return cmd;
        }
        let g = input.map;
        let res = g.resolution();
        let est = input.estimate;
        let (hl, hw) = (self.half_length, self.half_width);
        const SLOW_M: f64 = 0.4;
        const STOP_M: f64 = 0.08;
        let reach = self.swept_radius() + SLOW_M + res;
        let (s, c) = (libm::sin(est.theta), libm::cos(est.theta));
        let lo = g.cell_at([est.x - reach, est.y - reach]);
        let hi = g.cell_at([est.x + reach, est.y + reach]);
        let (i0, j0) = lo.unwrap_or((0, 0));
        let (i1, j1) = hi.unwrap_or((g.width() - 1, g.height() - 1));
        let forward = cmd.v > 0.0;
        let mut gap = f64::INFINITY;
        for j in j0..=j1 {
            for i in i0..=i1 {
                if g.get(i, j) >= 0 {
                    continue;
                }
                let q = g.cell_center(i, j);
                let (dx, dy) = (q[0] - est.x, q[1] - est.y);
                let lx = c * dx + s * dy;
                let ly = -s * dx + c * dy;
                if ly.abs() - res / 2.0 > hw + 0.02 {
                    continue;
                }
                let ahead = if forward { lx } else { -lx };
                if ahead > 0.0 {
                    gap = gap.min(ahead - hl - res / 2.0);
                }
            }
        }
        let limit = cmd.v.abs() * ((gap - STOP_M) / (SLOW_M - STOP_M)).clamp(0.0, 1.0);
        DriveCommand {
            v: cmd.v.signum() * cmd.v.abs().min(limit),
            omega: cmd.omega,
        }
    }

    /// The path to the next frontier, map metres: the nearest frontier reachable through
    /// cells that leave room to turn in place (swept radius + clearance + 5 cm from every
    /// occupied cell), else the nearest reachable at all (half width + clearance).
    fn plan(&mut self, input: &ControlInput) -> Option<Vec<[f64; 2]>> {
        let roomy = self.swept_radius() + self.params.clearance_m + 0.05;
        let tight = self.half_width + self.params.clearance_m;
        // Clearance capped 20 above the larger radius: both searches compare below the cap.
        let res = input.map.resolution();
        let cap = radius_tenths(roomy, res)
            .max(radius_tenths(tight, res))
            .saturating_add(20);
        self.clearance.update(input.map, input.changes, cap);
        self.plan_with(input, roomy)
            .or_else(|| self.plan_with(input, tight))
    }

    /// Breadth-first search for the nearest admissible frontier through cells at least
    /// `keep_m` from every occupied cell; the path in map metres.
    fn plan_with(&mut self, input: &ControlInput, keep_m: f64) -> Option<Vec<[f64; 2]>> {
        let g = input.map;
        let res = g.resolution();
        let (w, h) = (g.width(), g.height());
        let (si, sj) = g.cell_at([input.estimate.x, input.estimate.y])?;
        let (bi0, bj0, bi1, bj1) = g.known_bounds_in(input.changes.written()?)?;
        // Window: known bounds plus a cell, and the start.
        let i0 = bi0.min(si).saturating_sub(1);
        let j0 = bj0.min(sj).saturating_sub(1);
        let i1 = (bi1.max(si) + 1).min(w - 1);
        let j1 = (bj1.max(sj) + 1).min(h - 1);
        let ww = i1 - i0 + 1;
        let wh = j1 - j0 + 1;
        let cells = g.cells();
        let at = |i: usize, j: usize| cells[(j + j0) * w + (i + i0)];
        // Chamfer distance (in 1/10 cell) to the nearest occupied cell, capped.
        let radius = radius_tenths(keep_m, res);
        let clear = &self.clearance.values;
        let clear_at = |i: usize, j: usize| clear[(j + j0) * w + (i + i0)];
        let free_start_r = ((0.5 / res).ceil() as i64).pow(2);
        let min_d = (self.params.min_frontier_distance_m / res).ceil() as u32;
        let (lsi, lsj) = ((si - i0) as i64, (sj - j0) as i64);
        // The window with a blocked border: padded cell (i + 1, j + 1) is window cell (i, j).
        // A cell is judged when the search first meets it (most plans meet a small part).
        let pw = ww + 2;
        let ph = wh + 2;
        let padded = pw * ph;
        self.reach.clear();
        self.reach.resize(padded, Reach::Unseen);
        self.reach[..pw].fill(Reach::Blocked);
        self.reach[padded - pw..].fill(Reach::Blocked);
        for j in 1..ph - 1 {
            self.reach[j * pw] = Reach::Blocked;
            self.reach[j * pw + pw - 1] = Reach::Blocked;
        }
        if self.visits.len() < padded {
            self.visits.resize(padded, Visit::default());
        }
        let admissible = |i: i64, j: i64| {
            let (a, b) = (i as usize, j as usize);
            let (v, c) = (at(a, b), clear_at(a, b));
            if (i - lsi).pow(2) + (j - lsj).pow(2) <= free_start_r {
                v >= 0 && c > 0
            } else {
                v > 0 && c >= radius
            }
        };
        let start = (sj - j0 + 1) * pw + (si - i0 + 1);
        self.reach[start] = Reach::Reached;
        self.visits[start] = Visit {
            dist: 0,
            parent: u32::MAX,
        };
        self.queue.clear();
        self.queue.push_back(start as u32);
        // The eight neighbours' offsets in the padded window, in the search's order.
        let pwi = pw as isize;
        let neighbours = [
            (1, 0, 1),
            (-1, 0, -1),
            (0, 1, pwi),
            (0, -1, -pwi),
            (1, 1, pwi + 1),
            (1, -1, -pwi + 1),
            (-1, 1, pwi - 1),
            (-1, -1, -pwi - 1),
        ];
        let mut found = None;
        while let Some(k) = self.queue.pop_front() {
            let k = k as usize;
            let (i, j) = ((k % pw - 1) as i64, (k / pw - 1) as i64);
            let d = self.visits[k].dist;
            // Frontier test.
            if d >= min_d && at(i as usize, j as usize) > 0 {
                let unknown_nb = [(1, 0), (-1, 0), (0, 1), (0, -1)].iter().any(|&(di, dj)| {
                    let (a, b) = (i + di, j + dj);
                    a >= 0
                        && b >= 0
                        && a < ww as i64
                        && b < wh as i64
                        && at(a as usize, b as usize) == 0
                });
                if unknown_nb {
                    let pm = g.cell_center(i as usize + i0, j as usize + j0);
                    let in_world = crate::sim::apply(&input.map_in_world, pm);
                    let in_region = self.region.is_none_or(|r| r.contains(in_world));
                    let listed = self
                        .blacklist
                        .iter()
                        .any(|b| norm(b[0] - pm[0], b[1] - pm[1]) < 0.5);
                    if in_region && !listed {
                        found = Some(k);
                        break;
                    }
                }
            }
            for (di, dj, off) in neighbours {
                // In bounds: k is inside the border, so its neighbours are in the padding.
                let m = k.wrapping_add_signed(off);
                if self.reach[m] != Reach::Unseen {
                    continue;
                }
                if !admissible(i + di, j + dj) {
                    self.reach[m] = Reach::Blocked;
                } else {
                    self.reach[m] = Reach::Reached;
                    self.visits[m] = Visit {
                        dist: d + 1,
                        parent: k as u32,
                    };
                    self.queue.push_back(m as u32);
                }
            }
        }
        let goal = found?;
        let mut cells_path = vec![goal];
        let mut k = goal;
        while self.visits[k].parent != u32::MAX {
            k = self.visits[k].parent as usize;
            cells_path.push(k);
        }
        cells_path.reverse();
        let centre = |k: usize| g.cell_center(k % pw - 1 + i0, k / pw - 1 + j0);
        let step = ((0.2 / res).round() as usize).max(1);
        let mut path: Vec<[f64; 2]> = cells_path
            .iter()
            .skip(1)
            .step_by(step)
            .map(|&k| centre(k))
            .collect();
        let last = centre(goal);
        if path.last() != Some(&last) {
            path.push(last);
        }
        Some(path)
    }
}

/// A distance of `keep_m` metres in the clearance's unit (1/10 cell of `res` metres), rounded
/// up.
fn radius_tenths(keep_m: f64, res: f64) -> u16 {
    (keep_m / res * 10.0).ceil() as u16
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose2;
    use crate::grid::BeliefGrid;
    use crate::sim::mapping::MapChanges;
    use crate::sim::robot::{Controller, ControllerSpec};
    use crate::sim::sensors::{Stream, sensor_rng};

    /// The clearance of one chamfer pass over the inclusive box `(i0, j0, i1, j1)` of `g`,
    /// capped at `cap`, row-major over the box.
    fn chamfer_over(g: &BeliefGrid, b: (usize, usize, usize, usize), cap: u16) -> Vec<u16> {
        let (bw, bh) = (b.2 - b.0 + 1, b.3 - b.1 + 1);
        let mut d: Vec<u16> = (b.1..=b.3)
            .flat_map(|j| (b.0..=b.2).map(move |i| if g.get(i, j) < 0 { 0 } else { cap }))
            .collect();
        chamfer(&mut d, bw, bh);
        d
    }

    #[test]
    fn clearance_kept_up_to_date_equals_one_chamfer_pass_over_the_map() {
        use crate::sim::mapping::{Mapper, MappingParams};
        use rand::{RngExt, SeedableRng};
        let p = MappingParams::default();
        let (w, h) = (300, 240);
        let mut m = Mapper::new(&p, w, h);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let dirs: Vec<[f64; 2]> = (0..90)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 90.0;
                [a.cos(), a.sin()]
            })
            .collect();
        let mut c = Clearance::default();
        for round in 0..40 {
            let pose = Pose2::new(
                rng.random_range(-3.0..3.0),
                rng.random_range(-2.0..2.0),
                0.0,
            );
            let ranges: Vec<Option<f64>> = dirs
                .iter()
                .map(|_| rng.random_bool(0.9).then(|| rng.random_range(0.2..2.5)))
                .collect();
            m.integrate(&pose, &dirs, &ranges, 3.0);
            if round % 3 != 0 {
                continue;
            }
            // A change of cap starts afresh.
            let cap = if round < 30 { 85 } else { 60 };
            c.update(m.grid(), m.changes(), cap);
            let g = m.grid();
            assert_eq!(
                c.values,
                chamfer_over(g, (0, 0, w - 1, h - 1), cap),
                "{round}"
            );
            // The same values on any box holding the known cells.
            let (i0, j0, i1, j1) = g.known_bounds().unwrap();
            let b = (
                i0.saturating_sub(1),
                j0.saturating_sub(1),
                (i1 + 1).min(w - 1),
                (j1 + 1).min(h - 1),
            );
            let window = chamfer_over(g, b, cap);
            for j in b.1..=b.3 {
                for i in b.0..=b.2 {
                    let k = (j - b.1) * (b.2 - b.0 + 1) + (i - b.0);
                    assert_eq!(window[k], c.values[j * w + i], "{round}: ({i}, {j})");
                }
            }
        }
        let g = m.grid();
        assert!(g.counts().occupied > 100);
        let b = g.known_bounds().unwrap();
        assert!(b.0 > 0 && b.1 > 0 && b.2 < w - 1 && b.3 < h - 1, "{b:?}");
    }

    #[test]
    fn explorer_heads_for_the_nearest_frontier_in_its_region() {
        // A corridor map: free from x = -1 .. 1, unknown beyond, walls at y = ±0.5.
        let mut g = BeliefGrid::new(80, 40, 0.05, [-2.0, -1.0]).unwrap();
        for j in 0..40 {
            for i in 0..80 {
                let c = g.cell_center(i, j);
                if c[1].abs() > 0.5 && c[1].abs() < 0.6 && c[0].abs() < 1.0 {
                    g.set(i, j, -200);
                } else if c[1].abs() < 0.5 && c[0].abs() < 1.0 {
                    g.set(i, j, 200);
                }
            }
        }
        let spec = ControllerSpec::Explore(ExploreParams::default());
        let region = Region {
            min: [-10.0, -10.0],
            max: [0.0, 10.0],
        };
        let mut c = Controller::new(
            &spec,
            RobotKind::Mama,
            Some(region),
            sensor_rng(0, 0, Stream::Controller),
        );
        let input = ControlInput {
            t: 0.0,
            estimate: Pose2::new(0.3, 0.0, 0.0),
            truth: Pose2::new(0.3, 0.0, 0.0),
            map: &g,
            changes: &MapChanges::everything(&g),
            map_in_world: Pose2::IDENTITY,
            in_contact: false,
        };
        let cmd = c.command(&input);
        let Controller::Explore(e) = &c else { panic!() };
        let target = *e.path.last().unwrap();
        assert!(target[0] < -0.9, "left frontier in the region: {target:?}");
        assert!(
            cmd.omega.abs() > 0.5 && cmd.v == 0.0,
            "turns around first: {cmd:?}"
        );
        // Without the region the nearer right frontier wins.
        let mut c = Controller::new(
            &spec,
            RobotKind::Mama,
            None,
            sensor_rng(0, 0, Stream::Controller),
        );
        c.command(&input);
        let Controller::Explore(e) = &c else { panic!() };
        assert!(e.path.last().unwrap()[0] > 0.9);
    }
}
