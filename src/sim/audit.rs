//! Measurements of a run against its ground truth: how well a map fits where its frame truth
//! says it belongs, how much two maps overlap, how much of its region a robot mapped, and how
//! far its odometry drifted. Used by the tests and the `scenario_audit` example to decide
//! whether a scenario's `[expect]` bounds are achievable at all.
//!
//! **Best alignment.** [`best_alignment`] searches a lattice of poses around a guess (a grid
//! of translations in whole cells of the reference, a grid of angles) for the minimum of the
//! truncated ψ ([`FastPsi::truncated`], distances capped at [`AUDIT_CAP_CELLS`]): with the
//! cap, ψ's optimum stays at the maps' real alignment even for partial maps, so the offset of
//! the optimum from a frame truth is the map's own inconsistency with that truth — the
//! error no merge can remove.

use super::{RobotOutput, SimOutput, SimSetup, compose, inverse};
use crate::geometry::{Pose2, wrap_angle};
use crate::grid::{BeliefGrid, CellClass};
use crate::metric::{DistanceKind, FastPsi, MetricError, Objective};
use crate::sim::robot::Region;

/// Distance cap (cells) of the truncated ψ used by the audits.
pub const AUDIT_CAP_CELLS: f32 = 6.0;

/// A window of poses around a centre (a lattice of them): translations `−radius..=radius` cells of the
/// reference map in x and y, angles `−half_angle..=half_angle` in steps of `angle_step`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseWindow {
    /// Half-width of the translation lattice, in cells.
    pub radius_cells: i32,
    /// Half-width of the angle lattice, radians.
    pub half_angle: f64,
    /// Angle step, radians (> 0).
    pub angle_step: f64,
}

impl Default for PoseWindow {
    /// ±12 cells, ±5° in steps of 0.25°.
    fn default() -> Self {
        PoseWindow {
            radius_cells: 12,
            half_angle: 5f64.to_radians(),
            angle_step: 0.25f64.to_radians(),
        }
    }
}

/// The result of a lattice search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alignment {
    /// The best pose of the map in the reference's frame.
    pub best: Pose2,
    /// ψ at the best pose.
    pub psi: f64,
    /// Offset of the best pose from the centre, in cells of the reference: (dx, dy).
    pub offset_cells: [i32; 2],
    /// Rotation of the best pose relative to the centre, radians.
    pub offset_angle: f64,
}

impl Alignment {
    /// Translation distance from the centre, metres.
    pub fn translation_error_m(&self, resolution: f64) -> f64 {
        let [dx, dy] = self.offset_cells;
        ((dx * dx + dy * dy) as f64).sqrt() * resolution
    }

    /// Largest per-axis translation offset, cells.
    pub fn max_offset_cells(&self) -> i32 {
        self.offset_cells[0].abs().max(self.offset_cells[1].abs())
    }
}

/// `setup` with every sensor noise off (compass offsets kept): its maps must then sit
/// where their frame truth says.
pub fn with_perfect_sensors(mut setup: SimSetup) -> SimSetup {
    for r in &mut setup.robots {
        let o = &mut r.sensors.odometry;
        o.trans_noise = 0.0;
        o.rot_noise_per_rot = 0.0;
        o.rot_noise_per_dist = 0.0;
        o.wheel_radius_bias = 0.0;
        o.contact_slip_factor = 1.0;
        r.sensors.compass.noise_deg = 0.0;
        let l = &mut r.sensors.laser;
        l.range_noise_m = 0.0;
        l.spurious_prob = 0.0;
        l.dropout_prob = 0.0;
    }
    setup
}

/// The truncated-ψ minimum of `map` placed in `reference` over `lattice` around `centre`
/// (the pose of `map`'s frame in `reference`'s frame). The translation lattice is in the
/// reference's axes; ties go to the pose nearest the centre. Coarse to fine: every second
/// cell and every fourth angle first, then every lattice pose within 2 cells and 4 angle
/// steps of the coarse optimum (truncated ψ varies smoothly over a few cells, and this is
/// ~10× cheaper than the full lattice). Fails if the resolutions differ or a map has no
/// known cell.
pub fn best_alignment(
    reference: &BeliefGrid,
    map: &BeliefGrid,
    centre: &Pose2,
    lattice: &PoseWindow,
) -> Result<Alignment, MetricError> {
    let psi = FastPsi::truncated(reference, map, DistanceKind::Euclidean, AUDIT_CAP_CELLS)?;
    let res = reference.resolution();
    let steps = if lattice.angle_step > 0.0 {
        (lattice.half_angle / lattice.angle_step).round() as i32
    } else {
        0
    };
    let r = lattice.radius_cells.max(0);
    let mut best: Option<(f64, i64, Alignment)> = None;
    let visit = |best: &mut Option<(f64, i64, Alignment)>, dx: i32, dy: i32, a: i32| {
        let da = a as f64 * lattice.angle_step;
        let pose = Pose2::new(
            centre.x + dx as f64 * res,
            centre.y + dy as f64 * res,
            wrap_angle(centre.theta + da),
        );
        let v = psi.evaluate(&pose).psi;
        // Prefer lower ψ, then the pose nearer the centre (deterministic ties).
        let rank = (dx * dx + dy * dy + a * a) as i64;
        let better = match best {
            None => true,
            Some((bv, br, _)) => v < *bv || (v == *bv && rank < *br),
        };
        if better {
            *best = Some((
                v,
                rank,
                Alignment {
                    best: pose,
                    psi: v,
                    offset_cells: [dx, dy],
                    offset_angle: da,
                },
            ));
        }
    };
    let coarse = |n: i32, step: i32| (-n..=n).filter(move |k| k % step == 0 || k.abs() == n);
    for a in coarse(steps, 4) {
        for dy in coarse(r, 2) {
            for dx in coarse(r, 2) {
                visit(&mut best, dx, dy, a);
            }
        }
    }
    let [cx, cy] = best.as_ref().map_or([0, 0], |b| b.2.offset_cells);
    let ca = best.as_ref().map_or(0, |b| {
        (b.2.offset_angle / lattice.angle_step.max(1e-12)).round() as i32
    });
    for a in (ca - 4).max(-steps)..=(ca + 4).min(steps) {
        for dy in (cy - 2).max(-r)..=(cy + 2).min(r) {
            for dx in (cx - 2).max(-r)..=(cx + 2).min(r) {
                visit(&mut best, dx, dy, a);
            }
        }
    }
    // The loops run at least once (r ≥ 0, steps ≥ 0).
    Ok(best.map(|b| b.2).unwrap_or(Alignment {
        best: *centre,
        psi: f64::INFINITY,
        offset_cells: [0, 0],
        offset_angle: 0.0,
    }))
}

/// The best alignment of robot `k`'s map against the world truth grid around its
/// `frame_in_world`.
pub fn alignment_to_truth(
    out: &SimOutput,
    k: usize,
    lattice: &PoseWindow,
) -> Result<Alignment, MetricError> {
    let r = &out.robots[k];
    best_alignment(&out.truth, &r.map, &r.frame_in_world, lattice)
}

/// The best alignment of map `k` against map 0 around `relative_truth(k)`.
pub fn alignment_to_map0(
    out: &SimOutput,
    k: usize,
    lattice: &PoseWindow,
) -> Result<Alignment, MetricError> {
    best_alignment(
        &out.robots[0].map,
        &out.robots[k].map,
        &out.relative_truth(k),
        lattice,
    )
}

/// The fraction of `map`'s known cells whose centres land, placed by `pose` (the pose of
/// `map`'s frame in `reference`'s frame), on cells `reference` knows. 0 for an empty map.
pub fn overlap_fraction(reference: &BeliefGrid, map: &BeliefGrid, pose: &Pose2) -> f64 {
    let (mut known, mut shared) = (0usize, 0usize);
    for j in 0..map.height() {
        for i in 0..map.width() {
            if map.class(i, j) == CellClass::Unknown {
                continue;
            }
            known += 1;
            let p = super::apply(pose, map.cell_center(i, j));
            if let Some((a, b)) = reference.cell_at(p)
                && reference.class(a, b) != CellClass::Unknown
            {
                shared += 1;
            }
        }
    }
    if known == 0 {
        0.0
    } else {
        shared as f64 / known as f64
    }
}

/// The fraction of the truth's free cells inside `region` (all of the truth if `None`) that
/// robot `r`'s map knows as free, its map placed in the world by its `frame_in_world`.
pub fn region_coverage(truth: &BeliefGrid, r: &RobotOutput, region: Option<&Region>) -> f64 {
    let to_map = inverse(&r.frame_in_world);
    let (mut free, mut seen) = (0usize, 0usize);
    for j in 0..truth.height() {
        for i in 0..truth.width() {
            if truth.class(i, j) != CellClass::Free {
                continue;
            }
            let c = truth.cell_center(i, j);
            if region.is_some_and(|reg| !reg.contains(c)) {
                continue;
            }
            free += 1;
            let p = super::apply(&to_map, c);
            if let Some((a, b)) = r.map.cell_at(p)
                && r.map.class(a, b) == CellClass::Free
            {
                seen += 1;
            }
        }
    }
    if free == 0 {
        0.0
    } else {
        seen as f64 / free as f64
    }
}

/// Robot `r`'s final odometry error in the world: its final estimated pose carried into
/// the world by `frame_in_world` against its final true pose, as (metres, radians); `None`
/// if it recorded no pose.
pub fn final_odometry_error(r: &RobotOutput) -> Option<(f64, f64)> {
    let truth = r.true_trajectory.last()?.pose;
    let est = r.estimated_trajectory.last()?.pose;
    let est_w = compose(&r.frame_in_world, &est);
    Some((
        super::norm(est_w.x - truth.x, est_w.y - truth.y),
        wrap_angle(est_w.theta - truth.theta).abs(),
    ))
}

/// The largest odometry error (metres, radians) over robot `r`'s trajectory.
pub fn max_odometry_error(r: &RobotOutput) -> (f64, f64) {
    let mut worst = (0.0f64, 0.0f64);
    for (t, e) in r.true_trajectory.iter().zip(&r.estimated_trajectory) {
        let est_w = compose(&r.frame_in_world, &e.pose);
        worst.0 = worst
            .0
            .max(super::norm(est_w.x - t.pose.x, est_w.y - t.pose.y));
        worst.1 = worst.1.max(wrap_angle(est_w.theta - t.pose.theta).abs());
    }
    worst
}
