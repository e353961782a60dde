//! The fast ψ evaluator: both maps prepared once, an evaluation walks only the known cells'
//! runs through the other map's distance maps (see the [`super`] docs for how it differs
//! from the reference).

#[cfg(test)]
use super::prepared::Run;
use super::prepared::{CellTransform, PreparedMap};
use super::walk::{Sum4, Target, sum_inside, sum_inside_known};
use super::{Evaluation, Objective, empty_class_penalty, ratio};
use crate::geometry::Pose2;
use crate::grid::BeliefGrid;
use crate::metric::MetricError;
use crate::metric::distance::{DistanceKind, DistanceMap};
use std::sync::{Arc, OnceLock};

/// Walks the cells of `runs` transformed by `t`, calling `visit(i, j)` with the integer cell
/// of the target grid each lands in (possibly outside it). Fixed point, so that a run costs
/// two integer additions per cell. The straightforward walk, a bounds test per cell: the
/// tests' reference for the clipped, padded walk of `psi::walk` that [`FastPsi`] uses.
#[cfg(test)]
#[inline]
fn walk_runs(runs: &[Run], t: &CellTransform, mut visit: impl FnMut(i64, i64)) {
    super::walk::for_each_position(runs, t, |u| visit(u[0] >> 32, u[1] >> 32));
}

/// What one direction of an evaluation sums: per class, the distances and the number of
/// cells counted, and (m2 → m1) the ω counts (agree, overlap).
#[derive(Default)]
struct DirectionSums {
    sum: [f64; 2],
    n: [usize; 2],
    counts: (usize, usize),
}

/// Known cells of both maps from which an evaluation walks its two directions on two threads
/// (below it, a thread's start-up costs more than it saves).
const PARALLEL_SWEEP_CELLS: usize = 100_000;

/// One map prepared for the fast ψ once — its runs, distance maps and what a walk into it
/// reads — to be paired with any other map prepared with the same settings
/// ([`FastPsi::of_sides`]): an N-map merge prepares each map once, not once per pair.
#[derive(Debug, Clone)]
pub struct PsiSide {
    map: PreparedMap,
    /// The empty-class penalty when this map is map 1.
    penalty: f64,
    kind: DistanceKind,
    cap: f32,
    unknown_cap: Option<f32>,
    /// What walks into this map read as map 1 (map 2's cells, with ω) and as map 2.
    as_map1: OnceLock<Target>,
    as_map2: OnceLock<Target>,
}

impl PsiSide {
    /// Prepares `grid` with distance maps of `kind` capped at `cap` cells (and, overlap-aware,
    /// at `unknown_cap` where the grid knows nothing; an `unknown_cap` above `cap` is taken
    /// as `cap`). Fails if the grid has no known cell (`which` names it in the error).
    pub fn new(
        grid: &BeliefGrid,
        which: u8,
        kind: DistanceKind,
        cap: f32,
        unknown_cap: Option<f32>,
    ) -> Result<PsiSide, MetricError> {
        if grid.counts().known() == 0 {
            return Err(MetricError::NoKnownCells { which });
        }
        let unknown_cap = unknown_cap.map(|u| u.min(cap));
        Ok(PsiSide {
            map: PreparedMap::overlap_aware(grid, kind, cap, unknown_cap),
            penalty: empty_class_penalty(grid).min(cap as f64),
            kind,
            cap,
            unknown_cap,
            as_map1: OnceLock::new(),
            as_map2: OnceLock::new(),
        })
    }

    /// The prepared map.
    pub fn map(&self) -> &PreparedMap {
        &self.map
    }

    fn distance_maps(&self) -> [&DistanceMap; 2] {
        [&self.map.classes[0].distance, &self.map.classes[1].distance]
    }

    /// What walks into this map read when it is map 1 (built on first use).
    fn as_map1(&self) -> &Target {
        self.as_map1.get_or_init(|| {
            Target::new(
                self.distance_maps(),
                Some(&self.map.signs),
                self.unknown_cap.is_some(),
            )
        })
    }

    /// What walks into this map read when it is map 2 (built on first use).
    fn as_map2(&self) -> &Target {
        self.as_map2
            .get_or_init(|| Target::new(self.distance_maps(), None, true))
    }
}

/// The fast ψ evaluator: see the [`psi`](super) docs for how it differs from the reference.
#[derive(Debug, Clone)]
pub struct FastPsi {
    m1: Arc<PsiSide>,
    m2: Arc<PsiSide>,
    penalty: f64,
    kind: DistanceKind,
    cap: f32,
    unknown_cap: Option<f32>,
    weights: [f64; 2],
}

impl FastPsi {
    /// Prepares the pair (distance maps of both, once). Fails if the resolutions differ or a
    /// map has no known cell.
    pub fn new(m1: &BeliefGrid, m2: &BeliefGrid, kind: DistanceKind) -> Result<Self, MetricError> {
        Self::truncated(m1, m2, kind, f32::INFINITY)
    }

    /// The evaluator of truncated ψ: every per-cell distance capped at `cap` cells (see the
    /// [`psi`](super) docs). `cap = ∞` is the paper's ψ.
    pub fn truncated(
        m1: &BeliefGrid,
        m2: &BeliefGrid,
        kind: DistanceKind,
        cap: f32,
    ) -> Result<Self, MetricError> {
        Self::build(m1, m2, kind, cap, None)
    }

    /// The evaluator of overlap-aware truncated ψ (see the [`psi`](super) docs): distances
    /// capped at `cap` cells where the other map knows the cell, at `unknown_cap` where it
    /// does not or off its grid, every known cell of both maps counted. An `unknown_cap`
    /// above `cap` is taken as `cap`.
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
        m1: &BeliefGrid,
        m2: &BeliefGrid,
        kind: DistanceKind,
        cap: f32,
        unknown_cap: Option<f32>,
    ) -> Result<Self, MetricError> {
        crate::metric::check_pair(m1, m2)?;
        // The two maps' preparations are independent: on two threads.
        let (a, b) = rayon::join(
            || PsiSide::new(m1, 1, kind, cap, unknown_cap),
            || PsiSide::new(m2, 2, kind, cap, unknown_cap),
        );
        Self::of_sides(Arc::new(a?), Arc::new(b?))
    }

    /// The evaluator of two maps prepared apart ([`PsiSide::new`]), with the distance and caps
    /// they were prepared with, both class weights 1. Fails if their resolutions or settings
    /// (distance, caps) differ.
    pub fn of_sides(m1: Arc<PsiSide>, m2: Arc<PsiSide>) -> Result<Self, MetricError> {
        crate::metric::check_resolutions(m1.map.resolution, m2.map.resolution)?;
        let settings = |s: &PsiSide| {
            format!(
                "{:?}, cap {}, unknown cap {:?}",
                s.kind, s.cap, s.unknown_cap
            )
        };
        if (m1.kind, m1.cap, m1.unknown_cap) != (m2.kind, m2.cap, m2.unknown_cap) {
            return Err(MetricError::SettingsMismatch {
                first: settings(&m1),
                second: settings(&m2),
            });
        }
        rayon::join(|| m1.as_map1(), || m2.as_map2());
        Ok(FastPsi {
            penalty: m1.penalty,
            kind: m1.kind,
            cap: m1.cap,
            unknown_cap: m1.unknown_cap,
            weights: [1.0, 1.0],
            m1,
            m2,
        })
    }

    /// What the walks into map 1 (`which` 0: m2's cells) and into map 2 (1: m1's cells) add.
    fn target(&self, which: usize) -> &Target {
        if which == 0 {
            self.m1.as_map1()
        } else {
            self.m2.as_map2()
        }
    }

    /// The evaluator with the free and the occupied terms weighted by `weights` (the paper's
    /// ψ is `[1, 1]`; see the [`psi`](super) docs on why merges weight free space less).
    /// Fails unless both weights are finite and ≥ 0.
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
        &self.m1.map
    }

    /// Map 2, prepared.
    pub fn map2(&self) -> &PreparedMap {
        &self.m2.map
    }

    /// The value of an empty class term (see the [`psi`](super) docs).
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
    /// (`psi::walk`): those are summed without a bounds test, the rest by the extended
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
        let (m1, m2) = (&self.m1.map, &self.m2.map);
        let weighted = self.weights.map(|w| w != 0.0);
        // m2 → m1: cells off m1's grid are dropped (eq. 2), or, overlap-aware, counted
        // with the extended distance (capped at `unknown_cap`); ω from the same walk.
        let t21 = CellTransform::new(m2, m1, pose);
        let needed = if with_omega { [true; 2] } else { weighted };
        let count_outside = self.unknown_cap.is_some();
        let known = [m2, m1].map(|m| known_runs.unwrap_or_else(|| m.walks_known_runs()));
        let sweep21 = || {
            self.sweep(
                [m2, m1],
                0,
                &t21,
                needed,
                count_outside,
                with_omega,
                known[0],
            )
        };
        // m1 → m2: every cell counts, off m2's grid by the extended distance.
        let t12 = CellTransform::new(m1, m2, &pose.inverse());
        let sweep12 = || self.sweep([m1, m2], 1, &t12, weighted, true, false, known[1]);
        // The two directions are independent sums: on two threads when the maps are large
        // enough to pay for it (the same sums either way).
        let (into1, into2) = if m1.known_cells() + m2.known_cells() >= PARALLEL_SWEEP_CELLS {
            rayon::join(sweep21, sweep12)
        } else {
            (sweep21(), sweep12())
        };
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
        let step = super::walk::row_step(t);
        let into = self.target(target);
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
        for side in [&mut self.m1, &mut self.m2] {
            let side = Arc::make_mut(side);
            for t in [&mut side.as_map1, &mut side.as_map2] {
                if let Some(t) = t.get_mut() {
                    t.simd = false;
                }
            }
        }
        self
    }

    /// [`FastPsi::terms`] by the straightforward walk ([`walk_runs`], a bounds test per
    /// cell): the tests' reference, which the fast walk must match bit for bit.
    #[cfg(test)]
    fn terms_by_walk(&self, pose: &Pose2, with_omega: bool) -> Evaluation {
        let (m1, m2) = (&self.m1.map, &self.m2.map);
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

#[cfg(test)]
mod tests {
    use super::super::fixtures::*;
    use super::super::{CLASSES, ReferencePsi};
    use super::*;
    use crate::synthetic::{keep_window, moved_copy, rooms};
    use std::f64::consts::PI;

    /// Maps prepared apart and paired afterwards, each in both roles (as an N-map merge pairs
    /// them), give the evaluator `build` gives, bit for bit; sides of other resolutions are
    /// refused.
    #[test]
    fn sides_prepared_apart_evaluate_as_a_pair_prepared_together() {
        let (a, b) = crate::search::testing::views_of_rooms();
        let side = |m: &BeliefGrid| {
            Arc::new(PsiSide::new(m, 1, DistanceKind::Euclidean, 6.0, Some(3.0)).unwrap())
        };
        let (sa, sb) = (side(&a), side(&b));
        for (m1, m2, s1, s2) in [(&a, &b, &sa, &sb), (&b, &a, &sb, &sa)] {
            let together = FastPsi::build(m1, m2, DistanceKind::Euclidean, 6.0, Some(3.0)).unwrap();
            let apart = FastPsi::of_sides(Arc::clone(s1), Arc::clone(s2)).unwrap();
            for k in 0..40 {
                let pose = Pose2::new(
                    0.07 * k as f64 - 1.0,
                    0.05 * k as f64 - 0.8,
                    0.16 * k as f64,
                );
                assert_eq!(together.evaluate(&pose), apart.evaluate(&pose), "{pose:?}");
            }
        }
        let coarse = side(&a.resampled(a.resolution() * 2.0));
        assert!(matches!(
            FastPsi::of_sides(coarse, Arc::clone(&sb)),
            Err(MetricError::ResolutionMismatch { .. })
        ));
        let manhattan =
            Arc::new(PsiSide::new(&a, 1, DistanceKind::Manhattan, 6.0, Some(3.0)).unwrap());
        assert!(matches!(
            FastPsi::of_sides(manhattan, sb),
            Err(MetricError::SettingsMismatch { .. })
        ));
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

    /// The clipped walk of [`FastPsi::terms`] against the straightforward walk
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
        // Half turns and quarter turns off by a rounding, at translations of whole and half
        // cells: cell centres land on cell edges, where a walk's cell depends on the last bit
        // of its position (which must not depend on where a run starts).
        for theta in [
            PI,
            PI - 4e-16,
            -PI + 4e-16,
            PI / 2.0 + 2e-16,
            -PI / 2.0 - 2e-16,
        ] {
            for (k, m) in [(0, 0), (1, 3), (-7, 4), (12, -5), (25, 11)] {
                let (x, y) = (k as f64 * res / 2.0, m as f64 * res / 2.0);
                poses.push(Pose2::new(x, y, theta));
            }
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
            let simd = crate::metric::simd::available();
            assert!(
                evaluators
                    .iter()
                    .all(|f| [f.target(0), f.target(1)].iter().all(|t| t.simd == simd))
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
