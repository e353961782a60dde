//! Lower bounds of ψ over a node of the node-by-node search (a box of lattice translations
//! and an interval of lattice rotations), from min pyramids and blocks of cells, with the
//! proof that they are lower bounds ([`BoundContext`]).

use super::EPS;
use super::blocks::Blocks;
use super::min_pyramid::{MinPyramid, window_bound};
use crate::grid::BeliefGrid;
use crate::metric::psi::CellTransform;
use crate::metric::{DistanceKind, FastPsi, PreparedMap, floor_to_i64};
use crate::search::lattice::Lattice;

/// Where each block lands at one lattice rotation and the lattice translation (0, 0), at
/// one block level.
pub(super) struct RotLevel {
    /// Map 2's blocks in map 1's cells, per class: the inclusive integer window
    /// `[x_lo, x_hi, y_lo, y_hi]` holding every landing cell of the block's cells.
    into1: [Vec<[i32; 4]>; 2],
    /// Map 1's blocks in map 2's cells (inverse pose), per class: centre and half-extent
    /// `[vx, vy, hx, hy]` of the landing positions of the block's cell centres.
    into2: [Vec<[f64; 4]>; 2],
}

impl RotLevel {
    /// Block entries held (a measure of the memory).
    pub(super) fn len(&self) -> usize {
        self.into1[0].len() + self.into1[1].len() + self.into2[0].len() + self.into2[1].len()
    }
}

/// The rotations of a node: cos and sin of the reference rotation, and how far (radians)
/// the node's other rotations are from it.
#[derive(Debug, Clone, Copy)]
pub(super) struct RotSpan {
    /// cos of the reference rotation.
    pub(super) cos: f64,
    /// sin of the reference rotation.
    pub(super) sin: f64,
    /// How far the node's rotations are from it, radians.
    pub(super) delta: f64,
}

/// Everything the bounds need that does not depend on the rotation: min pyramids of the four
/// distance maps and both maps' cells as blocks.
///
/// **Why the bound is valid** (ψ as [`FastPsi`] computes it, for every lattice pose of a
/// node's box `[a0, a1] × [b0, b1]` at rotation θ):
///
/// 1. *Map 2 → map 1, class c* (mean over the m2 cells of class c landing inside m1's grid,
///    of m1's distance map). The landing cell of an m2 cell at translation `(a, b)` is its
///    landing cell at `(0, 0)` shifted by `(a, b)` (translations are whole cells in m1's
///    frame); a block's landing cells over the box lie in the integer window
///    `[x_lo + a0, x_hi + a1] × [y_lo + b0, y_hi + b1]`, widened by `EPS` against
///    rounding. Every cell's distance is ≥ ℓ, the exact minimum of the distance map over
///    the window ∩ grid (min pyramid). Blocks whose window lies inside the grid are inside
///    at every pose (set A); blocks whose window misses the grid never count; the rest (P)
///    may or may not count. At any pose the term is `(Σ_A d + Σ_S d)/(|A| + |S|)` for some
///    S ⊆ P, which is ≥ `(Σ_A ℓ + Σ_S ℓ)/(|A| + |S|)` ≥ the minimum of that over all S. The
///    minimum over S is a prefix of P sorted by ℓ (the mean only falls by adding values
///    below it, so the best S takes the smallest); we take the minimum over every prefix,
///    at block granularity (within a block of equal ℓ the mean is monotone in how many of
///    its cells are taken, so a block is all-or-nothing). When A is empty, S = ∅ (term 0)
///    is possible, so the bound is 0. If m1 has no cell of class c the term is the penalty
///    as soon as one cell lands inside: the bound is the penalty if A ≠ ∅, else 0.
/// 2. *Map 1 → map 2, class c* (fixed denominator `#_c(m1)`; an m1 cell off m2's grid counts
///    with [`DistanceMap::get_extended`](crate::metric::DistanceMap::get_extended)). Under the inverse pose a translation `(a, b)`
///    moves the landing position by `−Rᵀ(a, b)` cells, so over the box a block's positions
///    lie in the block's landing box at `(0, 0)` plus the axis-aligned hull of `−Rᵀ` of the
///    box's corners: an integer window W. For a cell of W, `get_extended = D(clamp(q)) +
///    ‖q − clamp(q)‖ ≥ min_{clamp(W)} D + ‖gap(W)‖`, `gap` the per-axis distance from W to
///    the grid (clamp(W) is a rectangle inside the grid holding every clamped point, and
///    the norm grows with each |component|). Summing `count · bound` over blocks and
///    dividing by `#_c(m1)` bounds the term; a partial sum bounds it too (all terms ≥ 0),
///    which lets a bound stop as soon as it prunes. If m2 has no cell of c the term is the
///    constant penalty.
/// 3. ψ is the sum of the four terms, so the sum of the four bounds is ≤ ψ. Sums of f32
///    distances in f64 are exact (every value ≥ 1 is a multiple of 2⁻²³, sums stay far below
///    2³⁰), and rounding is monotone, so the floating-point bound is ≤ the floating-point ψ.
///
/// 4. *Rotation intervals.* A node may also cover the lattice rotations `[k0, k1]`; its
///    bound uses the data of one rotation θ_r of the interval, with every window grown by
///    how far a cell can move between θ_r and any θ of the interval, `|θ − θ_r| ≤ Δ`:
///    rotating about the pivot moves an m2 cell by at most `ρ·Δ` cells (ρ its distance from
///    the pivot, in cells), and under the inverse pose an m1 cell at distance ρ' from the
///    candidate centre by at most `ρ'·Δ` (ρ' bounded from the block's position at θ_r plus
///    the half-diagonals of the block and of the translation box). Growing a window only
///    lowers its minimum, so the argument above holds unchanged.
///
/// The bound-validity test checks `bound ≤ min ψ over the box` on random boxes, rotation
/// intervals and block levels.
pub struct BoundContext {
    m1: PreparedMap,
    m2: PreparedMap,
    kind: DistanceKind,
    penalty: f64,
    /// Min pyramids of m1's (for m2 → m1) and m2's (for m1 → m2) distance maps, per class.
    pyr1: [MinPyramid; 2],
    pyr2: [MinPyramid; 2],
    /// Blocks per class per level B.
    blocks1: [Vec<Blocks>; 2],
    blocks2: [Vec<Blocks>; 2],
    /// Per m2 block (class, level): the largest distance of its cells from the pivot, cells.
    rho2: [Vec<Vec<f32>>; 2],
    /// Per m1 block (class, level): the half-diagonal of its cell-centre box, cells.
    half_diag1: [Vec<Vec<f32>>; 2],
    /// The pivot in m2's cell coordinates.
    pivot2: [f64; 2],
    /// The cap of per-cell distances off the other map's grid, cells: the truncation, or
    /// the unknown cap of an overlap-aware ψ.
    outside_cap: f32,
    /// Overlap-aware ψ: m2 cells off m1's grid count (fixed denominators both ways).
    count_outside: bool,
    /// The weights of the free and occupied terms ([`FastPsi::class_weights`]).
    weights: [f64; 2],
}

/// Block levels kept (blocks of up to 2^MAX_BLOCK cells a side).
pub(super) const MAX_BLOCK: u32 = 8;

impl BoundContext {
    /// Prepares the bounds of the pair (m2 moved into m1) with distance maps of `kind`;
    /// `pivot` is the rotation centre (metres, m2's frame) of the [`SearchSpace`](crate::search::SearchSpace).
    pub fn new(
        m1: &BeliefGrid,
        m2: &BeliefGrid,
        kind: DistanceKind,
        pivot: [f64; 2],
    ) -> Result<BoundContext, crate::metric::MetricError> {
        Self::truncated(m1, m2, kind, f32::INFINITY, pivot)
    }

    /// The bounds of `fast` (truncated or overlap-aware, see [`crate::metric::psi`]).
    pub fn of(fast: &FastPsi, pivot: [f64; 2]) -> BoundContext {
        Self::prepare(fast.clone(), pivot)
    }

    /// [`BoundContext::new`] for the truncated fast ψ (per-cell distances capped at `cap`
    /// cells): every per-cell bound is capped too, which keeps it below the capped value.
    pub fn truncated(
        m1: &BeliefGrid,
        m2: &BeliefGrid,
        kind: DistanceKind,
        cap: f32,
        pivot: [f64; 2],
    ) -> Result<BoundContext, crate::metric::MetricError> {
        Ok(Self::prepare(FastPsi::truncated(m1, m2, kind, cap)?, pivot))
    }

    fn prepare(fast: FastPsi, pivot: [f64; 2]) -> BoundContext {
        let (p1, p2) = (fast.map1().clone(), fast.map2().clone());
        let pyr = |p: &PreparedMap| {
            [
                MinPyramid::new(&p.classes[0].distance),
                MinPyramid::new(&p.classes[1].distance),
            ]
        };
        let blocks = |p: &PreparedMap| {
            [0, 1].map(|c| {
                (0..=MAX_BLOCK)
                    .map(|b| Blocks::of(p, c, b))
                    .collect::<Vec<_>>()
            })
        };
        let (blocks1, blocks2) = (blocks(&p1), blocks(&p2));
        let pivot2 = [
            (pivot[0] - p2.origin[0]) / p2.resolution,
            (pivot[1] - p2.origin[1]) / p2.resolution,
        ];
        let half_diag = |b: &[i32; 4]| ((b[1] - b[0]) as f64).hypot((b[3] - b[2]) as f64) * 0.5;
        let rho2 = [0, 1].map(|c| {
            blocks2[c]
                .iter()
                .map(|bl: &Blocks| {
                    bl.boxes
                        .iter()
                        .map(|b| {
                            let ci = (b[0] + b[1]) as f64 * 0.5 + 0.5;
                            let cj = (b[2] + b[3]) as f64 * 0.5 + 0.5;
                            ((ci - pivot2[0]).hypot(cj - pivot2[1]) + half_diag(b)) as f32
                        })
                        .collect()
                })
                .collect()
        });
        let half_diag1 = [0, 1].map(|c| {
            blocks1[c]
                .iter()
                .map(|bl: &Blocks| bl.boxes.iter().map(|b| half_diag(b) as f32).collect())
                .collect()
        });
        BoundContext {
            pyr1: pyr(&p1),
            pyr2: pyr(&p2),
            blocks1,
            blocks2,
            rho2,
            half_diag1,
            pivot2,
            penalty: fast.empty_class_penalty(),
            kind: fast.kind(),
            outside_cap: fast.unknown_cap().unwrap_or(fast.cap()),
            count_outside: fast.unknown_cap().is_some(),
            weights: fast.class_weights(),
            m1: p1,
            m2: p2,
        }
    }

    /// The landing windows of every block of level `b` at lattice rotation `k`.
    pub(super) fn rot_level(&self, lattice: &Lattice, k: usize, b: usize) -> RotLevel {
        let pose = lattice.pose(k, 0, 0);
        let t21 = CellTransform::new(&self.m2, &self.m1, &pose);
        let t12 = CellTransform::new(&self.m1, &self.m2, &pose.inverse());
        let hull = |t: &CellTransform, b: &[i32; 4]| {
            let ci = (b[0] + b[1]) as f64 * 0.5;
            let cj = (b[2] + b[3]) as f64 * 0.5;
            let (ex, ey) = ((b[1] - b[0]) as f64 * 0.5, (b[3] - b[2]) as f64 * 0.5);
            let u = t.apply(ci, cj);
            let (c, s) = (t.cos.abs(), t.sin.abs());
            [u[0], u[1], c * ex + s * ey, s * ex + c * ey]
        };
        let into1 = [0, 1].map(|c| {
            self.blocks2[c][b]
                .boxes
                .iter()
                .map(|bx| {
                    let h = hull(&t21, bx);
                    [
                        floor_to_i64(h[0] - h[2] - EPS) as i32,
                        floor_to_i64(h[0] + h[2] + EPS) as i32,
                        floor_to_i64(h[1] - h[3] - EPS) as i32,
                        floor_to_i64(h[1] + h[3] + EPS) as i32,
                    ]
                })
                .collect()
        });
        let into2 = [0, 1].map(|c| {
            self.blocks1[c][b]
                .boxes
                .iter()
                .map(|bx| hull(&t12, bx))
                .collect()
        });
        RotLevel { into1, into2 }
    }

    /// A lower bound of ψ over the translations `[a0, a1] × [b0, b1]` (inclusive lattice
    /// indices) and the rotations of `span`, from the landing data `lv[c]` of blocks of level
    /// `bl[c]` for class c. Stops early, returning a value ≥ `threshold` that is still a
    /// lower bound, once the bound reaches `threshold`.
    ///
    /// The m1 → m2 terms are computed first (their partial sums are lower bounds, so they
    /// can stop early); the full bound adds the four terms in the order [`FastPsi`] adds
    /// them, so that on a single pose it is ≤ ψ also in floating point.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn bound(
        &self,
        lv: [&RotLevel; 2],
        bl: [usize; 2],
        span: RotSpan,
        bx: [i64; 4],
        threshold: f64,
        scratch: &mut Vec<(f32, u32)>,
        terms: &mut u64,
    ) -> f64 {
        // Early stops compare with a relative margin far above rounding, so that a stop
        // proves the exact bound reaches the threshold.
        let stop = threshold + threshold.abs() * 1e-9;
        let w = self.weights;
        let mut t12 = [0.0f64; 2];
        for c in 0..2 {
            if w[c] == 0.0 {
                continue;
            }
            // The term must reach (stop − the other) / w for the weighted sum to stop.
            let need = (stop - w[0] * t12[0]) / w[c];
            let (v, done) = self.term12(c, lv[c], bl[c], span, bx, need, terms);
            t12[c] = v;
            if done || w[0] * t12[0] + w[1] * t12[1] >= stop {
                return w[0] * t12[0] + w[1] * t12[1];
            }
        }
        let mut t21 = [0.0f64; 2];
        for c in 0..2 {
            if w[c] != 0.0 {
                t21[c] = self.term21(c, lv[c], bl[c], span.delta, bx, scratch, terms);
            }
        }
        w[0] * t21[0] + w[1] * t21[1] + w[0] * t12[0] + w[1] * t12[1]
    }

    /// A lower bound of the capped distance at every integer position of the window
    /// `[x0, x1] × [y0, y1]` of a `w × h` grid whose distance map has min pyramid `pyr`,
    /// positions off the grid included (items 1 and 2 of the type docs): the minimum over the
    /// window clamped to the grid, plus the gap to the grid, at most the outside cap (which
    /// may be below the cap inside) wherever a position may lie off the grid.
    #[inline]
    fn window_bound(&self, pyr: &MinPyramid, win: [i64; 4], w: i64, h: i64) -> f32 {
        window_bound(pyr, self.kind, self.outside_cap, win, w, h)
    }

    /// Lower bound of the m2 → m1 term of class `c` (see the type docs, item 1).
    #[allow(clippy::too_many_arguments)]
    fn term21(
        &self,
        c: usize,
        lv: &RotLevel,
        blevel: usize,
        delta: f64,
        [a0, a1, b0, b1]: [i64; 4],
        scratch: &mut Vec<(f32, u32)>,
        terms: &mut u64,
    ) -> f64 {
        let (w1, h1) = (self.m1.width as i64, self.m1.height as i64);
        let mut total = 0.0f64;
        if self.m2.classes[c].count == 0 {
            return 0.0;
        }
        let windows = &lv.into1[c];
        let counts = &self.blocks2[c][blevel].counts;
        let rho = &self.rho2[c][blevel];
        *terms += windows.len() as u64;
        let grow = |i: usize| -> i64 {
            if delta > 0.0 {
                -floor_to_i64(-(rho[i] as f64 * delta + EPS))
            } else {
                0
            }
        };
        if self.m1.classes[c].count == 0 {
            let any_inside = windows.iter().enumerate().any(|(i, w)| {
                let e = grow(i);
                w[0] as i64 + a0 - e >= 0
                    && w[1] as i64 + a1 + e < w1
                    && w[2] as i64 + b0 - e >= 0
                    && w[3] as i64 + b1 + e < h1
            });
            if any_inside || self.count_outside {
                total += self.penalty;
            }
            return total;
        }
        let pyr = &self.pyr1[c];
        if self.count_outside {
            // Every m2 cell counts: a fixed denominator, off-grid cells by the extended
            // distance (as in item 2).
            let mut sum = 0.0f64;
            for (i, (w, &n)) in windows.iter().zip(counts).enumerate() {
                let e = grow(i);
                let (x0, x1) = (w[0] as i64 + a0 - e, w[1] as i64 + a1 + e);
                let (y0, y1) = (w[2] as i64 + b0 - e, w[3] as i64 + b1 + e);
                let l = self.window_bound(pyr, [x0, x1, y0, y1], w1, h1);
                sum += l as f64 * n as f64;
            }
            return sum / self.m2.classes[c].count as f64;
        }
        let (mut sum_a, mut n_a) = (0.0f64, 0u64);
        scratch.clear();
        for (i, (w, &n)) in windows.iter().zip(counts).enumerate() {
            let e = grow(i);
            let (x0, x1) = (w[0] as i64 + a0 - e, w[1] as i64 + a1 + e);
            let (y0, y1) = (w[2] as i64 + b0 - e, w[3] as i64 + b1 + e);
            if x1 < 0 || y1 < 0 || x0 >= w1 || y0 >= h1 {
                continue;
            }
            if x0 >= 0 && y0 >= 0 && x1 < w1 && y1 < h1 {
                sum_a += pyr.rect_min(x0, x1, y0, y1) as f64 * n as f64;
                n_a += n as u64;
            } else {
                let l = pyr.rect_min(x0.max(0), x1.min(w1 - 1), y0.max(0), y1.min(h1 - 1));
                scratch.push((l, n));
            }
        }
        total += min_mean(sum_a, n_a, scratch);
        total
    }

    /// Lower bound of the m1 → m2 term of class `c` (see the type docs, item 2); stops,
    /// returning `(partial, true)`, once the partial bound reaches `stop`.
    #[allow(clippy::too_many_arguments)]
    fn term12(
        &self,
        c: usize,
        lv: &RotLevel,
        blevel: usize,
        span: RotSpan,
        [a0, a1, b0, b1]: [i64; 4],
        stop: f64,
        terms: &mut u64,
    ) -> (f64, bool) {
        let (w2, h2) = (self.m2.width as i64, self.m2.height as i64);
        let (cs, sn, delta) = (span.cos, span.sin, span.delta);
        // −Rᵀ(a, b) = (−(c·a + s·b), s·a − c·b): its hull over the box's corners.
        let (am, bm) = ((a0 + a1) as f64 * 0.5, (b0 + b1) as f64 * 0.5);
        let (ea, eb) = ((a1 - a0) as f64 * 0.5, (b1 - b0) as f64 * 0.5);
        let ox = -(cs * am + sn * bm);
        let oy = sn * am - cs * bm;
        let hx = cs.abs() * ea + sn.abs() * eb;
        let hy = sn.abs() * ea + cs.abs() * eb;
        let box_half_diag = ea.hypot(eb);
        let p2 = self.pivot2;
        let n1 = self.m1.classes[c].count;
        if n1 == 0 {
            return (0.0, false);
        }
        if self.m2.classes[c].count == 0 {
            return (self.penalty, self.penalty >= stop);
        }
        let pyr = &self.pyr2[c];
        let boxes = &lv.into2[c];
        let counts = &self.blocks1[c][blevel].counts;
        let hd = &self.half_diag1[c][blevel];
        *terms += boxes.len() as u64;
        let n1 = n1 as f64;
        let mut sum = 0.0f64;
        for (chunk, start) in (0..boxes.len()).step_by(256).enumerate() {
            let end = (start + 256).min(boxes.len());
            for i in start..end {
                let v = &boxes[i];
                let (vx, vy) = (v[0] + ox, v[1] + oy);
                let e = if delta > 0.0 {
                    let (dx, dy) = (vx - p2[0], vy - p2[1]);
                    ((dx * dx + dy * dy).sqrt() + hd[i] as f64 + box_half_diag) * delta
                } else {
                    0.0
                };
                let (gx, gy) = (v[2] + hx + e + EPS, v[3] + hy + e + EPS);
                let x0 = floor_to_i64(vx - gx);
                let x1 = floor_to_i64(vx + gx);
                let y0 = floor_to_i64(vy - gy);
                let y1 = floor_to_i64(vy + gy);
                let l = self.window_bound(pyr, [x0, x1, y0, y1], w2, h2);
                sum += l as f64 * counts[i] as f64;
            }
            if chunk % 4 == 3 && sum / n1 >= stop {
                return (sum / n1, true);
            }
        }
        (sum / n1, false)
    }
}

/// The smallest mean of `A ∪ S` over all subsets S of the weighted values `p` (A given by its
/// sum and count); 0 when A is empty (S = ∅ is possible). Sorts `p`.
fn min_mean(sum_a: f64, n_a: u64, p: &mut [(f32, u32)]) -> f64 {
    if n_a == 0 {
        return 0.0;
    }
    let mut best = sum_a / n_a as f64;
    if p.is_empty() {
        return best;
    }
    p.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
    let (mut s, mut n) = (sum_a, n_a);
    for &(l, c) in p.iter() {
        s += l as f64 * c as f64;
        n += c as u64;
        best = best.min(s / n as f64);
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metric::Objective;
    use crate::search::SearchSpace;
    use crate::search::testing::{PSI_VARIANTS, rotated_views};
    use crate::synthetic::rooms;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn min_mean_is_the_minimum_over_subsets() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for _ in 0..300 {
            let n = rng.random_range(0..7usize);
            let p: Vec<(f32, u32)> = (0..n)
                .map(|_| (rng.random_range(0..20) as f32, rng.random_range(1..4u32)))
                .collect();
            let (sa, na) = (rng.random_range(0..60) as f64, rng.random_range(0..4u64));
            let mut brute = f64::INFINITY;
            for mask in 0..(1u32 << n) {
                let (mut s, mut c) = (sa, na);
                for (i, &(l, w)) in p.iter().enumerate() {
                    if mask & (1 << i) != 0 {
                        s += l as f64 * w as f64;
                        c += w as u64;
                    }
                }
                brute = brute.min(if c == 0 { 0.0 } else { s / c as f64 });
            }
            let mut q = p.clone();
            let got = min_mean(sa, na, &mut q);
            if na == 0 {
                assert_eq!(got, 0.0);
            } else {
                assert!((got - brute).abs() < 1e-12, "{got} vs {brute}");
            }
        }
    }

    /// For random boxes, rotations and block levels: bound ≤ min ψ over every pose of the box.
    #[test]
    fn bound_is_below_psi_everywhere_in_the_box() {
        let (m1, m2, _) = rotated_views(36, 4, [0.3, -0.4], 0.6);
        // Also a pair whose second map lacks a class, and a fully known pair.
        let free_only = BeliefGrid::from_cells(9, 7, 0.1, [0.3, -0.2], vec![255; 63]).unwrap();
        let cases = [
            (m1.clone(), m2.clone()),
            (m2.clone(), m1.clone()),
            (m1.clone(), free_only.clone()),
            (free_only, m1.clone()),
            (rooms(30, 26, 0.1, 8), rooms(24, 20, 0.1, 9)),
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let mut checked = 0;
        for (a, b) in &cases {
            let space = SearchSpace::for_maps(a, b);
            let lat = Lattice::new(&space, a, b);
            for (cap, unknown) in PSI_VARIANTS {
                let fast = FastPsi::build(a, b, DistanceKind::Euclidean, cap, unknown).unwrap();
                let ctx = BoundContext::of(&fast, space.pivot);
                let mut scratch = Vec::new();
                let mut terms = 0;
                for _ in 0..60 {
                    let k0 = rng.random_range(0..lat.ntheta);
                    let g = rng.random_range(0..4u32);
                    let k1 = (k0 + (1 << g) - 1).min(lat.ntheta - 1);
                    let kr = k0 + (k1 - k0).div_ceil(2);
                    let delta = (kr - k0).max(k1 - kr) as f64 * lat.dtheta;
                    let (sin, cos) = lat.theta(kr).sin_cos();
                    let s = 1usize << rng.random_range(0..(5 - g.min(2)));
                    let a0 = rng.random_range(0..lat.nx);
                    let b0 = rng.random_range(0..lat.ny);
                    let a1 = (a0 + s - 1).min(lat.nx - 1);
                    let b1 = (b0 + s - 1).min(lat.ny - 1);
                    let mut exact = f64::INFINITY;
                    for k in k0..=k1 {
                        for ai in a0..=a1 {
                            for bi in b0..=b1 {
                                exact = exact.min(fast.evaluate(&lat.pose(k, ai, bi)).psi);
                            }
                        }
                    }
                    for bl in [[0, 0], [1, 0], [0, 2], [3, 1]] {
                        let l0 = ctx.rot_level(&lat, kr, bl[0]);
                        let l1 = ctx.rot_level(&lat, kr, bl[1]);
                        let bound = ctx.bound(
                            [&l0, &l1],
                            bl,
                            RotSpan { cos, sin, delta },
                            [a0 as i64, a1 as i64, b0 as i64, b1 as i64],
                            f64::INFINITY,
                            &mut scratch,
                            &mut terms,
                        );
                        assert!(
                            bound <= exact,
                            "bound {bound} > ψ {exact}: rotations {k0}..={k1}, box {a0}..={a1} × {b0}..={b1}, blocks {bl:?}"
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert_eq!(checked, 5 * PSI_VARIANTS.len() * 60 * 4);
    }
}
