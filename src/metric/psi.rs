//! The dissimilarity ψ of the paper's section 3 and the acceptance index ω, in two
//! evaluators: [`psi_reference`] (the definition taken literally) and [`FastPsi`].
//!
//! ψ(m1, m2) = Σ_{c ∈ {free, occupied}} d(m1, m2, c) + d(m2, m1, c), where d(a, b, c) is the
//! mean, over the cells of class c in a, of the distance (in cells) to the nearest cell of
//! class c in b. Values are in cells of map 1, comparable with the paper's Table 1.
//!
//! **Empty classes.** d(a, b, c) = 0 when a has no cell of class c (there is nothing to
//! measure), and d(a, b, c) = `w + h` of map 1's grid (the largest Manhattan distance inside
//! it) when a has cells of class c but b has none. ψ is therefore always finite.
//!
//! **Truncation (beyond the paper).** ψ of two *partial* maps is dominated by the cells one
//! map has and the other does not: their distances to the other map's nearest cell are large
//! and shrink when the maps are pushed onto each other, so plain ψ favours more overlap than
//! the truth has. Truncated ψ caps every per-cell distance at `cap` cells: a cell further
//! than that from any match costs `cap`, whatever the pose, so unexplained cells stop pulling.
//! `cap = ∞` is the paper's ψ; the empty-class value is then `min(w + h, cap)`.
//!
//! **Overlap-aware truncation (beyond the paper; what merges minimise).** Truncated ψ still
//! cannot tell "this wall of m2 lies where m1 saw nothing" (no evidence either way) from
//! "this wall of m2 lies in m1's open free space" (a contradiction): both cost `cap`. And
//! eq. 2 drops the m2 cells that land off m1's grid, so a pose where a small corner of m2
//! overlaps m1 well gets a small mean: on partial maps of rectilinear arenas the optimum of
//! truncated ψ is often a 90° turn or a sliver of overlap. [`FastPsi::overlap_aware`] fixes
//! both: every known cell of either map counts (fixed denominators, so leaving the overlap
//! is not free), and a cell that lands on an *unknown* cell of the other map, or off its
//! grid, costs at most `unknown_cap` (< `cap`), while a cell that lands on *known* cells
//! of the other class costs up to `cap`. At the truth, shared cells cost about their noise
//! and the rest at most `unknown_cap`; a wrong pose pays `cap` for every contradiction,
//! and a pose with less overlap pays `unknown_cap` for cells that would have matched.
//!
//! **The two evaluators.** The reference moves m2 into m1's domain as in eq. 2 (nearest-cell
//! resampling, what falls outside m1's grid is dropped), computes four distance maps and
//! sums: O(N·M) per evaluation. The fast evaluator computes the distance maps of both maps
//! once; an evaluation transforms only known cells, m2's into m1's grid by the pose and m1's
//! into m2's grid by its inverse, and looks them up:
//! - an m2 cell that lands off m1's grid is dropped, exactly as in eq. 2;
//! - an m1 cell that lands off m2's grid is counted with its distance to m2's edge plus the
//!   distance map at the nearest edge cell ([`DistanceMap::get_extended`]: exact for
//!   Manhattan distances). Unlike the reference, the fast evaluator lets m1's cells see m2
//!   cells that lie outside m1's domain, so the two agree (up to resampling) exactly when
//!   the moved m2 lies inside m1's grid; the tests bound the difference on real and built
//!   maps.

use super::MetricError;
use super::distance::{DistanceKind, DistanceMap};
use super::walk::{FIX, Sum4, Target, sum_inside, sum_inside_known};
use crate::geometry::Pose2;
use crate::grid::{BeliefGrid, CellClass};
use serde::{Deserialize, Serialize};

/// What one evaluation of a pose yields: ψ, and the acceptance index ω with the number of
/// cells it was computed from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// The dissimilarity ψ, in cells of map 1.
    pub psi: f64,
    /// ω = agr / (agr + dis) over the cells known in both maps (0 when there are none).
    pub omega: f64,
    /// The number of cells known in both maps, agr + dis.
    pub overlap: usize,
}

/// Anything that scores a pose of map 2 in map 1's frame; the search strategies minimise it.
pub trait Objective: Sync {
    /// ψ, ω and overlap at `pose` (the pose of map 2's frame in map 1's frame).
    fn evaluate(&self, pose: &Pose2) -> Evaluation;

    /// The objective as a [`FastPsi`], if it is one: branch-and-bound then bounds exactly
    /// this function (same distance, same truncation).
    fn as_fast_psi(&self) -> Option<&FastPsi> {
        None
    }
}

const CLASSES: [CellClass; 2] = [CellClass::Free, CellClass::Occupied];

/// The finite value d(a, b, c) takes when b has no cell of class c.
fn empty_class_penalty(m1: &BeliefGrid) -> f64 {
    (m1.width() + m1.height()) as f64
}

/// The paper's ψ taken literally (section 3 with eq. 2), and ω, at `pose` of m2 in m1.
/// O(N·M) per call: the oracle for tests, and the ψ reported in Table 1 style.
pub fn psi_reference(
    m1: &BeliefGrid,
    m2: &BeliefGrid,
    pose: &Pose2,
    kind: DistanceKind,
) -> Result<Evaluation, MetricError> {
    psi_reference_truncated(m1, m2, pose, kind, f32::INFINITY)
}

/// [`psi_reference`] with every per-cell distance capped at `cap` cells (truncated ψ).
pub fn psi_reference_truncated(
    m1: &BeliefGrid,
    m2: &BeliefGrid,
    pose: &Pose2,
    kind: DistanceKind,
    cap: f32,
) -> Result<Evaluation, MetricError> {
    super::check_pair(m1, m2)?;
    let moved = move_into_domain(m1, m2, pose);
    let (w, h) = (m1.width(), m1.height());
    let penalty = empty_class_penalty(m1).min(cap as f64);
    let mut psi = 0.0;
    for class in CLASSES {
        let in1: Vec<bool> = m1
            .cells()
            .iter()
            .map(|&v| CellClass::of(v) == class)
            .collect();
        let in2: Vec<bool> = moved.iter().map(|&v| CellClass::of(v) == class).collect();
        let d1 = distance_map(w, h, &in1, kind).truncated(cap);
        let d2 = distance_map(w, h, &in2, kind).truncated(cap);
        psi += mean_distance(&in1, &d2, penalty) + mean_distance(&in2, &d1, penalty);
    }
    let (mut agree, mut overlap) = (0usize, 0usize);
    for (&a, &b) in m1.cells().iter().zip(&moved) {
        if a != 0 && b != 0 {
            overlap += 1;
            agree += usize::from((a > 0) == (b > 0));
        }
    }
    Ok(Evaluation {
        psi,
        omega: ratio(agree, overlap),
        overlap,
    })
}

/// `T_pose(m2)` on m1's domain (eq. 2): every cell of m1's grid takes the belief of the m2
/// cell its centre falls in under the inverse pose, or 0 where that is off m2.
pub fn move_into_domain(m1: &BeliefGrid, m2: &BeliefGrid, pose: &Pose2) -> Vec<i16> {
    let inv = pose.inverse();
    let mut out = Vec::with_capacity(m1.width() * m1.height());
    for j in 0..m1.height() {
        for i in 0..m1.width() {
            let q = inv.apply(m1.cell_center(i, j));
            out.push(m2.cell_at(q).map_or(0, |(a, b)| m2.get(a, b)));
        }
    }
    out
}

fn distance_map(w: usize, h: usize, targets: &[bool], kind: DistanceKind) -> DistanceMap {
    match kind {
        DistanceKind::Manhattan => DistanceMap::manhattan(w, h, targets),
        DistanceKind::Euclidean => DistanceMap::euclidean(w, h, targets),
    }
}

fn mean_distance(from: &[bool], to: &DistanceMap, penalty: f64) -> f64 {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for (&f, &d) in from.iter().zip(to.values()) {
        if f {
            sum += d as f64;
            n += 1;
        }
    }
    match n {
        0 => 0.0,
        _ if sum.is_infinite() => penalty,
        _ => sum / n as f64,
    }
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 { 0.0 } else { a as f64 / b as f64 }
}

/// A maximal horizontal run of cells of one class: cells (i0..i0+len, j).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Run {
    /// First column.
    pub i0: u32,
    /// Row.
    pub j: u32,
    /// Number of cells.
    pub len: u32,
}

/// The cells of one class of a prepared map, as runs, with the distance map to that class.
#[derive(Debug, Clone)]
pub struct ClassCells {
    /// The class.
    pub class: CellClass,
    /// Row runs of the class's cells, bottom row first.
    pub runs: Vec<Run>,
    /// Number of cells of the class.
    pub count: usize,
    /// Distance (cells) from every cell of the grid to the nearest cell of the class.
    pub distance: DistanceMap,
}

/// A map prepared once for fast evaluations: its classes as runs and their distance maps.
#[derive(Debug, Clone)]
pub struct PreparedMap {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Metres per cell.
    pub resolution: f64,
    /// Lower-left corner, metres.
    pub origin: [f64; 2],
    /// Free cells, then occupied cells.
    pub classes: [ClassCells; 2],
    /// The sign of every cell (1 free, -1 occupied, 0 unknown), row-major from the bottom.
    pub signs: Vec<i8>,
    /// Row runs of known cells, both classes together: what an evaluation that weights both
    /// classes walks when they are much fewer than the classes' runs
    /// ([`PreparedMap::walks_known_runs`]).
    pub known_runs: Vec<Run>,
    /// Per cell, row-major: 1 if occupied, else 0 (the class index of a known cell).
    occupied: Vec<u8>,
    /// Per cell, row-major: 1.0 if occupied, else 0.0 (selects a known run's occupied terms).
    occupied_mask: Vec<f64>,
    /// `occupied_before[k]`: the number of occupied cells among cells `0..k`, row-major, so
    /// that a known run's occupied cells are counted without walking them.
    occupied_before: Vec<u32>,
}

impl PreparedMap {
    /// Prepares `grid` with distance maps of `kind`.
    pub fn new(grid: &BeliefGrid, kind: DistanceKind) -> PreparedMap {
        Self::truncated(grid, kind, f32::INFINITY)
    }

    /// Prepares `grid` with distance maps of `kind` capped at `cap` cells.
    pub fn truncated(grid: &BeliefGrid, kind: DistanceKind, cap: f32) -> PreparedMap {
        Self::overlap_aware(grid, kind, cap, None)
    }

    /// Prepares `grid` with distance maps of `kind` capped at `cap` cells, and, with
    /// `unknown_cap`, at `unknown_cap` on unknown cells and off the grid (see the module docs).
    pub fn overlap_aware(
        grid: &BeliefGrid,
        kind: DistanceKind,
        cap: f32,
        unknown_cap: Option<f32>,
    ) -> PreparedMap {
        let unknown: Vec<bool> = grid.cells().iter().map(|&v| v == 0).collect();
        let prep = |class| {
            let mut runs = Vec::new();
            let mut count = 0;
            for j in 0..grid.height() {
                let mut i = 0;
                while i < grid.width() {
                    if grid.class(i, j) == class {
                        let i0 = i;
                        while i < grid.width() && grid.class(i, j) == class {
                            i += 1;
                        }
                        runs.push(Run {
                            i0: i0 as u32,
                            j: j as u32,
                            len: (i - i0) as u32,
                        });
                        count += i - i0;
                    } else {
                        i += 1;
                    }
                }
            }
            let mut distance = DistanceMap::of_grid(grid, class, kind).truncated(cap);
            if let Some(u) = unknown_cap {
                distance = distance.capped_where_unknown(&unknown, u);
            }
            ClassCells {
                class,
                runs,
                count,
                distance,
            }
        };
        let classes = [prep(CellClass::Free), prep(CellClass::Occupied)];
        let occupied: Vec<u8> = grid.cells().iter().map(|&v| u8::from(v < 0)).collect();
        let mut occupied_before = Vec::with_capacity(occupied.len() + 1);
        occupied_before.push(0u32);
        for &o in &occupied {
            occupied_before.push(occupied_before[occupied_before.len() - 1] + u32::from(o));
        }
        PreparedMap {
            width: grid.width(),
            height: grid.height(),
            resolution: grid.resolution(),
            origin: grid.origin(),
            known_runs: known_runs(grid),
            occupied_mask: occupied.iter().map(|&o| f64::from(o)).collect(),
            occupied,
            occupied_before,
            classes,
            signs: grid.cells().iter().map(|&v| v.signum() as i8).collect(),
        }
    }
}

impl PreparedMap {
    /// Whether an evaluation that needs both classes walks [`PreparedMap::known_runs`]
    /// rather than each class's runs: a known run costs more per cell (its cells' classes
    /// are looked up), a run less than its set-up. Measured (`cargo bench --bench metric`):
    /// on the 200 × 200 pair, a seventh as many runs, 52 µs against 66 µs (scalar loop; AVX2
    /// loop 44 µs against 66 µs); on the real 450 × 300 maps, whose free space is broken by
    /// unknown cells, 0.43 as many, 258 µs against 209 µs (AVX2: 244 against 191 µs). So:
    /// when at most a third as many.
    pub fn walks_known_runs(&self) -> bool {
        3 * self.known_runs.len() <= self.classes[0].runs.len() + self.classes[1].runs.len()
    }
}

/// The maximal row runs of known cells of `grid`.
fn known_runs(grid: &BeliefGrid) -> Vec<Run> {
    let mut runs = Vec::new();
    for (j, row) in grid.cells().chunks(grid.width().max(1)).enumerate() {
        let mut i = 0;
        while i < row.len() {
            if row[i] == 0 {
                i += 1;
                continue;
            }
            let i0 = i;
            while i < row.len() && row[i] != 0 {
                i += 1;
            }
            runs.push(Run {
                i0: i0 as u32,
                j: j as u32,
                len: (i - i0) as u32,
            });
        }
    }
    runs
}

/// The affine map from `from`'s cell coordinates to `to`'s cell coordinates under `pose`
/// (the pose of `from`'s frame in `to`'s frame): `u_to = R·u_from + b`, both in cells with
/// cell (i, j) covering [i, i+1) × [j, j+1).
#[derive(Debug, Clone, Copy)]
pub struct CellTransform {
    /// cos θ.
    pub cos: f64,
    /// sin θ.
    pub sin: f64,
    /// Offset, cells.
    pub b: [f64; 2],
}

impl CellTransform {
    /// The transform taking `from` cells to `to` cells; resolutions must be equal.
    pub fn new(from: &PreparedMap, to: &PreparedMap, pose: &Pose2) -> CellTransform {
        let (sin, cos) = pose.theta.sin_cos();
        let r = to.resolution;
        let o = pose.apply(from.origin);
        CellTransform {
            cos,
            sin,
            b: [(o[0] - to.origin[0]) / r, (o[1] - to.origin[1]) / r],
        }
    }

    /// Where the centre of cell (i, j) of `from` lands, in `to`'s cell coordinates.
    #[inline]
    pub fn apply(&self, i: f64, j: f64) -> [f64; 2] {
        let (x, y) = (i + 0.5, j + 0.5);
        [
            self.cos * x - self.sin * y + self.b[0],
            self.sin * x + self.cos * y + self.b[1],
        ]
    }
}

/// Walks the cells of `runs` transformed by `t`, calling `visit(i, j)` with the integer cell
/// of the target grid each lands in (possibly outside it). Fixed point, so that a run costs
/// two integer additions per cell. The straightforward walk [`FastPsi`] evaluated with until
/// the clipped, padded walk of `super::walk` replaced it; kept as the tests' reference.
#[cfg(test)]
#[inline]
fn walk_runs(runs: &[Run], t: &CellTransform, mut visit: impl FnMut(i64, i64)) {
    let step = [(t.cos * FIX) as i64, (t.sin * FIX) as i64];
    for run in runs {
        let u = t.apply(run.i0 as f64, run.j as f64);
        let mut ux = (u[0] * FIX).floor() as i64;
        let mut uy = (u[1] * FIX).floor() as i64;
        for _ in 0..run.len {
            visit(ux >> 32, uy >> 32);
            ux += step[0];
            uy += step[1];
        }
    }
}

/// What one direction of an evaluation sums: per class, the distances and the number of
/// cells counted, and (m2 → m1) the ω counts (agree, overlap).
#[derive(Default)]
struct DirectionSums {
    sum: [f64; 2],
    n: [usize; 2],
    counts: (usize, usize),
}

/// The fast ψ evaluator: see the module docs for how it differs from the reference.
#[derive(Debug, Clone)]
pub struct FastPsi {
    m1: PreparedMap,
    m2: PreparedMap,
    penalty: f64,
    kind: DistanceKind,
    cap: f32,
    unknown_cap: Option<f32>,
    weights: [f64; 2],
    /// What the walks into map 1 (m2's cells) and into map 2 (m1's cells) add.
    targets: [Target; 2],
}

impl FastPsi {
    /// Prepares the pair (distance maps of both, once). Fails if the resolutions differ or a
    /// map has no known cell.
    pub fn new(m1: &BeliefGrid, m2: &BeliefGrid, kind: DistanceKind) -> Result<Self, MetricError> {
        Self::truncated(m1, m2, kind, f32::INFINITY)
    }

    /// The evaluator of truncated ψ: every per-cell distance capped at `cap` cells (see the
    /// module docs). `cap = ∞` is the paper's ψ.
    pub fn truncated(
        m1: &BeliefGrid,
        m2: &BeliefGrid,
        kind: DistanceKind,
        cap: f32,
    ) -> Result<Self, MetricError> {
        Self::build(m1, m2, kind, cap, None)
    }

    /// The evaluator of overlap-aware truncated ψ (see the module docs): distances capped
    /// at `cap` cells where the other map knows the cell, at `unknown_cap` where it does
    /// not or off its grid, every known cell of both maps counted. An `unknown_cap` above
    /// `cap` is taken as `cap`.
    pub fn overlap_aware(
        m1: &BeliefGrid,
        m2: &BeliefGrid,
        kind: DistanceKind,
        cap: f32,
        unknown_cap: f32,
    ) -> Result<Self, MetricError> {
        Self::build(m1, m2, kind, cap, Some(unknown_cap.min(cap)))
    }

    /// [`FastPsi::truncated`] when `unknown_cap` is `None`, else [`FastPsi::overlap_aware`].
    pub fn build(
        m1_grid: &BeliefGrid,
        m2: &BeliefGrid,
        kind: DistanceKind,
        cap: f32,
        unknown_cap: Option<f32>,
    ) -> Result<Self, MetricError> {
        super::check_pair(m1_grid, m2)?;
        let unknown_cap = unknown_cap.map(|u| u.min(cap));
        let (m1, m2) = (
            PreparedMap::overlap_aware(m1_grid, kind, cap, unknown_cap),
            PreparedMap::overlap_aware(m2, kind, cap, unknown_cap),
        );
        fn maps(m: &PreparedMap) -> [&DistanceMap; 2] {
            [&m.classes[0].distance, &m.classes[1].distance]
        }
        let targets = [
            Target::new(maps(&m1), Some(&m1.signs), unknown_cap.is_some()),
            Target::new(maps(&m2), None, true),
        ];
        Ok(FastPsi {
            targets,

            m1,
            m2,
            penalty: empty_class_penalty(m1_grid).min(cap as f64),
            kind,
            cap,
            unknown_cap,
            weights: [1.0, 1.0],
        })
    }

    /// The evaluator with the free and the occupied terms weighted by `weights` (the paper's
    /// ψ is `[1, 1]`; see the module docs on why merges weight free space less). Fails unless
    /// both weights are finite and ≥ 0.
    pub fn with_class_weights(mut self, weights: [f64; 2]) -> Result<FastPsi, MetricError> {
        if !weights.iter().all(|w| w.is_finite() && *w >= 0.0) {
            return Err(MetricError::BadClassWeights {
                free: weights[0],
                occupied: weights[1],
            });
        }
        self.weights = weights;
        Ok(self)
    }

    /// The same ψ (distance, weights, overlap-awareness) for `m1` and `m2` coarsened by
    /// `halvings` halvings of the cells: the caps, in cells, are halved with them.
    pub fn coarsened(
        &self,
        m1: &BeliefGrid,
        m2: &BeliefGrid,
        halvings: u8,
    ) -> Result<FastPsi, MetricError> {
        let scale = 0.5f32.powi(halvings as i32);
        let f = FastPsi::build(
            m1,
            m2,
            self.kind,
            self.cap * scale,
            self.unknown_cap.map(|u| u * scale),
        )?;
        f.with_class_weights(self.weights)
    }

    /// One class term as [`Objective::evaluate`] computes it from a sum of `n` per-cell
    /// distances: the mean; 0 when nothing was measured; the empty-class penalty when the
    /// other map has no cell of the class (`target_count` = 0).
    pub fn class_term(&self, sum: f64, n: usize, target_count: usize) -> f64 {
        self.mean_or_penalty(sum, n, target_count)
    }

    /// The weights of the free and the occupied terms (1 and 1 in the paper's ψ).
    pub fn class_weights(&self) -> [f64; 2] {
        self.weights
    }

    /// The distance of the distance maps.
    pub fn kind(&self) -> DistanceKind {
        self.kind
    }

    /// The truncation of per-cell distances, cells (infinity for the paper's ψ).
    pub fn cap(&self) -> f32 {
        self.cap
    }

    /// The cap on cells landing where the other map knows nothing, if overlap-aware.
    pub fn unknown_cap(&self) -> Option<f32> {
        self.unknown_cap
    }

    /// Map 1, prepared.
    pub fn map1(&self) -> &PreparedMap {
        &self.m1
    }

    /// Map 2, prepared.
    pub fn map2(&self) -> &PreparedMap {
        &self.m2
    }

    /// The value of an empty class term (see the module docs).
    pub fn empty_class_penalty(&self) -> f64 {
        self.penalty
    }

    fn mean_or_penalty(&self, sum: f64, n: usize, target_count: usize) -> f64 {
        if n == 0 {
            0.0
        } else if target_count == 0 {
            self.penalty
        } else {
            sum / n as f64
        }
    }
}

impl Objective for FastPsi {
    fn as_fast_psi(&self) -> Option<&FastPsi> {
        Some(self)
    }

    fn evaluate(&self, pose: &Pose2) -> Evaluation {
        self.terms(pose, true)
    }
}

impl FastPsi {
    /// ψ alone at `pose`: what [`Objective::evaluate`] gives, without ω and overlap
    /// (returned as 0), skipping the terms of weight 0 (see [`FastPsi::with_class_weights`]).
    pub fn psi_only(&self, pose: &Pose2) -> f64 {
        self.terms(pose, false).psi
    }

    /// ψ (and with `with_omega`, ω and overlap) at `pose`.
    ///
    /// Each run is clipped to the steps landing inside the target's padded grid
    /// (`super::walk`): those are summed without a bounds test, the rest by the extended
    /// distance (or dropped, m2's cells off m1's grid unless overlap-aware). The cells
    /// visited and their values are those of the straightforward walk, and sums of f32
    /// distances in f64 are exact, so ψ is bit-identical to it (tested against
    /// `terms_by_walk`, by either kind of run).
    fn terms(&self, pose: &Pose2, with_omega: bool) -> Evaluation {
        self.terms_by(pose, with_omega, None)
    }

    /// [`FastPsi::terms`], walking known runs (`Some(true)`), class runs (`Some(false)`),
    /// or as [`PreparedMap::walks_known_runs`] says (`None`).
    fn terms_by(&self, pose: &Pose2, with_omega: bool, known_runs: Option<bool>) -> Evaluation {
        let (m1, m2) = (&self.m1, &self.m2);
        let weighted = self.weights.map(|w| w != 0.0);
        // m2 → m1: cells off m1's grid are dropped (eq. 2), or, overlap-aware, counted
        // with the extended distance (capped at `unknown_cap`); ω from the same walk.
        let t21 = CellTransform::new(m2, m1, pose);
        let needed = if with_omega { [true; 2] } else { weighted };
        let count_outside = self.unknown_cap.is_some();
        let known = [m2, m1].map(|m| known_runs.unwrap_or_else(|| m.walks_known_runs()));
        let into1 = self.sweep(
            [m2, m1],
            0,
            &t21,
            needed,
            count_outside,
            with_omega,
            known[0],
        );
        // m1 → m2: every cell counts, off m2's grid by the extended distance.
        let t12 = CellTransform::new(m1, m2, &pose.inverse());
        let into2 = self.sweep([m1, m2], 1, &t12, weighted, true, false, known[1]);
        let mut psi = 0.0;
        for (sums, to) in [(&into1, m1), (&into2, m2)] {
            for (c, &w) in self.weights.iter().enumerate().filter(|(_, w)| **w != 0.0) {
                psi += w * self.mean_or_penalty(sums.sum[c], sums.n[c], to.classes[c].count);
            }
        }
        let (agree, overlap) = into1.counts;
        Evaluation {
            psi,
            omega: ratio(agree, overlap),
            overlap,
        }
    }

    /// The sums of one direction: the cells of `from` of the `needed` classes walked into
    /// `to` (map `target`: 0 is map 1, 1 is map 2) by `t`, those landing off `to`'s grid
    /// counted by the extended distance if `count_outside`, else dropped; with `with_omega`
    /// (target map 1 only) the ω counts too. Walks the known runs if `known_runs` and both
    /// classes are needed, else the needed classes' runs.
    #[allow(clippy::too_many_arguments)]
    fn sweep(
        &self,
        [from, to]: [&PreparedMap; 2],
        target: usize,
        t: &CellTransform,
        needed: [bool; 2],
        count_outside: bool,
        with_omega: bool,
        known_runs: bool,
    ) -> DirectionSums {
        let step = [(t.cos * FIX) as i64, (t.sin * FIX) as i64];
        let into = &self.targets[target];
        let stride = into.stride();
        let mut out = DirectionSums::default();
        let dmaps = [&to.classes[0].distance, &to.classes[1].distance];
        if needed == [true; 2] && known_runs {
            let (mut all, mut occupied) = (Sum4::default(), Sum4::default());
            let mut beyond = [0.0f64; 2];
            for run in &from.known_runs {
                let walk = into.walk(run, t, step);
                let base = run.j as usize * from.width + run.i0 as usize;
                let (lo, hi) = (walk.inside.0 as usize, walk.inside.1 as usize);
                let cells = (
                    &from.occupied[base + lo..base + hi],
                    &from.occupied_mask[base + lo..base + hi],
                );
                let acc = (&mut all, &mut occupied);
                if with_omega {
                    sum_inside_known::<true>(&walk, step, into, cells, acc, &mut out.counts);
                } else {
                    sum_inside_known::<false>(&walk, step, into, cells, acc, &mut out.counts);
                }
                let before = &from.occupied_before;
                let occupied_inside = (before[base + hi] - before[base + lo]) as usize;
                out.n[1] += occupied_inside;
                out.n[0] += hi - lo - occupied_inside;
                if count_outside && !walk.all_inside() {
                    for k in (0..walk.inside.0).chain(walk.inside.1..walk.len) {
                        let c = usize::from(from.occupied[base + k as usize]);
                        beyond[c] += into.beyond_one(&walk, step, k, c, dmaps[c]);
                        out.n[c] += 1;
                    }
                }
            }
            let occupied = occupied.total();
            out.sum = [all.total() - occupied + beyond[0], occupied + beyond[1]];
            return out;
        }
        for c in (0..2).filter(|&c| needed[c]) {
            let tables = (into.distances(c), into.codes(c));
            let mut acc = Sum4::default();
            let mut beyond = 0.0f64;
            for run in &from.classes[c].runs {
                let walk = into.walk(run, t, step);
                let counts = &mut out.counts;
                if with_omega {
                    sum_inside::<true>(&walk, step, tables, stride, into.simd, &mut acc, counts);
                } else {
                    sum_inside::<false>(&walk, step, tables, stride, into.simd, &mut acc, counts);
                }
                out.n[c] += (walk.inside.1 - walk.inside.0) as usize;
                if count_outside && !walk.all_inside() {
                    beyond += into.beyond_sum(&walk, step, c, dmaps[c]);
                    out.n[c] += (walk.len - (walk.inside.1 - walk.inside.0)) as usize;
                }
            }
            out.sum[c] = acc.total() + beyond;
        }
        out
    }

    /// The evaluator with the scalar inner loop, whatever the CPU (the tests compare both).
    #[cfg(test)]
    fn scalar(mut self) -> FastPsi {
        for t in &mut self.targets {
            t.simd = false;
        }
        self
    }

    /// [`FastPsi::terms`] by the straightforward walk ([`walk_runs`], a bounds test per
    /// cell): the tests' reference, which the fast walk must match bit for bit.
    #[cfg(test)]
    fn terms_by_walk(&self, pose: &Pose2, with_omega: bool) -> Evaluation {
        let (m1, m2) = (&self.m1, &self.m2);
        let mut psi = 0.0;
        // m2 → m1: cells off m1's grid are dropped (eq. 2), or, overlap-aware, counted
        // with the extended distance (capped at `unknown_cap`); ω from the same walk.
        let t21 = CellTransform::new(m2, m1, pose);
        let (w1, h1) = (m1.width as u64, m1.height as u64);
        let count_outside = self.unknown_cap.is_some();
        let (mut agree, mut overlap) = (0usize, 0usize);
        for (c, (from, to)) in m2.classes.iter().zip(&m1.classes).enumerate() {
            if self.weights[c] == 0.0 && !with_omega {
                continue;
            }
            let sign: i8 = if c == 0 { 1 } else { -1 };
            let dmap = &to.distance;
            let dist = dmap.values();
            let (mut sum, mut n) = (0.0f64, 0usize);
            walk_runs(&from.runs, &t21, |i, j| {
                if (i as u64) < w1 && (j as u64) < h1 {
                    let k = j as usize * m1.width + i as usize;
                    sum += dist[k] as f64;
                    n += 1;
                    let s = m1.signs[k];
                    if s != 0 {
                        overlap += 1;
                        agree += usize::from(s == sign);
                    }
                } else if count_outside {
                    sum += dmap.get_extended(i, j) as f64;
                    n += 1;
                }
            });
            psi += self.weights[c] * self.mean_or_penalty(sum, n, to.count);
        }
        // m1 → m2: every cell counts, off m2's grid by the extended distance.
        let t12 = CellTransform::new(m1, m2, &pose.inverse());
        let (w2, h2) = (m2.width as u64, m2.height as u64);
        for (c, (from, to)) in m1.classes.iter().zip(&m2.classes).enumerate() {
            if self.weights[c] == 0.0 {
                continue;
            }
            let dmap = &to.distance;
            let dist = dmap.values();
            let mut sum = 0.0f64;
            walk_runs(&from.runs, &t12, |i, j| {
                sum += if (i as u64) < w2 && (j as u64) < h2 {
                    dist[j as usize * m2.width + i as usize]
                } else {
                    dmap.get_extended(i, j)
                } as f64;
            });
            psi += self.weights[c] * self.mean_or_penalty(sum, from.count, to.count);
        }
        Evaluation {
            psi,
            omega: ratio(agree, overlap),
            overlap,
        }
    }
}

/// The reference evaluator as an [`Objective`] (slow: for tests and Table 1 reports).
#[derive(Debug, Clone)]
pub struct ReferencePsi {
    m1: BeliefGrid,
    m2: BeliefGrid,
    kind: DistanceKind,
    cap: f32,
}

impl ReferencePsi {
    /// Checks the pair once so that evaluations cannot fail.
    pub fn new(m1: &BeliefGrid, m2: &BeliefGrid, kind: DistanceKind) -> Result<Self, MetricError> {
        Self::truncated(m1, m2, kind, f32::INFINITY)
    }

    /// The reference evaluator of truncated ψ (distances capped at `cap` cells).
    pub fn truncated(
        m1: &BeliefGrid,
        m2: &BeliefGrid,
        kind: DistanceKind,
        cap: f32,
    ) -> Result<Self, MetricError> {
        super::check_pair(m1, m2)?;
        Ok(ReferencePsi {
            m1: m1.clone(),
            m2: m2.clone(),
            kind,
            cap,
        })
    }
}

impl Objective for ReferencePsi {
    fn evaluate(&self, pose: &Pose2) -> Evaluation {
        psi_reference_truncated(&self.m1, &self.m2, pose, self.kind, self.cap)
            .expect("the pair was checked when the evaluator was built")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::{keep_window, moved_copy, padded, rooms};
    use std::f64::consts::PI;

    const KINDS: [DistanceKind; 2] = [DistanceKind::Manhattan, DistanceKind::Euclidean];

    #[test]
    fn psi_of_a_map_with_itself_is_zero() {
        let m = rooms(60, 50, 0.05, 1);
        for kind in KINDS {
            let r = psi_reference(&m, &m, &Pose2::IDENTITY, kind).unwrap();
            assert_eq!(r.psi, 0.0);
            assert_eq!((r.omega, r.overlap), (1.0, 60 * 50));
            let f = FastPsi::new(&m, &m, kind)
                .unwrap()
                .evaluate(&Pose2::IDENTITY);
            assert_eq!(f.psi, 0.0);
            assert_eq!((f.omega, f.overlap), (1.0, 60 * 50));
        }
    }

    #[test]
    fn truncated_fast_equals_truncated_reference_for_whole_cell_shifts() {
        let res = 0.1;
        let m1 = rooms(50, 40, res, 11);
        let m2 = keep_window(&m1, 10, 10, 40, 30).crop_to_known(0).unwrap();
        let kind = DistanceKind::Manhattan;
        let reference = ReferencePsi::truncated(&m1, &m2, kind, 4.0).unwrap();
        let fast = FastPsi::truncated(&m1, &m2, kind, 4.0).unwrap();
        let plain = FastPsi::new(&m1, &m2, kind).unwrap();
        for (dx, dy) in [(0, 0), (3, -2), (-5, 4)] {
            let p = Pose2::new(dx as f64 * res, dy as f64 * res, 0.0);
            let (r, f) = (reference.evaluate(&p).psi, fast.evaluate(&p).psi);
            assert!((r - f).abs() < 1e-9, "{dx},{dy}: {r} vs {f}");
            assert!(f <= plain.evaluate(&p).psi + 1e-9);
        }
        // Far off, every cell costs at most the cap: ψ ≤ 4 terms × 4 cells.
        let far = Pose2::new(30.0, 0.0, 1.0);
        assert!(fast.evaluate(&far).psi <= 16.0 + 1e-9);
        assert!(plain.evaluate(&far).psi > 100.0);
    }

    #[test]
    fn psi_is_symmetric() {
        let a = keep_window(&rooms(60, 60, 0.05, 2), 0, 0, 40, 60);
        let b = keep_window(&rooms(60, 60, 0.05, 3), 15, 5, 60, 55);
        for kind in KINDS {
            let ab = psi_reference(&a, &b, &Pose2::IDENTITY, kind).unwrap().psi;
            let ba = psi_reference(&b, &a, &Pose2::IDENTITY, kind).unwrap().psi;
            assert!(ab > 1.0);
            assert!((ab - ba).abs() < 1e-9, "{ab} vs {ba}");
            let fab = FastPsi::new(&a, &b, kind)
                .unwrap()
                .evaluate(&Pose2::IDENTITY)
                .psi;
            let fba = FastPsi::new(&b, &a, kind)
                .unwrap()
                .evaluate(&Pose2::IDENTITY)
                .psi;
            assert!((fab - fba).abs() < 1e-9, "{fab} vs {fba}");
        }
    }

    #[test]
    fn empty_class_gives_the_documented_finite_value() {
        let all_free = BeliefGrid::from_cells(4, 3, 0.1, [0.0, 0.0], vec![255; 12]).unwrap();
        let mut mixed = all_free.clone();
        mixed.set(1, 1, -255);
        for kind in KINDS {
            // d(mixed, all_free, occupied) is the penalty w + h = 7; d(all_free, mixed, free)
            // is 1/12 (one of 12 free cells is one cell from a free cell); the rest are 0.
            let expected = 7.0 + 1.0 / 12.0;
            let r = psi_reference(&mixed, &all_free, &Pose2::IDENTITY, kind).unwrap();
            assert!((r.psi - expected).abs() < 1e-12, "{}", r.psi);
            for (a, b) in [(&mixed, &all_free), (&all_free, &mixed)] {
                let f = FastPsi::new(a, b, kind).unwrap().evaluate(&Pose2::IDENTITY);
                assert!((f.psi - expected).abs() < 1e-12, "{}", f.psi);
            }
        }
        let unknown = BeliefGrid::new(4, 3, 0.1, [0.0, 0.0]).unwrap();
        assert_eq!(
            FastPsi::new(&mixed, &unknown, DistanceKind::Euclidean).unwrap_err(),
            MetricError::NoKnownCells { which: 2 }
        );
        let coarse = BeliefGrid::from_cells(4, 3, 0.2, [0.0, 0.0], vec![255; 12]).unwrap();
        assert!(matches!(
            psi_reference(&mixed, &coarse, &Pose2::IDENTITY, DistanceKind::Euclidean),
            Err(MetricError::ResolutionMismatch { .. })
        ));
    }

    /// A lattice of poses around `truth`: ±`n` cells by 1 cell, ±`r` steps of `step` rad.
    fn lattice(truth: &Pose2, res: f64, n: i32, r: i32, step: f64) -> Vec<Pose2> {
        let mut out = Vec::new();
        for a in -r..=r {
            for dx in -n..=n {
                for dy in -n..=n {
                    out.push(Pose2::new(
                        truth.x + dx as f64 * res,
                        truth.y + dy as f64 * res,
                        truth.theta + a as f64 * step,
                    ));
                }
            }
        }
        out
    }

    fn argmin(o: &dyn Objective, poses: &[Pose2]) -> (Pose2, f64) {
        poses
            .iter()
            .map(|p| (*p, o.evaluate(p).psi))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap()
    }

    #[test]
    fn psi_is_minimal_at_the_true_pose_of_a_moved_copy() {
        let res = 0.05;
        // Unknown all around, so that the moved copy keeps every known cell.
        let world = padded(&rooms(90, 80, res, 7), 30);
        let truth = Pose2::new(0.35, -0.2, 25f64.to_radians());
        let copy = moved_copy(&world, &truth).crop_to_known(0).unwrap();
        let poses = lattice(&truth, res, 3, 3, 2f64.to_radians());
        for kind in KINDS {
            let reference = ReferencePsi::new(&world, &copy, kind).unwrap();
            let fast = FastPsi::new(&world, &copy, kind).unwrap();
            for o in [&reference as &dyn Objective, &fast] {
                let (best, _) = argmin(o, &poses);
                assert!(
                    best.translation_distance(&truth) < 1e-9,
                    "{kind:?} {best:?}"
                );
                assert!(best.rotation_distance(&truth) < 1e-9, "{kind:?} {best:?}");
            }
        }
    }

    #[test]
    fn fast_tracks_the_reference_on_partial_views() {
        let res = 0.05;
        let world = rooms(90, 80, res, 7);
        // Two partial views of one world, the second seen from a moved frame.
        let truth = Pose2::new(0.35, -0.2, 25f64.to_radians());
        let m1 = keep_window(&world, 0, 0, 60, 80);
        let m2 = keep_window(&moved_copy(&world, &truth), 20, 0, 90, 80)
            .crop_to_known(0)
            .unwrap();
        let poses = lattice(&truth, res, 3, 3, 2f64.to_radians());
        for kind in KINDS {
            let reference = ReferencePsi::new(&m1, &m2, kind).unwrap();
            let fast = FastPsi::new(&m1, &m2, kind).unwrap();
            // The same best pose on the lattice, within 2 cells of the truth (ψ of partial
            // maps favours a little more overlap than the truth has).
            let (best_ref, _) = argmin(&reference, &poses);
            let (best_fast, _) = argmin(&fast, &poses);
            assert_eq!(best_ref, best_fast, "{kind:?}");
            assert!(best_ref.translation_distance(&truth) <= 2.0 * res + 1e-9);
            // The documented bound: where the moved m2 lies inside m1's grid the two agree up
            // to resampling; here (partial views, part of m2 off m1) within 25 %.
            for p in poses.iter().step_by(7) {
                let (r, f) = (reference.evaluate(p), fast.evaluate(p));
                let rel = (r.psi - f.psi).abs() / r.psi.max(1e-9);
                assert!(
                    rel < 0.25,
                    "{kind:?} at {p:?}: reference {} fast {}",
                    r.psi,
                    f.psi
                );
                assert!((r.omega - f.omega).abs() < 0.05);
            }
        }
    }

    #[test]
    fn fast_equals_reference_for_translations_by_whole_cells() {
        // With θ = 0 and whole-cell shifts nearest-cell resampling is exact, so the two
        // evaluators agree exactly (Manhattan) where m2 stays inside m1's grid.
        let res = 0.1;
        let m1 = rooms(50, 40, res, 11);
        let m2 = keep_window(&m1, 10, 10, 40, 30).crop_to_known(0).unwrap();
        for kind in KINDS {
            let reference = ReferencePsi::new(&m1, &m2, kind).unwrap();
            let fast = FastPsi::new(&m1, &m2, kind).unwrap();
            for (dx, dy) in [(0, 0), (3, -2), (-5, 4), (9, 9)] {
                let p = Pose2::new(dx as f64 * res, dy as f64 * res, 0.0);
                let (r, f) = (reference.evaluate(&p), fast.evaluate(&p));
                assert_eq!(r.overlap, f.overlap);
                match kind {
                    DistanceKind::Manhattan => {
                        assert!(
                            (r.psi - f.psi).abs() < 1e-9,
                            "{dx},{dy}: {} vs {}",
                            r.psi,
                            f.psi
                        )
                    }
                    // Off m2's grid the Euclidean extension is an upper bound.
                    DistanceKind::Euclidean => {
                        assert!(f.psi >= r.psi - 1e-9 && f.psi < 1.25 * r.psi + 1e-9)
                    }
                }
            }
            let half_turn = Pose2::new(0.0, 0.0, PI);
            assert!(fast.evaluate(&half_turn).psi > fast.evaluate(&Pose2::IDENTITY).psi);
        }
    }

    #[test]
    fn overlap_aware_psi_counts_every_cell_and_caps_unknown_landings() {
        let res = 0.1;
        let m1 = rooms(50, 40, res, 11);
        let m2 = keep_window(&m1, 10, 10, 40, 30).crop_to_known(0).unwrap();
        let kind = DistanceKind::Manhattan;
        let aware = FastPsi::overlap_aware(&m1, &m2, kind, 4.0, 2.0).unwrap();
        let truncated = FastPsi::truncated(&m1, &m2, kind, 4.0).unwrap();
        // The definition, by brute force: every known cell of each map, moved into the
        // other's grid, costs its L1 distance to the nearest cell of its class there, capped
        // at 4 where the other map knows the landing cell and at 2 where it does not or off
        // the grid; means per class and direction, summed.
        let oracle = |pose: &Pose2| {
            let mut psi = 0.0;
            for (from, to, p) in [(&m2, &m1, *pose), (&m1, &m2, pose.inverse())] {
                let t = CellTransform::new(
                    &PreparedMap::new(from, kind),
                    &PreparedMap::new(to, kind),
                    &p,
                );
                for class in CLASSES {
                    let targets: Vec<(i64, i64)> = (0..to.height())
                        .flat_map(|j| (0..to.width()).map(move |i| (i, j)))
                        .filter(|&(i, j)| to.class(i, j) == class)
                        .map(|(i, j)| (i as i64, j as i64))
                        .collect();
                    let (mut sum, mut n) = (0.0, 0);
                    for j in 0..from.height() {
                        for i in 0..from.width() {
                            if from.class(i, j) != class {
                                continue;
                            }
                            let u = t.apply(i as f64, j as f64);
                            let (a, b) = (u[0].floor() as i64, u[1].floor() as i64);
                            let inside = a >= 0
                                && b >= 0
                                && (a as usize) < to.width()
                                && (b as usize) < to.height();
                            let known = inside && to.get(a as usize, b as usize) != 0;
                            let d = targets
                                .iter()
                                .map(|&(x, y)| ((x - a).abs() + (y - b).abs()) as f64)
                                .fold(f64::INFINITY, f64::min);
                            sum += d.min(if known { 4.0 } else { 2.0 });
                            n += 1;
                        }
                    }
                    psi += sum / n as f64;
                }
            }
            psi
        };
        for p in [
            Pose2::IDENTITY,
            Pose2::new(0.3, -0.2, 0.0),
            Pose2::new(-0.5, 0.4, 0.3),
            Pose2::new(2.0, 1.0, -2.0),
        ] {
            let (a, o) = (aware.evaluate(&p).psi, oracle(&p));
            assert!((a - o).abs() < 1e-6, "{p:?}: fast {a} vs definition {o}");
        }
        // Far off, every cell lands nowhere: each term is the unknown cap (truncated ψ
        // drops m2's cells instead, and counts m1's at the cap).
        let far = Pose2::new(30.0, 0.0, 1.0);
        assert!((aware.evaluate(&far).psi - 4.0 * 2.0).abs() < 1e-9);
        assert!((truncated.evaluate(&far).psi - 2.0 * 4.0).abs() < 1e-9);
        // m2 half off m1's grid: its cells off the grid count (at most the unknown cap
        // each), those inside at most the cap.
        let half_off = Pose2::new(-2.5, 0.0, 0.0);
        let (a, t) = (aware.evaluate(&half_off), truncated.evaluate(&half_off));
        assert!(a.psi > 0.0 && a.psi <= 16.0, "{}", a.psi);
        assert!((a.psi - oracle(&half_off)).abs() < 1e-6);
        assert_ne!(a.psi, t.psi);
    }

    #[test]
    fn overlap_aware_psi_prefers_the_truth_to_slivers_and_turns() {
        let res = 0.05;
        let world = rooms(120, 100, res, 7);
        let truth = Pose2::new(0.35, -0.2, 25f64.to_radians());
        // Two views sharing about half of each: m1 the left 80 columns, m2 the right 80.
        let m1 = keep_window(&world, 0, 0, 80, 100).crop_to_known(0).unwrap();
        let m2 = keep_window(&moved_copy(&world, &truth), 40, 0, 120, 100)
            .crop_to_known(0)
            .unwrap();
        let kind = DistanceKind::Euclidean;
        let aware = FastPsi::overlap_aware(&m1, &m2, kind, 6.0, 3.0).unwrap();
        let at_truth = aware.evaluate(&truth).psi;
        // Slide m2 off to a sliver of overlap, or turn it by quarter turns about the truth.
        let mut wrong = Vec::new();
        for dx in [-2.0, 1.0, 2.0, 3.0] {
            wrong.push(Pose2::new(truth.x + dx, truth.y, truth.theta));
        }
        let c = m2.cell_center(m2.width() / 2, m2.height() / 2);
        for q in 1..4 {
            let turn = Pose2::new(0.0, 0.0, q as f64 * PI / 2.0);
            let about = Pose2::new(c[0], c[1], 0.0)
                .compose(&turn)
                .compose(&Pose2::new(-c[0], -c[1], 0.0));
            wrong.push(truth.compose(&about));
        }
        for p in &wrong {
            let v = aware.evaluate(p).psi;
            assert!(
                v > at_truth + 0.5,
                "ψ {v} at {p:?} vs {at_truth} at the truth"
            );
        }
        let poses = lattice(&truth, res, 3, 3, 2f64.to_radians());
        let (best, _) = argmin(&aware, &poses);
        assert!(best.translation_distance(&truth) <= res + 1e-9, "{best:?}");
        assert!(best.rotation_distance(&truth) < 1e-9, "{best:?}");
    }

    /// The clipped walk of [`FastPsi::terms`] against the straightforward walk it replaced
    /// (`terms_by_walk`): ψ, ω and overlap exactly equal (bit for bit) on random poses, for
    /// the paper's, truncated and overlap-aware ψ, both distances, with and without ω, by
    /// known runs and by class runs, with the AVX2 inner loop (where the CPU has it) and the
    /// scalar one.
    #[test]
    fn clipped_walk_is_bit_identical_to_the_straightforward_walk() {
        let res = 0.05;
        let world = rooms(90, 70, res, 5);
        let truth = Pose2::new(0.35, -0.2, 25f64.to_radians());
        let m1 = keep_window(&world, 0, 0, 60, 70);
        let m2 = keep_window(&moved_copy(&world, &truth), 25, 5, 90, 70)
            .crop_to_known(0)
            .unwrap();
        // splitmix64, so that the poses do not depend on a random-number crate's stream.
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut uniform = move || {
            state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            (z ^ (z >> 31)) as f64 / u64::MAX as f64
        };
        let mut poses = vec![
            Pose2::IDENTITY,
            truth,
            Pose2::new(0.3, -0.2, 0.0),
            Pose2::new(-1.5, 0.0, 0.0),
            Pose2::new(0.0, 0.0, PI),
            Pose2::new(0.0, 0.0, -PI / 2.0),
            Pose2::new(1.0, 1.0, PI / 2.0),
            Pose2::new(30.0, -4.0, 1.0),
        ];
        for _ in 0..60 {
            let (x, y) = (4.0 * uniform() - 2.0, 4.0 * uniform() - 2.0);
            poses.push(Pose2::new(x, y, 2.0 * PI * uniform() - PI));
        }
        // A map without occupied cells: infinite distance maps, the empty-class value.
        let mut no_walls = m2.clone();
        for j in 0..no_walls.height() {
            for i in 0..no_walls.width() {
                if no_walls.get(i, j) < 0 {
                    no_walls.set(i, j, 200);
                }
            }
        }
        for kind in KINDS {
            let evaluators = [
                FastPsi::new(&m1, &no_walls, kind).unwrap(),
                FastPsi::overlap_aware(&no_walls, &m1, kind, 6.0, 3.0).unwrap(),
                FastPsi::new(&m1, &m2, kind).unwrap(),
                FastPsi::new(&m2, &m1, kind).unwrap(),
                FastPsi::truncated(&m1, &m2, kind, 5.0).unwrap(),
                FastPsi::overlap_aware(&m1, &m2, kind, 6.0, 2.5).unwrap(),
                FastPsi::overlap_aware(&m2, &m1, kind, 6.0, 3.0)
                    .unwrap()
                    .with_class_weights([0.25, 1.0])
                    .unwrap(),
                FastPsi::overlap_aware(&m1, &m2, kind, 6.0, 3.0)
                    .unwrap()
                    .with_class_weights([0.0, 1.0])
                    .unwrap(),
            ];
            let simd = super::super::simd::available();
            assert!(
                evaluators
                    .iter()
                    .all(|f| f.targets.iter().all(|t| t.simd == simd))
            );
            let scalar: Vec<FastPsi> = evaluators.iter().map(|f| f.clone().scalar()).collect();
            for (e, fast) in evaluators.iter().chain(&scalar).enumerate() {
                let mut some_overlap = false;
                for p in &poses {
                    for (with_omega, known) in
                        [(true, true), (true, false), (false, true), (false, false)]
                    {
                        let new = fast.terms_by(p, with_omega, Some(known));
                        let old = fast.terms_by_walk(p, with_omega);
                        assert_eq!(
                            new.psi.to_bits(),
                            old.psi.to_bits(),
                            "{kind:?} evaluator {e} at {p:?}: ψ {} vs {}",
                            new.psi,
                            old.psi
                        );
                        // Without ω only ψ is defined (`psi_only`).
                        if with_omega {
                            assert_eq!(new.omega.to_bits(), old.omega.to_bits(), "{e} {p:?}");
                            assert_eq!(new.overlap, old.overlap, "{kind:?} {e} {p:?}");
                            some_overlap |= new.overlap > 0 && new.omega < 1.0;
                        }
                    }
                }
                assert!(some_overlap, "{kind:?} {e}: ω was never computed");
            }
        }
    }

    #[test]
    fn bad_class_weights_are_an_error_not_a_panic() {
        let m = rooms(20, 20, 0.1, 1);
        for w in [[-1.0, 1.0], [0.0, f64::NAN], [f64::INFINITY, 1.0]] {
            let f = FastPsi::new(&m, &m, DistanceKind::Euclidean).unwrap();
            assert!(matches!(
                f.with_class_weights(w),
                Err(MetricError::BadClassWeights { .. })
            ));
        }
        let f = FastPsi::overlap_aware(&m, &m, DistanceKind::Euclidean, 6.0, 3.0)
            .unwrap()
            .with_class_weights([0.5, 1.0])
            .unwrap();
        // Coarsening keeps the weights and overlap-awareness and halves the caps.
        let c = f.coarsened(&m, &m, 1).unwrap();
        assert_eq!(c.class_weights(), [0.5, 1.0]);
        assert_eq!((c.cap(), c.unknown_cap()), (3.0, Some(1.5)));
    }
}
