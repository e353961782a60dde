//! The raster walk of the fast ψ evaluator ([`super::FastPsi`]): runs of cells moved by a
//! pose in 32.32 fixed point, clipped to the target grid analytically, and summed from the
//! target's distance maps padded by a margin, so that cells landing just off the grid cost
//! a load like those inside it. Where the CPU has AVX2 the inner loop takes four cells at a
//! time by gathers (`metric::simd`); elsewhere, and for a run's last cells, it is scalar.
//!
//! The cells a walk visits, and the values it adds, are those of the straightforward walk
//! (a cell at a time, a bounds test each; `psi::fast::walk_runs`): the tests compare the two bit
//! for bit. Sums of f32 distances in f64 are exact, so the order of the additions and the
//! split into inside, margin and beyond do not change ψ. A cell's position is its row's cell 0
//! moved by the pose, then stepped along the row ([`run_start`]), so known runs and class runs
//! visit it at the same position, bit for bit.

use super::{CellTransform, Run};
use crate::metric::distance::DistanceMap;
use crate::metric::simd::{Lanes, Steps, gather_sum};

/// Fixed-point scale of the raster walk (and of the landing walks of the pooled bounds and of
/// the correlations' offset tables): 32 fractional bits.
pub(crate) const FIX: f64 = 4_294_967_296.0;

/// The fixed-point step along a row under `t`: `(cos θ, sin θ)` in 32.32.
#[inline(always)]
pub(crate) fn row_step(t: &CellTransform) -> [i64; 2] {
    [(t.cos * FIX) as i64, (t.sin * FIX) as i64]
}

/// Where each cell of `runs` lands under `t`, in 32.32 fixed point, as the raster walk puts it
/// ([`run_start`], then [`row_step`]s): `visit(position)` per cell, in run order. The
/// straightforward walk: no clipping, no lookups.
#[inline]
pub(crate) fn for_each_position(runs: &[Run], t: &CellTransform, mut visit: impl FnMut([i64; 2])) {
    let step = row_step(t);
    for run in runs {
        let mut u = run_start(run, t, step);
        for _ in 0..run.len {
            visit(u);
            u[0] += step[0];
            u[1] += step[1];
        }
    }
}

/// Where the first cell of `run` lands under `t`, in 32.32 fixed point: its row's cell 0
/// moved by the float transform, then `i0` fixed-point `step`s along the row (saturating:
/// far-off poses stay far off). Every cell of a row lands where the row's walk from cell 0
/// puts it, however the row is split into runs (known runs and class runs visit a cell at
/// the same position, so ψ does not depend on which runs a walk takes).
#[inline(always)]
pub(super) fn run_start(run: &Run, t: &CellTransform, step: [i64; 2]) -> [i64; 2] {
    let u = t.apply(0.0, run.j as f64);
    let along = |axis: usize| (run.i0 as i64).saturating_mul(step[axis]);
    [
        floor_to_i64(u[0] * FIX).saturating_add(along(0)),
        floor_to_i64(u[1] * FIX).saturating_add(along(1)),
    ]
}

/// The margin of a target whose distances are not capped: cells landing within it are
/// looked up, cells beyond it computed one by one ([`DistanceMap::get_extended`]).
const UNCAPPED_PAD: usize = 64;

/// `v.floor() as i64` (saturating, NaN → 0) without the call to libm's `floor` that the
/// baseline x86-64 target makes of `f64::floor`.
#[inline(always)]
pub(crate) fn floor_to_i64(v: f64) -> i64 {
    let t = v as i64;
    t.saturating_sub(i64::from(t as f64 > v))
}

/// `⌊a / b⌋` for `b > 0`.
#[inline]
fn floor_div<T: Copy + DivEuclid>(a: T, b: T) -> T {
    a.div_euclid_(b)
}

/// `⌈a / b⌉` for `b > 0`.
#[inline]
fn ceil_div<T: Copy + DivEuclid>(a: T, b: T) -> T {
    a.neg_().div_euclid_(b).neg_()
}

/// Euclidean division and negation of the integers [`axis_steps`] works in.
trait DivEuclid {
    fn div_euclid_(self, b: Self) -> Self;
    fn neg_(self) -> Self;
}

impl DivEuclid for i64 {
    fn div_euclid_(self, b: i64) -> i64 {
        self.div_euclid(b)
    }
    fn neg_(self) -> i64 {
        -self
    }
}

impl DivEuclid for i128 {
    fn div_euclid_(self, b: i128) -> i128 {
        self.div_euclid(b)
    }
    fn neg_(self) -> i128 {
        -self
    }
}

/// The steps `k` (an interval, as the walk is affine) at which `u0 + k·s` lies in
/// `[0, size · 2³²)`, i.e. lands in cell `0..size` of one axis; clamped to `[0, len]`.
/// In i64 when no intermediate can overflow (positions within 2⁶¹, grids below 2²⁸ cells:
/// every walk of maps that fit in memory), else in i128 (far-off poses); the same result.
fn axis_steps(u0: i64, s: i64, len: i64, size: usize) -> (i64, i64) {
    const SAFE: i64 = 1 << 61;
    if (-SAFE..SAFE).contains(&u0) && size < 1 << 28 {
        let top = ((size as i64) << 32) - 1;
        let (lo, hi) = match s.signum() {
            0 if (0..=top).contains(&u0) => (0, len),
            0 => (0, 0),
            1 => (ceil_div(-u0, s), floor_div(top - u0, s) + 1),
            _ => (ceil_div(u0 - top, -s), floor_div(u0, -s) + 1),
        };
        return (lo.clamp(0, len), hi.clamp(0, len));
    }
    axis_steps_wide(u0, s, len, size)
}

/// [`axis_steps`] in i128, where nothing can overflow.
fn axis_steps_wide(u0: i64, s: i64, len: i64, size: usize) -> (i64, i64) {
    let (u0, s, top) = (u0 as i128, s as i128, ((size as i128) << 32) - 1);
    let (lo, hi) = match s.signum() {
        0 if (0..=top).contains(&u0) => (0, len as i128),
        0 => (0, 0),
        1 => (ceil_div(-u0, s), floor_div(top - u0, s) + 1),
        _ => (ceil_div(u0 - top, -s), floor_div(u0, -s) + 1),
    };
    let clamp = |k: i128| k.clamp(0, len as i128) as i64;
    (clamp(lo), clamp(hi))
}

/// What a walk adds for the cells of one map landing in another: that map's distance maps
/// (both classes) and, for map 1, the ω codes, all padded by `pad`
/// cells on every side. Index of cell `(i, j)`, `-pad ≤ i < w + pad`: `(j + pad)·W + i + pad`
/// with `W = w + 2·pad`, plus `n = W·H` for the occupied class.
#[derive(Debug, Clone)]
pub(super) struct Target {
    /// Margin, cells; 0 when cells landing off the grid are dropped.
    pad: usize,
    /// Padded size.
    width: usize,
    height: usize,
    /// `distances[c·n + t]`: the distance from padded cell `t` to the map's class `c`; in
    /// the margin the extended distance. The distance maps' f32 values as f64: the inner
    /// loop adds straight from memory (measured: converting per cell costs more than the
    /// cache the f64 take). Infinite values (a class the map lacks) are stored as 0: such a
    /// class's term is the empty-class value whatever the sum, and the other class's sum
    /// stays finite.
    distances: Vec<f64>,
    /// `codes[c·n + t]`, map 1 only (else empty): `known | agree << 16` for a cell of
    /// class c landing on padded cell t (known: the map knows t; agree: of c's sign
    /// there), 0 in the margin; so that ω costs one load and one addition per cell.
    codes: Vec<u32>,
    /// Per class, what a cell landing beyond the margin costs when that is one value (the
    /// map's outside cap, when the margin is at least that cap), else `None` (computed per
    /// cell).
    beyond: [Option<f64>; 2],
    /// Whether the walks into this target gather four cells at a time (AVX2, see
    /// `metric::simd`): set where the CPU has it.
    pub(super) simd: bool,
}

impl Target {
    /// The target of walks into a map with distance maps `maps` (free, occupied) and cell
    /// signs `signs` (1 free, -1 occupied, 0 unknown; for ω, `None` if not needed); cells
    /// landing off the grid count (`count_outside`) or are dropped.
    pub(super) fn new(
        maps: [&DistanceMap; 2],
        signs: Option<&[i8]>,
        count_outside: bool,
    ) -> Target {
        let (w, h) = (maps[0].width(), maps[0].height());
        let outside_cap = maps[0].outside_cap().max(maps[1].outside_cap());
        let pad = match (count_outside, outside_cap.is_finite()) {
            (false, _) => 0,
            (true, true) => (outside_cap.ceil() as usize).min(UNCAPPED_PAD),
            (true, false) => UNCAPPED_PAD,
        };
        let (width, height) = (w + 2 * pad, h + 2 * pad);
        // Padded cell t is column t % width and row t / width, both shifted by the margin:
        // filled row by row.
        let padded = |j: usize| j as i64 - pad as i64;
        let mut distances = Vec::with_capacity(2 * width * height);
        for map in maps {
            for j in 0..height {
                let row = padded(j);
                distances.extend((0..width).map(|i| {
                    let v = map.get_extended(padded(i), row);
                    if v.is_finite() { v as f64 } else { 0.0 }
                }));
            }
        }
        let mut codes = Vec::new();
        if let Some(signs) = signs {
            for sign in [1i8, -1] {
                let code = |s: i8| u32::from(s != 0) | (u32::from(s == sign) << 16);
                codes.reserve(width * height);
                for j in 0..height {
                    let row = padded(j);
                    if !(0..h as i64).contains(&row) {
                        codes.extend(std::iter::repeat_n(0, width));
                        continue;
                    }
                    let inside = &signs[row as usize * w..(row as usize + 1) * w];
                    codes.extend(std::iter::repeat_n(0, pad));
                    codes.extend(inside.iter().map(|&s| code(s)));
                    codes.extend(std::iter::repeat_n(0, pad));
                }
            }
        }
        // Beyond the margin a cell is more than `pad` cells off the grid, so its extended
        // distance is more than `pad`: if `pad` reaches the cap, it is the cap.
        let beyond = maps.map(|m| {
            let cap = m.outside_cap();
            (cap.is_finite() && pad as f32 >= cap).then_some(cap as f64)
        });
        Target {
            simd: crate::metric::simd::available(),
            pad,
            width,
            height,
            distances,
            codes,
            beyond,
        }
    }

    /// Class `c`'s distances (padded).
    #[inline]
    pub(super) fn distances(&self, c: usize) -> &[f64] {
        let n = self.cells();
        &self.distances[c * n..(c + 1) * n]
    }

    /// Class `c`'s ω codes (padded; empty unless the target is map 1).
    #[inline]
    pub(super) fn codes(&self, c: usize) -> &[u32] {
        let n = self.cells();
        self.codes.get(c * n..(c + 1) * n).unwrap_or(&[])
    }

    /// The number of cells of the padded grid, `n`: the offset of class 1's entries.
    #[inline]
    pub(super) fn cells(&self) -> usize {
        self.width * self.height
    }

    /// The walk of `run` moved by `t` (fixed-point step `step`) into this target.
    #[inline]
    pub(super) fn walk(&self, run: &Run, t: &CellTransform, step: [i64; 2]) -> RunWalk {
        RunWalk::new(run, t, step, self)
    }

    /// The sum of what the steps of `walk` beyond the margin cost for a cell of class `c`
    /// (`dmap` its distance map), if they are counted.
    #[inline]
    pub(super) fn beyond_sum(
        &self,
        walk: &RunWalk,
        step: [i64; 2],
        c: usize,
        dmap: &DistanceMap,
    ) -> f64 {
        let (lo, hi) = walk.inside;
        let n = walk.len - (hi - lo);
        if n == 0 {
            return 0.0;
        }
        if let Some(cost) = self.beyond[c] {
            return cost * n as f64;
        }
        let mut sum = 0.0f64;
        for k in (0..lo).chain(hi..walk.len) {
            let (i, j) = walk.cell(k, step);
            sum += dmap.get_extended(i, j) as f64;
        }
        sum
    }

    /// What a cell of class `c` landing beyond the margin at step `k` of `walk` costs.
    #[inline]
    pub(super) fn beyond_one(
        &self,
        walk: &RunWalk,
        step: [i64; 2],
        k: i64,
        c: usize,
        dmap: &DistanceMap,
    ) -> f64 {
        match self.beyond[c] {
            Some(cost) => cost,
            None => {
                let (i, j) = walk.cell(k, step);
                dmap.get_extended(i, j) as f64
            }
        }
    }

    /// The padded grid's width (the row stride of [`Target::distances`]).
    #[inline]
    pub(super) fn stride(&self) -> usize {
        self.width
    }
}

/// The fixed-point walk of one run into a [`Target`]: step `k` lands in the cell
/// `((ux + k·sx) >> 32, (uy + k·sy) >> 32)` of the target grid, exactly as the walk by
/// repeated addition visits it, and steps `inside.0..inside.1` land inside the padded grid
/// (at padded coordinates `(px + k·sx, py + k·sy)`).
#[derive(Debug, Clone, Copy)]
pub(super) struct RunWalk {
    ux: i64,
    uy: i64,
    /// `(ux, uy)` in the padded grid's coordinates.
    px: i64,
    py: i64,
    /// Number of cells of the run.
    pub(super) len: i64,
    /// Steps landing inside the padded grid (empty when `inside.0 == inside.1`).
    pub(super) inside: (i64, i64),
}

impl RunWalk {
    #[inline(always)]
    fn new(run: &Run, t: &CellTransform, step: [i64; 2], target: &Target) -> RunWalk {
        let [ux, uy] = run_start(run, t, step);
        // Far-off poses saturate, and stay far off.
        let shift = (target.pad as i64) << 32;
        let (px, py) = (ux.saturating_add(shift), uy.saturating_add(shift));
        let len = run.len as i64;
        let (w, h) = (target.width, target.height);
        // The walk is monotone along each axis: if the first and the last cell are inside,
        // every cell is (the common case, decided without divisions).
        // (Checked: far-off poses must not wrap into the grid.)
        let (wx, hy) = ((w as i64) << 32, (h as i64) << 32);
        let last = |u: i64, s: i64| (len - 1).checked_mul(s).and_then(|d| u.checked_add(d));
        let within = |u: Option<i64>, top: i64| u.is_some_and(|u| (0..top).contains(&u));
        let mut walk = RunWalk {
            ux,
            uy,
            px,
            py,
            len,
            inside: (0, len),
        };
        if !(within(Some(px), wx)
            && within(last(px, step[0]), wx)
            && within(Some(py), hy)
            && within(last(py, step[1]), hy))
        {
            walk.clip(step, w, h);
        }
        walk
    }

    /// Clips `inside` to the steps landing inside the `w × h` padded grid, and checks the
    /// result ([`RunWalk::check_inside`]): the walks that leave the grid, out of line.
    #[inline(never)]
    fn clip(&mut self, step: [i64; 2], w: usize, h: usize) {
        let (ax, bx) = axis_steps(self.px, step[0], self.len, w);
        let (ay, by) = axis_steps(self.py, step[1], self.len, h);
        let (lo, hi) = (ax.max(ay), bx.min(by));
        self.inside = if lo < hi { (lo, hi) } else { (0, 0) };
        self.check_inside(step, w, h);
    }

    /// Checks (in release builds too; every walk is checked when made: by the test that
    /// takes the fast path, else here) that the first and the last of steps `inside` land
    /// inside the `w × h` padded grid. Both coordinates are
    /// affine in the step, so then every step between lands inside: what makes the
    /// unchecked loads of [`sum_inside`] and [`sum_inside_known`] sound whatever the
    /// clipping computed.
    #[inline]
    fn check_inside(&self, step: [i64; 2], w: usize, h: usize) {
        let (lo, hi) = self.inside;
        if lo < hi {
            let (wx, hy) = ((w as i64) << 32, (h as i64) << 32);
            let ok = |k: i64| {
                let x = self.px.wrapping_add(k.wrapping_mul(step[0]));
                let y = self.py.wrapping_add(k.wrapping_mul(step[1]));
                (0..wx).contains(&x) && (0..hy).contains(&y)
            };
            assert!(ok(lo) && ok(hi - 1), "a clipped run leaves the grid");
        }
    }

    /// True if every step lands inside the padded grid.
    #[inline]
    pub(super) fn all_inside(&self) -> bool {
        self.inside == (0, self.len)
    }

    /// The target cell of step `k` (unpadded coordinates), possibly outside the grid.
    #[inline]
    pub(super) fn cell(&self, k: i64, step: [i64; 2]) -> (i64, i64) {
        (
            self.ux.wrapping_add(k.wrapping_mul(step[0])) >> 32,
            self.uy.wrapping_add(k.wrapping_mul(step[1])) >> 32,
        )
    }

    /// The padded coordinates of the first step inside.
    #[inline]
    fn first_inside(&self, step: [i64; 2]) -> (i64, i64) {
        let lo = self.inside.0;
        (self.px + lo * step[0], self.py + lo * step[1])
    }
}

/// Four f64 partial sums of f32 distances, so that the additions of consecutive cells do not
/// wait on each other. Sums of f32 distances in f64 are exact (a property that bounds on ψ
/// built from such sums can rely on), so the order of the additions does not change ψ.
#[derive(Default)]
pub(super) struct Sum4([f64; 4]);

impl Sum4 {
    /// The sum of the four.
    #[inline]
    pub(super) fn total(&self) -> f64 {
        (self.0[0] + self.0[1]) + (self.0[2] + self.0[3])
    }
}

/// The ω counts of a walk: (agree, overlap).
pub(super) type OmegaCounts = (usize, usize);

/// Adds the distances `dist` (one class's padded distances of the target, row stride `w`)
/// of steps `walk.inside` to `acc`; with `OMEGA`, also the ω codes `codes` (the same
/// class's) of those cells to `counts`. With `simd`, four cells at a time by AVX2 gathers.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn sum_inside<const OMEGA: bool>(
    walk: &RunWalk,
    step: [i64; 2],
    (dist, codes): (&[f64], &[u32]),
    w: usize,
    simd: bool,
    acc: &mut Sum4,
    counts: &mut OmegaCounts,
) {
    assert!(!OMEGA || codes.len() == dist.len());
    let (lo, hi) = walk.inside;
    let (mut ux, mut uy) = walk.first_inside(step);
    // Inside the grid 0 ≤ ux, uy, so the shifts are the cell indices.
    let at = |ux: i64, uy: i64| (uy >> 32) as usize * w + (ux >> 32) as usize;
    let mut left = (hi - lo) as usize;
    // In chunks of fewer than 2¹⁶ cells, so that the halves of the summed codes do not mix.
    while left > 0 {
        let mut n = left.min(0xfffc);
        left -= n;
        let mut code = 0u32;
        if simd {
            let lanes = Lanes {
                all: &mut acc.0,
                occupied: &mut [0.0; 4],
                code: &mut code,
            };
            let walk = Steps {
                start: [ux, uy],
                step,
            };
            // SAFETY: `simd` is only set where AVX2 is available (`Target::new`); the
            // steps are inside the padded grid (`RunWalk::check_inside`), of which `dist`
            // and `codes` hold every cell; no class is read.
            let done = unsafe {
                gather_sum::<OMEGA, false>(walk, n, (w, 0), (dist, codes), (&[], &[]), lanes)
            };
            ux += done as i64 * step[0];
            uy += done as i64 * step[1];
            n -= done;
        }
        let [a0, a1, a2, a3] = &mut acc.0;
        // SAFETY: every walk is checked when made (`RunWalk::check_inside`), so every cell
        // visited is inside the padded grid, of which `dist` and `codes` hold every cell.
        let mut visit = |t: usize, acc: &mut f64| unsafe {
            *acc += *dist.get_unchecked(t);
            if OMEGA {
                code += *codes.get_unchecked(t);
            }
        };
        for _ in 0..n / 4 {
            visit(at(ux, uy), a0);
            visit(at(ux + step[0], uy + step[1]), a1);
            visit(at(ux + 2 * step[0], uy + 2 * step[1]), a2);
            visit(at(ux + 3 * step[0], uy + 3 * step[1]), a3);
            ux += 4 * step[0];
            uy += 4 * step[1];
        }
        for _ in 0..n % 4 {
            visit(at(ux, uy), a0);
            ux += step[0];
            uy += step[1];
        }
        counts.0 += (code >> 16) as usize;
        counts.1 += (code & 0xffff) as usize;
    }
}

/// [`sum_inside`] for a run of known cells of both classes: step `inside.0 + k` is a cell
/// of class `class[k]` (0 free, 1 occupied; `mask[k]` the same as 0.0 / 1.0), looked up in
/// the target's distances and codes of that class (class 1's entries after class 0's).
/// Every distance is added to `all`, the occupied cells' to `occupied` too (the free sum
/// is the difference, exact as both are).
#[inline(always)]
pub(super) fn sum_inside_known<const OMEGA: bool>(
    walk: &RunWalk,
    step: [i64; 2],
    target: &Target,
    (class, mask): (&[u8], &[f64]),
    (all, occupied): (&mut Sum4, &mut Sum4),
    counts: &mut OmegaCounts,
) {
    let (lo, hi) = walk.inside;
    assert!(class.len() == (hi - lo) as usize && mask.len() == class.len());
    let (dist, codes) = (&target.distances[..], &target.codes[..]);
    let (w, n) = (target.width, target.cells());
    assert!(dist.len() == 2 * n && (!OMEGA || codes.len() == dist.len()));
    let (mut ux, mut uy) = walk.first_inside(step);
    // Inside the grid 0 ≤ ux, uy, so the shifts are the cell indices.
    let at = |ux: i64, uy: i64| (uy >> 32) as usize * w + (ux >> 32) as usize;
    // In chunks of fewer than 2¹⁶ cells, so that the halves of the summed codes do not mix.
    for (class, mask) in class.chunks(0xfffc).zip(mask.chunks(0xfffc)) {
        let mut code = 0u32;
        let mut done = 0;
        if target.simd {
            let lanes = Lanes {
                all: &mut all.0,
                occupied: &mut occupied.0,
                code: &mut code,
            };
            let walk = Steps {
                start: [ux, uy],
                step,
            };
            // SAFETY: `simd` is only set where AVX2 is available (`Target::new`); the
            // steps are inside the padded grid (`RunWalk::check_inside`), of which `dist`
            // and `codes` hold every cell for both classes; `class` and `mask` have an
            // entry per step, each class 0 or 1 (and the kernel masks it so).
            done = unsafe {
                gather_sum::<OMEGA, true>(
                    walk,
                    class.len(),
                    (w, n),
                    (dist, codes),
                    (class, mask),
                    lanes,
                )
            };
            ux += done as i64 * step[0];
            uy += done as i64 * step[1];
        }
        let (class, mask) = (&class[done..], &mask[done..]);
        // SAFETY: every walk is checked when made (`RunWalk::check_inside`), so every cell
        // t visited is inside the padded grid, and `dist` and `codes` hold every cell for
        // each class; the mask keeps the class offset at 0 or n.
        let mut visit = |t: usize, c: u8, m: f64, lane: usize| unsafe {
            let k = t + (n & usize::from(c & 1).wrapping_neg());
            let v = *dist.get_unchecked(k);
            all.0[lane] += v;
            occupied.0[lane] += v * m;
            if OMEGA {
                code += *codes.get_unchecked(k);
            }
        };
        let (cs, ms) = (class.chunks_exact(4), mask.chunks_exact(4));
        let (c_rest, m_rest) = (cs.remainder(), ms.remainder());
        for (c, m) in cs.zip(ms) {
            for lane in 0..4 {
                let l = lane as i64;
                visit(
                    at(ux + l * step[0], uy + l * step[1]),
                    c[lane],
                    m[lane],
                    lane,
                );
            }
            ux += 4 * step[0];
            uy += 4 * step[1];
        }
        for (&c, &m) in c_rest.iter().zip(m_rest) {
            visit(at(ux, uy), c, m, 0);
            ux += step[0];
            uy += step[1];
        }
        counts.0 += (code >> 16) as usize;
        counts.1 += (code & 0xffff) as usize;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The i64 fast path of `axis_steps` against the i128 computation it shortcuts.
    #[test]
    fn axis_steps_in_i64_equals_axis_steps_in_i128() {
        let reference = axis_steps_wide;
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let fix = 1i64 << 32;
        for _ in 0..200_000 {
            let size = (next() % 500) as usize + 1;
            let len = (next() % 700) as i64;
            let u0 = (next() % 2000) as i64 * fix / 2 - 500 * fix + (next() % 1000) as i64;
            let s = (next() % (2 * fix as u64 + 1)) as i64 - fix;
            assert_eq!(
                axis_steps(u0, s, len, size),
                reference(u0, s, len, size),
                "{u0} {s} {len} {size}"
            );
        }
        for u0 in [i64::MIN, i64::MAX, -(1 << 61), (1 << 61) - 1, 1 << 61] {
            for s in [-fix, -1, 0, 1, fix] {
                assert_eq!(axis_steps(u0, s, 300, 200), reference(u0, s, 300, 200));
            }
        }
    }

    #[test]
    fn floor_to_i64_is_floor_then_a_saturating_cast() {
        let mut values = vec![
            0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 2.5e9, -2.5e9, 1e300, -1e300,
        ];
        values.extend([f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 9.3e18, -9.3e18]);
        values.extend([4_294_967_296.0 * 123.75, -4_294_967_296.0 * 0.25, -1e-300]);
        for v in values {
            assert_eq!(floor_to_i64(v), v.floor() as i64, "{v}");
        }
    }
}
