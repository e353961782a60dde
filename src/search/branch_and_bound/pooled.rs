//! Lower bounds of the overlap-aware ψ over boxes of lattice translations at one rotation,
//! eight boxes at a time, from min-pooled distance tables (beyond the paper): what the exact
//! branch-and-bound bounds with when the objective is the merge's ψ (overlap-aware, capped).
//!
//! At lattice rotation `k` a *box* of level `L` is the `s × s` translations
//! `[s·i, s·i + s) × [s·j, s·j + s)` (`s = 2^L`; boxes at the lattice's edge may reach past
//! it, which only lowers their bound). An overlap-aware [`FastPsi`] is a weighted sum of four
//! class terms with fixed denominators (every known cell of each map counts), each a sum of
//! per-cell distances looked up in the other map's distance map (off its grid: the distance
//! to the grid plus the edge value, at most the unknown cap: a [`ClampedTable`]). A sum of
//! per-cell minima over the box bounds such a sum below; so does a sum of minima over larger
//! windows, and cells grouped into `g × g` blocks (`g = 2^G ≤ s`, per class and level) can
//! share one window: a block's count times the minimum over a window holding every cell its
//! cells land in, anywhere in the box.
//!
//! - **Map 2 → map 1.** At translation `(a, b)` an m2 cell lands in m1 cell `e + (a, b)`,
//!   `e` its landing cell at `(0, 0)`. Cells are grouped by `⌊e / g⌋ = E`; over box `(i, j)`
//!   a group lands in `g·E + s·(i, j) + [0, g + s − 1)²`, so its term is its count times
//!   `P[g·E + s·(i, j)]`, `P` m1's table min-pooled over `(g + s − 1)`-wide windows:
//!   a lookup at a fixed offset per box.
//! - **Map 1 → map 2.** At `(a, b)` an m1 cell lands at `p + o(a, b)` in map 2, `p` its
//!   position at `(0, 0)` and `o(a, b) = −Rᵀ(a, b)` (the inverse pose). Over box `(i, j)`,
//!   `o` lies in an axis-aligned hull `[o_lo, o_hi]` of width `(s − 1)(|cos θ| + |sin θ|)`
//!   per axis; with `e = ⌊p⌋` grouped by `⌊e / g⌋ = E`, every landing cell lies in
//!   `g·E + ⌊o_lo − ε⌋ + [0, W)²` with `W = g + 1 + ⌈(s − 1)(|cos θ| + |sin θ|) + 2ε⌉`
//!   (because `⌊e + f + o⌋ ≥ e + ⌊o⌋` and `≤ e + ⌊o⌋ + 1` for `f ∈ [0, 1)`), so its term
//!   is its count times `Q_W[g·E + ⌊o_lo(i, j) − ε⌋]`, `Q_W` m2's table min-pooled over
//!   `W`-wide windows: again one lookup per group, at an offset per box.
//!
//! Both are `Σ_groups count · table[index(group) + offset(box)]`: for eight boxes the same
//! group indices with eight offsets (`accumulate`), in f32.
//!
//! **Stored origins.** A table stores only the origins its lookups can ask for, or a coarser
//! grid of them: map 1's tables every `g`-th origin (`g·E + s·(i, j)` is a multiple of `g`:
//! nothing lost), map 2's every `q`-th (`q = g / 2`, [`SAMPLE12_FINER`]) with the offset
//! `⌊o_lo − ε⌋` rounded down to a multiple of `q` and `W` widened by `q − 1` (a window that
//! still holds every landing cell: slightly looser bounds from a table `q²` times smaller).
//! Where blocks side by side are neighbouring entries (rows interleaved by the block side),
//! runs of blocks in a row are summed by one load each ([`Groups::rows`]).
//!
//! **Rounding.** [`FastPsi`] finds landing cells by a fixed-point walk from each pose, whose
//! positions can differ from the landing positions here (the same walk at translation
//! `(0, 0)`, [`for_each_position`]) where a position falls within rounding of a cell edge: m2 cells within `EPS` (10⁻³ cells) of an edge are put in
//! *wide* groups, whose windows are one cell larger, and the m1 → m2 hulls are widened by
//! `EPS`. The tables hold their minima rounded down to
//! 8-bit fixed point (a power-of-two step, 2⁻⁵ cells for distances capped at 6), which only
//! lowers the bounds, by at most that step per cell. An f32 sum of `n` non-negative products is
//! within a relative `(n + 1)·2⁻²⁴` of the exact sum; every bound is lowered by
//! `(n + 2)·2⁻²³` of itself ([`RotationLevel::bounds`]), so it never exceeds the ψ [`FastPsi`]
//! computes at any pose of its box.
use crate::metric::psi::walk::for_each_position;
use crate::metric::psi::{CellTransform, PreparedMap};
use crate::metric::{FIX, FastPsi, floor_to_i64};

use super::EPS;
use crate::search::clamped::ClampedTable;
use crate::search::lattice::Lattice;
use rayon::prelude::*;

/// Boxes bounded together: the lanes of one gather.
pub const LANES: usize = 8;

/// A pooled table's entry: 8-bit fixed point, a step of 2⁻⁵ cells for distances capped at 6
/// (a larger cap, a coarser step: looser bounds, the same optimum). Measured (`MAPS=a.yaml,b.yaml
/// bnb_profile`, 2026-12-18, tables storing every origin) against 16-bit entries (step 2⁻¹³):
/// on the development set's E5 building pair at 0.05 m tables of 0.70 against 1.4 GB and
/// 0.03 % more block terms, on the Carpin robot0–robot1 pair 63 against 126 MB and 0.007 %
/// more terms.
type Entry = u8;

/// Entries after a table's last one: a 32-bit gather at the last entry reads these, and so
/// does a 64-bit load of a row of blocks ([`Groups::rows`]) that starts at it.
const PADDING: usize = 7;

/// Window widths of map 2's tables per level and class (the m1 → m2 windows grow with
/// `|cos θ| + |sin θ|`; each rotation reads the narrowest table wide enough): the axis-aligned
/// width and the 45° one. Measured (`bnb_profile`): four widths instead of two cut the
/// built-in pair's evaluations from 452 to 381 at the same time, and cost 30 % more memory
/// (125 against 96 MB; real pair 374 against 288 MB).
const WIDTHS12: usize = 2;

/// Map 2's tables of blocks of side `g` store every `g / 2^SAMPLE12_FINER`-th origin
/// (`q`): the m1 → m2 offsets of a box are rounded down to a multiple of `q` and the windows
/// widened by `q − 1`, slightly looser bounds for tables `q²` times smaller, which the
/// lookups of eight boxes at scattered offsets read from cache rather than memory. Measured
/// (`MAPS=a.yaml,b.yaml bnb_profile` on the E5 building pair, 2026-12-18, one stage per box
/// side): all tables 364 MB against 704 MB with every origin stored; the search 60.5 s against
/// 64 s with `q = g` (0: coarser, looser).
const SAMPLE12_FINER: u32 = 1;

/// One level of the pooled bounds: box side `2^level`, and the block side exponent per class (free,
/// occupied), at most `level`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LevelShape {
    /// Box side exponent.
    pub level: u32,
    /// Block side exponent per class.
    pub group: [u32; 2],
}

/// A min-pooled table over a rectangle of window origins: `values[y·width + x]·step` is the
/// minimum of a [`ClampedTable`] over the `w × w` window with lower-left cell `lo + (x, y)`,
/// rounded down to a multiple of `step` (a power of two: 8-bit fixed point, a quarter of the
/// memory of f32; rounding down keeps every bound a lower bound). [`PADDING`] entries pad the
/// end, so that a 32-bit load at any entry stays inside.
///
/// A row is stored *interleaved* by a `stride` (1: plain): origin column `x` (from `lo`) sits
/// at `(x mod stride)·columns + ⌊x / stride⌋` of its row, so origins `stride` apart are
/// neighbours in memory. Map 1's tables of a level of box side `s` are interleaved by `s`:
/// eight boxes side by side in a row then read eight neighbouring entries, one load instead
/// of a gather (`accumulate_avx2`).
#[derive(Debug, Clone)]
struct Pooled {
    values: Vec<Entry>,
    step: f32,
    lo: [i64; 2],
    /// Origins stored along x and y (every `2^sample_shift`-th).
    dims: [i64; 2],
    /// Only the origins `lo + 2^sample_shift · (x, y)` are stored (0: every origin).
    sample_shift: u32,
    /// Stored columns are interleaved by `2^stride_shift` (0: plain rows).
    stride_shift: u32,
    /// `⌈dims[0] / stride⌉`: entries per residue class of a row.
    columns: i64,
    /// Entries per stored row: `stride · columns`.
    row: i64,
}

impl LevelShape {
    /// Boxes of side `2^level`, blocks of side `2^free` (free cells) and `2^occupied`.
    pub const fn new(level: u32, free: u32, occupied: u32) -> LevelShape {
        LevelShape {
            level,
            group: [free, occupied],
        }
    }
}

/// What a [`Pooled`] table covers and how it is stored: windows `w` wide, origins `[lo, hi]`
/// (inclusive) of which every `sample`-th along each axis is stored (1: all), rows
/// interleaved so that stored origins `stride` cells apart are neighbours (`stride` and
/// `sample` powers of two, `stride` a multiple of `sample`; `stride = sample`: plain rows).
#[derive(Debug, Clone, Copy)]
struct TableLayout {
    w: i64,
    lo: [i64; 2],
    hi: [i64; 2],
    stride: i64,
    sample: i64,
}

impl Pooled {
    /// The table of `base` laid out as `layout`: separable, each pass by [`sliding_min`] (rows
    /// in f32, then, rounded down to fixed point, which commutes with the minimum, whole rows
    /// at a time along y).
    fn new(base: &ClampedTable<f32>, layout: TableLayout) -> Pooled {
        let (stride, sample) = (layout.stride, layout.sample);
        let power = |n: i64| n > 0 && (n & (n - 1)) == 0;
        assert!(
            power(stride) && power(sample) && stride >= sample,
            "stride {stride}, sample {sample}"
        );
        #[cfg(target_arch = "x86_64")]
        if crate::metric::simd_enabled() && std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, the only requirement of `new_avx2`.
            return unsafe { Pooled::new_avx2(base, layout) };
        }
        Pooled::new_body(base, layout)
    }

    /// [`Pooled::new_body`] compiled for AVX2 (the same minima and roundings, element by
    /// element, so the same table).
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn new_avx2(base: &ClampedTable<f32>, layout: TableLayout) -> Pooled {
        Pooled::new_body(base, layout)
    }

    /// The body of [`Pooled::new`].
    #[inline(always)]
    fn new_body(base: &ClampedTable<f32>, layout: TableLayout) -> Pooled {
        let TableLayout {
            w,
            lo,
            hi,
            stride,
            sample,
        } = layout;
        let dims = [hi[0] - lo[0] + 1, hi[1] - lo[1] + 1];
        let (nx, ny) = (dims[0] as usize, dims[1] as usize);
        let wu = w as usize;
        // The finest power-of-two step that holds the largest value in an entry.
        let largest = base.largest() as f32;
        let top = Entry::MAX as f32;
        let mut scale = 1f32;
        while largest * scale * 2.0 <= top && scale < 65536.0 {
            scale *= 2.0;
        }
        while largest * scale > top {
            scale *= 0.5;
        }
        // Rows lo_y .. hi_y + w − 1, each pooled along x; `PADDING` entries at the end.
        let rows = ny + wu - 1;
        // Beyond the base table's ring every cell costs the outside cap `C`, so a window that
        // holds no cell strictly inside the ring pools to `C`: only the core of origins whose
        // windows reach inside is computed (rows `r0 ..= r1` of the x-pass and columns
        // `c0 ..= c1`), the rest is `C` (rounded as every entry is), which is what the full
        // passes give there, bit for bit.
        let beyond = (base.beyond() * scale).floor() as Entry;
        let (tlo, thi) = base.extent();
        // The core's first and last index along an axis of `n` entries, if it has any.
        let within = |first: i64, last: i64, n: usize| {
            let (first, last) = (first.max(0), last.min(n as i64 - 1));
            (first <= last).then_some((first as usize, last as usize))
        };
        let columns = within(tlo - w + 2 - lo[0], thi[0] - 1 - lo[0], nx);
        let core_rows = within(tlo + 1 - lo[1], thi[1] - 1 - lo[1], rows);
        let mut values = vec![beyond; rows * nx + PADDING];
        if let (Some((c0, c1)), Some((r0, r1))) = (columns, core_rows) {
            let mut line = vec![0f32; c1 - c0 + wu];
            for r in r0..=r1 {
                base.copy_row(&mut line, lo[0] + c0 as i64, lo[1] + r as i64);
                sliding_min(&mut line, wu);
                let out = &mut values[r * nx + c0..=r * nx + c1];
                for (o, v) in out.iter_mut().zip(&line) {
                    *o = (v * scale).floor() as Entry;
                }
            }
            // Along y: the same doubling, on whole rows (their core columns), from the first
            // output row whose window reaches row r0 down to row r1 (the rows below hold `C`
            // and stay so).
            let y0 = (r0 + 1).saturating_sub(wu);
            // Row y's core columns take the minimum with row y + d's.
            let min_with_row = |values: &mut [Entry], y: usize, d: usize| {
                let (head, tail) = values.split_at_mut((y + d) * nx);
                for (a, &b) in head[y * nx + c0..=y * nx + c1]
                    .iter_mut()
                    .zip(&tail[c0..=c1])
                {
                    *a = (*a).min(b);
                }
            };
            let mut p = 1;
            while 2 * p <= wu {
                for y in y0..(rows - p).min(r1 + 1) {
                    min_with_row(&mut values, y, p);
                }
                p *= 2;
            }
            if p < wu {
                for y in y0..ny.min(r1 + 1) {
                    min_with_row(&mut values, y, wu - p);
                }
            }
        }
        values.truncate(ny * nx);
        let q = sample as usize;
        let (nx, ny) = (nx.div_ceil(q), ny.div_ceil(q));
        if q > 1 {
            // Every q-th origin of every q-th row, in place (each lands at or before itself).
            let full = dims[0] as usize;
            for y in 0..ny {
                for x in 0..nx {
                    values[y * nx + x] = values[y * q * full + x * q];
                }
            }
            values.truncate(ny * nx);
        }
        let (columns, row) = interleave_rows(&mut values, nx, (stride / sample) as usize);
        values.resize(values.len() + PADDING, 0);
        values.shrink_to_fit();
        Pooled {
            values,
            step: 1.0 / scale,
            lo,
            dims: [nx as i64, ny as i64],
            sample_shift: sample.trailing_zeros(),
            stride_shift: (stride / sample).trailing_zeros(),
            columns: columns as i64,
            row: row as i64,
        }
    }

    /// The value of entry `n` (a lower bound of the window's minimum, within `step` of it).
    #[cfg(test)]
    fn value(&self, n: usize) -> f32 {
        self.values[n] as f32 * self.step
    }

    /// The flat index of origin `p` (which must be a stored origin: inside the table, and
    /// a multiple of the sample step from `lo`).
    #[inline(always)]
    fn flat(&self, p: [i64; 2]) -> i64 {
        let q = self.sample_shift;
        debug_assert_eq!((p[0] - self.lo[0]) & ((1 << q) - 1), 0);
        debug_assert_eq!((p[1] - self.lo[1]) & ((1 << q) - 1), 0);
        // `x ≥ 0`: the residue and quotient by masks and shifts.
        let x = (p[0] - self.lo[0]) >> q;
        let residue = x & ((1 << self.stride_shift) - 1);
        ((p[1] - self.lo[1]) >> q) * self.row + residue * self.columns + (x >> self.stride_shift)
    }

    /// What a move of the origin by `o` adds to a flat index: `o` must be a multiple of the
    /// sample step, the moved origin inside the table, and either `o[0]` a multiple of the
    /// stride or the origin moved (its offset from `lo`) one.
    #[inline(always)]
    fn shift(&self, o: [i64; 2]) -> i64 {
        let q = self.sample_shift;
        debug_assert_eq!(o[0] & ((1 << q) - 1), 0);
        debug_assert_eq!(o[1] & ((1 << q) - 1), 0);
        let x = o[0] >> q;
        let residue = x & ((1 << self.stride_shift) - 1);
        (o[1] >> q) * self.row + residue * self.columns + (x >> self.stride_shift)
    }

    /// The last stored origin along each axis.
    fn last(&self) -> [i64; 2] {
        [0, 1].map(|a| self.lo[a] + ((self.dims[a] - 1) << self.sample_shift))
    }

    /// `o` rounded down to a multiple of the sample step along each axis.
    #[inline(always)]
    fn align(&self, o: [i64; 2]) -> [i64; 2] {
        o.map(|v| (v >> self.sample_shift) << self.sample_shift)
    }
}

/// Interleaves the rows of `nx` entries of `values` by `stride` in place (see [`Pooled`]):
/// each row grows to `stride · ⌈nx / stride⌉` entries, whose padding is never read. Rows are
/// moved from the last, each to a start at or after its own, so no row is overwritten before
/// it moves. Returns the entries per residue class and per row.
fn interleave_rows(values: &mut Vec<Entry>, nx: usize, stride: usize) -> (usize, usize) {
    if stride == 1 {
        return (nx, nx);
    }
    let ny = values.len() / nx;
    let columns = nx.div_ceil(stride);
    let row = stride * columns;
    values.resize(ny * row, 0);
    let mut plain = vec![0 as Entry; nx];
    for y in (0..ny).rev() {
        plain.copy_from_slice(&values[y * nx..(y + 1) * nx]);
        let out = &mut values[y * row..(y + 1) * row];
        for (x, &v) in plain.iter().enumerate() {
            out[(x % stride) * columns + x / stride] = v;
        }
    }
    (columns, row)
}

/// In place, `v[n] = min(v[n .. n + w])` for every `n` with `n + w <= v.len()` (the rest is
/// left partly pooled): by doubling, `log₂ w + 1` passes of pairwise minima.
#[inline(always)]
fn sliding_min(v: &mut [f32], w: usize) {
    let n = v.len();
    let mut p = 1;
    while 2 * p <= w {
        for i in 0..n - p {
            v[i] = v[i].min(v[i + p]);
        }
        p *= 2;
    }
    if p < w {
        let d = w - p;
        for i in 0..n + 1 - w {
            v[i] = v[i].min(v[i + d]);
        }
    }
}

/// The tables of one level of one class: map 1's for m2 → m1 (narrow and wide windows) and
/// map 2's for m1 → m2 (a few window widths; a rotation reads the narrowest that is wide
/// enough).
struct ClassTables {
    into1: [Pooled; 2],
    /// `(width, table)`, widths increasing.
    into2: Vec<(i64, Pooled)>,
}

/// Rotation-independent data of one level.
struct Level {
    shape: LevelShape,
    /// Per class (`None` for a class of weight 0).
    classes: [Option<ClassTables>; 2],
}

/// The bounds of one pair on one lattice: the pooled tables of every level.
pub struct PooledBounds<'a> {
    fast: &'a FastPsi,
    lattice: &'a Lattice,
    levels: Vec<Level>,
}

/// One group list: the table it reads, each group's flat index in it and its count times the
/// table's step (exact: the step is a power of two).
struct Groups<'t> {
    table: &'t Pooled,
    entries: Vec<(i64, f32)>,
    /// Runs of [`LANES`] blocks side by side in a row, holding at least [`MIN_IN_ROW`]
    /// groups (the rest are in `entries`): the first block's flat index, and each block's
    /// count times the step (0 for an empty block). Only in tables where blocks side by side
    /// are neighbouring entries ([`groups`]'s `rows`).
    rows: Vec<(i64, [f32; LANES])>,
    /// The lowest and highest offsets (per axis, cells) that keep every group's origin
    /// inside the table.
    offsets: [[i64; 2]; 2],
    /// The smallest and largest entry index (of a row's first block for `rows`).
    index_range: [i64; 2],
}

/// A run of [`LANES`] blocks in a row is summed by loads when it holds at least this many
/// groups (fewer go one by one, by gathers).
const MIN_IN_ROW: usize = 3;

/// One class's cells at one rotation: m2's landing cells in map 1 at translation `(0, 0)`
/// (the lower of the two candidates, split by whether the position is within `EPS` of a
/// cell edge: *narrow* and *wide*) and m1's landing cells in map 2 (*from1*), in that order.
/// Landing counts them in blocks of side `2^COUNTED_SHIFT` at once; the cells themselves
/// are landed again only where a level needs them ([`ClassLanding::cells`]).
#[derive(Debug, Default)]
struct ClassLanding {
    lists: [Cells; 3],
    cells: std::sync::OnceLock<[Vec<[i64; 2]>; 3]>,
}

/// One list of landing cells: how many, and their block counts per block side as levels ask
/// for them.
#[derive(Debug, Default)]
struct Cells {
    count: usize,
    /// Index: the block side exponent.
    blocks: [std::sync::OnceLock<BlockCounts>; MAX_SHIFT + 1],
}

/// Landing counts the cells in blocks of this side exponent ([`BlockCounts::counter`]);
/// finer blocks are counted from the cells (landed again), coarser ones from the counts of
/// blocks half their side (four blocks a block). Measured (`bnb_profile`, 2026-12-18): on the
/// development set's building pair (`e5-0.05/E5_01-E5_02`) the cells of 3 % of the classes
/// landed are needed again (15 % with blocks of side 8 counted, and the search 8 % slower),
/// on the Carpin and E5 0.1 m pairs 7–15 % (40 % with blocks of 8, and the search 10–20 %
/// slower); storing every landing cell, as a count from the cells needs, took 9 % longer on
/// the building pair (medians of 3, interleaved).
const COUNTED_SHIFT: u32 = 2;

/// The largest block side exponent.
const MAX_SHIFT: usize = 8;

/// The cells of a list counted in blocks of side `2^shift` over the blocks' bounding box (its
/// first and last row and column each hold a counted block).
#[derive(Debug)]
struct BlockCounts {
    shift: u32,
    /// The first block's origin (cells), a multiple of `2^shift`.
    origin: [i64; 2],
    /// Blocks along x and y.
    dims: [usize; 2],
    /// Row-major.
    counts: Vec<u32>,
}

/// Cells counted one by one in blocks of side `2^shift` over a grid known to hold them all
/// ([`BlockCounts::counter`]).
struct Counter {
    shift: u32,
    origin: [i64; 2],
    dims: [usize; 2],
    counts: Vec<u32>,
    count: usize,
}

impl Counter {
    /// Counts `cell` (inside the grid).
    #[inline]
    fn add(&mut self, cell: [i64; 2]) {
        let x = ((cell[0] - self.origin[0]) >> self.shift) as usize;
        let y = ((cell[1] - self.origin[1]) >> self.shift) as usize;
        self.counts[y * self.dims[0] + x] += 1;
        self.count += 1;
    }

    /// The counts over the blocks' bounding box (as [`BlockCounts::of_cells`] counts them),
    /// and how many cells were counted.
    fn finish(self) -> (BlockCounts, usize) {
        if self.count == 0 {
            return (BlockCounts::of_cells(&[], self.shift), 0);
        }
        // The bounding box of the counted blocks: the rows holding one, and the first and last
        // column holding one in any of them.
        let mut lo = [usize::MAX; 2];
        let mut hi = [0usize; 2];
        for (y, row) in self.counts.chunks_exact(self.dims[0]).enumerate() {
            let Some(first) = row.iter().position(|&c| c > 0) else {
                continue;
            };
            let last = row.iter().rposition(|&c| c > 0).expect("a counted block");
            lo = [lo[0].min(first), lo[1].min(y)];
            hi = [hi[0].max(last), y];
        }
        let dims = [hi[0] - lo[0] + 1, hi[1] - lo[1] + 1];
        let mut counts = Vec::with_capacity(dims[0] * dims[1]);
        for y in lo[1]..=hi[1] {
            counts.extend_from_slice(&self.counts[y * self.dims[0] + lo[0]..][..dims[0]]);
        }
        let origin = [0, 1].map(|a| self.origin[a] + ((lo[a] as i64) << self.shift));
        let blocks = BlockCounts {
            shift: self.shift,
            origin,
            dims,
            counts,
        };
        (blocks, self.count)
    }
}

impl BlockCounts {
    /// A counter of cells in blocks of side `2^shift` over a grid holding every cell of
    /// `[lo, hi]` (inclusive).
    fn counter(shift: u32, lo: [i64; 2], hi: [i64; 2]) -> Counter {
        let origin = [(lo[0] >> shift) << shift, (lo[1] >> shift) << shift];
        let dims = [0, 1].map(|a| (((hi[a] - origin[a]) >> shift) + 1).max(1) as usize);
        Counter {
            shift,
            origin,
            dims,
            counts: vec![0; dims[0] * dims[1]],
            count: 0,
        }
    }

    /// `cells` counted in blocks of side `2^shift` (a block's origin is `g·⌊cell / g⌋`).
    fn of_cells(cells: &[[i64; 2]], shift: u32) -> BlockCounts {
        // ⌊c / g⌋·g by arithmetic shifts (which round towards −∞).
        let origin = |c: &[i64; 2]| [(c[0] >> shift) << shift, (c[1] >> shift) << shift];
        let mut span = [[i64::MAX; 2], [i64::MIN; 2]];
        for c in cells {
            let k = origin(c);
            for a in 0..2 {
                span[0][a] = span[0][a].min(k[a]);
                span[1][a] = span[1][a].max(k[a]);
            }
        }
        if cells.is_empty() {
            span = [[0; 2]; 2];
        }
        let dims = [0, 1].map(|a| (((span[1][a] - span[0][a]) >> shift) + 1) as usize);
        let mut counts = vec![0u32; dims[0] * dims[1]];
        for c in cells {
            let k = origin(c);
            let x = ((k[0] - span[0][0]) >> shift) as usize;
            let y = ((k[1] - span[0][1]) >> shift) as usize;
            counts[y * dims[0] + x] += 1;
        }
        BlockCounts {
            shift,
            origin: span[0],
            dims,
            counts,
        }
    }

    /// The first and the last block's origin: the blocks' bounding box.
    fn span(&self) -> [[i64; 2]; 2] {
        let g = 1i64 << self.shift;
        let last = [0, 1].map(|a| self.origin[a] + (self.dims[a] as i64 - 1) * g);
        [self.origin, last]
    }

    /// The same cells counted in blocks of twice the side (a finer grid's edge rows and
    /// columns hold blocks, so the coarser grid's do).
    fn coarser(&self) -> BlockCounts {
        let shift = self.shift + 1;
        let origin = self.origin.map(|o| (o >> shift) << shift);
        // Blocks of the finer grid before its first one, to align with the coarser grid.
        let pad = [0, 1].map(|a| ((self.origin[a] - origin[a]) >> self.shift) as usize);
        let dims = [0, 1].map(|a| (self.dims[a] + pad[a]).div_ceil(2));
        let mut counts = vec![0u32; dims[0] * dims[1]];
        for (y, row) in self.counts.chunks_exact(self.dims[0]).enumerate() {
            let out = &mut counts[((y + pad[1]) / 2) * dims[0]..][..dims[0]];
            for (x, &c) in row.iter().enumerate() {
                out[(x + pad[0]) / 2] += c;
            }
        }
        BlockCounts {
            shift,
            origin,
            dims,
            counts,
        }
    }
}

impl Cells {
    /// The cells' counts in blocks of side `2^shift` (`shift ≥ 1`), computed once: below
    /// [`COUNTED_SHIFT`] from the cells `cells()` gives.
    fn blocks<'c>(&self, shift: u32, cells: &dyn Fn() -> &'c [[i64; 2]]) -> &BlockCounts {
        self.blocks[shift as usize].get_or_init(|| {
            if shift < COUNTED_SHIFT {
                BlockCounts::of_cells(cells(), shift)
            } else {
                self.blocks(shift - 1, cells).coarser()
            }
        })
    }
}

/// Where both maps' cells land at one rotation ([`PooledBounds::landing`]).
pub struct Landing {
    classes: [ClassLanding; 2],
    /// Map 2's cells to map 1's, and map 1's to map 2's (the inverse pose, whose linear part
    /// `o(a, b)` needs).
    t21: CellTransform,
    t12: CellTransform,
}

/// One rotation at one level: the group lists of every class and direction, and what the
/// per-box offsets need.
pub struct RotationLevel<'t> {
    shape: LevelShape,
    /// Per class: m2 → m1 narrow, m2 → m1 wide, m1 → m2; with the class's weight and
    /// denominators.
    lists: Vec<(usize, [Groups<'t>; 3])>,
    weights: [f64; 2],
    counts: [[usize; 2]; 2],
    /// The inverse pose's linear part (for `o(a, b)`).
    cos: f64,
    sin: f64,
    /// Terms summed per box (the largest over classes and directions), for the rounding.
    terms: usize,
}

/// [`EPS`] in the landing walk's fixed point (rounded up).
const EPS_FIX: i64 = (EPS * FIX) as i64 + 1;

/// Where the cells of class `c` land at one rotation (`t21`: m2 → m1, `t12`: m1 → m2; the
/// fast ψ's fixed-point positions, integer steps that cost a fraction of float ones):
/// `visit(list, cell)` per cell, `list` 0 for m2's narrow landing cells, 1 for its wide ones
/// (within `EPS` of a cell edge), 2 for m1's. The one place that decides a cell's list, for
/// the counts and for the cells landed again alike.
fn land_class(
    m1: &PreparedMap,
    m2: &PreparedMap,
    c: usize,
    t21: &CellTransform,
    t12: &CellTransform,
    mut visit: impl FnMut(usize, [i64; 2]),
) {
    for_each_position(&m2.classes[c].runs, t21, |u| {
        // The landing cell ⌊u − ε⌋; narrow when ⌊u + ε⌋ is the same cell on both axes.
        let lo = [(u[0] - EPS_FIX) >> 32, (u[1] - EPS_FIX) >> 32];
        let hi = [(u[0] + EPS_FIX) >> 32, (u[1] + EPS_FIX) >> 32];
        visit(usize::from(lo != hi), lo);
    });
    for_each_position(&m1.classes[c].runs, t12, |u| {
        visit(2, [u[0] >> 32, u[1] >> 32]);
    });
}

/// The corners `[i0, i1] × [j0, j1]` of the box holding the centres of the cells of class
/// `class` of `map` (cell centres lie half a cell inside it).
fn cell_box(map: &PreparedMap, class: usize) -> [f64; 4] {
    let (mut i0, mut i1, mut j0, mut j1) = (u32::MAX, 0u32, u32::MAX, 0u32);
    for r in &map.classes[class].runs {
        i0 = i0.min(r.i0);
        i1 = i1.max(r.i0 + r.len);
        j0 = j0.min(r.j);
        j1 = j1.max(r.j + 1);
    }
    [i0 as f64, i1 as f64, j0 as f64, j1 as f64]
}

/// The extreme landing cells under `t` of the cell centres inside `corners` ([`cell_box`]),
/// from the box's corners (the transform is affine).
fn landing_range(corners: [f64; 4], t: &CellTransform) -> ([i64; 2], [i64; 2]) {
    let [i0, i1, j0, j1] = corners;
    let mut lo = [i64::MAX; 2];
    let mut hi = [i64::MIN; 2];
    for (i, j) in [(i0, j0), (i1, j0), (i0, j1), (i1, j1)] {
        // `apply` adds half a cell: these are the box's corners.
        let u = t.apply(i - 0.5, j - 0.5);
        for a in 0..2 {
            lo[a] = lo[a].min(floor_to_i64(u[a]));
            hi[a] = hi[a].max(floor_to_i64(u[a]));
        }
    }
    (lo, hi)
}

impl<'a> PooledBounds<'a> {
    /// The tables of `fast` on `lattice` for `shapes`, or `None` unless `fast` is overlap-aware
    /// with capped distances and every class of positive weight has cells in both maps.
    ///
    /// # Panics
    /// If a shape's block side exponent exceeds its level or `MAX_SHIFT` (8; the shapes are
    /// the search's constants, not input).
    pub fn new(fast: &'a FastPsi, lattice: &'a Lattice, shapes: &[LevelShape]) -> Option<Self> {
        for shape in shapes {
            assert!(
                shape
                    .group
                    .iter()
                    .all(|&g| g <= shape.level && g as usize <= MAX_SHIFT),
                "block sides of {shape:?} beyond the level or {MAX_SHIFT}"
            );
        }
        fast.unknown_cap()?;
        let (m1, m2) = (fast.map1(), fast.map2());
        let weights = fast.class_weights();
        let missing = |c: usize| m1.classes[c].count == 0 || m2.classes[c].count == 0;
        if (0..2).any(|c| weights[c] != 0.0 && missing(c)) {
            return None;
        }
        let t21 = |k: usize| CellTransform::new(m2, m1, &lattice.pose(k, 0, 0));
        let t12 = |k: usize| CellTransform::new(m1, m2, &lattice.pose(k, 0, 0).inverse());
        let (nx, ny) = (lattice.nx as u64, lattice.ny as u64);
        // Each class's base tables, built once for every level.
        let bases = [0, 1].map(|c| {
            let base = |m: &PreparedMap| ClampedTable::<f32>::new(&m.classes[c].distance);
            if weights[c] == 0.0 {
                return None;
            }
            Some((base(m1)?, base(m2)?))
        });
        let build = |&shape: &LevelShape| -> Option<Level> {
            let s = 1i64 << shape.level;
            let classes = [0, 1].map(|c| -> Option<ClassTables> {
                if weights[c] == 0.0 {
                    return None;
                }
                let g = 1i64 << shape.group[c];
                let (base1, base2) = bases[c].as_ref()?;
                // m2 → m1: group origins g·⌊e/g⌋ ∈ [lo − g, hi], plus s·(i, j) up to the
                // last box.
                let (corners2, corners1) = (cell_box(m2, c), cell_box(m1, c));
                let (mut lo, mut hi) = ([i64::MAX; 2], [i64::MIN; 2]);
                for k in 0..lattice.ntheta {
                    let (l, h) = landing_range(corners2, &t21(k));
                    for a in 0..2 {
                        lo[a] = lo[a].min(l[a]);
                        hi[a] = hi[a].max(h[a]);
                    }
                }
                let su = s as u64;
                let reach = [(nx.div_ceil(su) * su) as i64, (ny.div_ceil(su) * su) as i64];
                // Group origins and box offsets are multiples of g: only those origins are
                // stored, from a multiple of g.
                let o_lo = [lo[0] - g - 1, lo[1] - g - 1].map(|v| align_down(v, g));
                let o_hi = [hi[0] + reach[0] + 1, hi[1] + reach[1] + 1];
                let into1 = [g + s - 1, g + s].map(|w| {
                    Pooled::new(
                        base1,
                        TableLayout {
                            w,
                            lo: o_lo,
                            hi: o_hi,
                            stride: s,
                            sample: g,
                        },
                    )
                });
                // m1 → m2: origins g·E + ⌊o_lo − ε⌋, E from the landing cells at (0, 0)
                // and o over the lattice's corners, per rotation (their sum is where m1's
                // cells land at some lattice pose: a much smaller range than either).
                let (mut o_lo, mut o_hi) = ([i64::MAX; 2], [i64::MIN; 2]);
                for k in 0..lattice.ntheta {
                    let t = t12(k);
                    let (lo, hi) = landing_range(corners1, &t);
                    for (a, b) in [(0, 0), (reach[0], 0), (0, reach[1]), (reach[0], reach[1])] {
                        let (a, b) = (a as f64, b as f64);
                        let o = [-(t.cos * a - t.sin * b), -(t.sin * a + t.cos * b)];
                        for x in 0..2 {
                            o_lo[x] = o_lo[x].min(lo[x] - g + o[x].floor() as i64 - 2);
                            o_hi[x] = o_hi[x].max(hi[x] + o[x].ceil() as i64 + 2);
                        }
                    }
                }
                let span = (s - 1) as f64;
                let w_min = window12(g, span);
                let w_max = window12(g, span * std::f64::consts::SQRT_2);
                let step = ((w_max - w_min) as f64 / (WIDTHS12 - 1) as f64)
                    .ceil()
                    .max(1.0);
                let mut widths: Vec<i64> = (0..WIDTHS12)
                    .map(|n| (w_min + (n as f64 * step) as i64).min(w_max))
                    .collect();
                widths.dedup();
                // Box offsets are rounded down to a multiple of `q` (and the windows widened
                // by q − 1 to hold what they held): only those origins are stored.
                let q = g >> SAMPLE12_FINER.min(shape.group[c]);
                let o_lo = o_lo.map(|v| align_down(v, g));
                let into2: Vec<(i64, Pooled)> = widths
                    .into_iter()
                    .map(|w| {
                        (
                            w,
                            Pooled::new(
                                base2,
                                TableLayout {
                                    w: w + q - 1,
                                    lo: o_lo,
                                    hi: o_hi,
                                    stride: g,
                                    sample: q,
                                },
                            ),
                        )
                    })
                    .collect();
                Some(ClassTables { into1, into2 })
            });
            if (0..2).any(|c| weights[c] != 0.0 && classes[c].is_none()) {
                return None;
            }
            Some(Level { shape, classes })
        };
        let levels = shapes.par_iter().map(build).collect::<Option<Vec<_>>>()?;
        Some(PooledBounds {
            fast,
            lattice,
            levels,
        })
    }

    /// The memory of every level's tables, bytes.
    pub fn bytes(&self) -> usize {
        let classes = self.levels.iter().flat_map(|l| l.classes.iter().flatten());
        classes
            .flat_map(|c| c.into1.iter().chain(c.into2.iter().map(|(_, t)| t)))
            .map(|t| t.values.capacity() * std::mem::size_of::<Entry>())
            .sum()
    }

    /// Where the cells of both maps land at rotation `k` (what every level groups): counted
    /// in blocks of side `2^COUNTED_SHIFT`, the cells themselves landed again on demand.
    pub fn landing(&self, k: usize) -> Landing {
        let (m1, m2) = (self.fast.map1(), self.fast.map2());
        let pose = self.lattice.pose(k, 0, 0);
        let t21 = CellTransform::new(m2, m1, &pose);
        let t12 = CellTransform::new(m1, m2, &pose.inverse());
        let weights = self.fast.class_weights();
        let classes = [0, 1].map(|c| {
            if weights[c] == 0.0 {
                return ClassLanding::default();
            }
            // Grids holding every landing cell: the landing cells of the boxes holding the
            // cell centres, a block wider on every side.
            let grid = |map: &PreparedMap, t: &CellTransform| {
                let (lo, hi) = landing_range(cell_box(map, c), t);
                let pad = 1i64 << COUNTED_SHIFT;
                BlockCounts::counter(COUNTED_SHIFT, lo.map(|v| v - pad), hi.map(|v| v + pad))
            };
            let (mut narrow, mut wide) = (grid(m2, &t21), grid(m2, &t21));
            let mut from1 = grid(m1, &t12);
            land_class(m1, m2, c, &t21, &t12, |list, cell| match list {
                0 => narrow.add(cell),
                1 => wide.add(cell),
                _ => from1.add(cell),
            });
            let lists = [narrow, wide, from1].map(|counter| {
                let (blocks, count) = counter.finish();
                let cells = Cells {
                    count,
                    ..Cells::default()
                };
                cells.blocks[COUNTED_SHIFT as usize]
                    .set(blocks)
                    .expect("a new list has no counts");
                cells
            });
            ClassLanding {
                lists,
                cells: std::sync::OnceLock::new(),
            }
        });
        Landing { classes, t21, t12 }
    }

    /// The landing cells of class `c` at `landing` (narrow, wide, from1), landed on first use.
    fn cells<'l>(&self, landing: &'l Landing, c: usize) -> &'l [Vec<[i64; 2]>; 3] {
        let (m1, m2) = (self.fast.map1(), self.fast.map2());
        landing.classes[c].cells.get_or_init(|| {
            let lists = &landing.classes[c].lists;
            let mut out = [0, 1, 2].map(|n| Vec::with_capacity(lists[n].count));
            land_class(m1, m2, c, &landing.t21, &landing.t12, |list, cell| {
                out[list].push(cell)
            });
            out
        })
    }

    /// Rotation `landing` at level index `l`: the cells of both maps grouped in blocks.
    pub fn rotation(&self, landing: &Landing, l: usize) -> RotationLevel<'_> {
        let (m1, m2) = (self.fast.map1(), self.fast.map2());
        let level = &self.levels[l];
        let shape = level.shape;
        let s = 1i64 << shape.level;
        let weights = self.fast.class_weights();
        let mut lists = Vec::new();
        let mut terms = 0;
        for (c, tables) in level.classes.iter().enumerate() {
            let Some(tables) = tables else { continue };
            let g = 1i64 << shape.group[c];
            let class = &landing.classes[c];
            let cells = |n: usize| -> &[[i64; 2]] { &self.cells(landing, c)[n] };
            let (cos, sin) = (landing.t12.cos, landing.t12.sin);
            let span = (s - 1) as f64 * (cos.abs() + sin.abs());
            let w2 = window12(g, span);
            let into2 = tables
                .into2
                .iter()
                .find(|(w, _)| *w >= w2)
                .map(|(_, t)| t)
                .expect("the widest table covers 45°");
            let lists_c = [
                groups(
                    &tables.into1[0],
                    &class.lists[0],
                    &|| cells(0),
                    shape.group[c],
                ),
                groups(
                    &tables.into1[1],
                    &class.lists[1],
                    &|| cells(1),
                    shape.group[c],
                ),
                groups(into2, &class.lists[2], &|| cells(2), shape.group[c]),
            ];
            terms += lists_c.iter().map(Groups::terms).sum::<usize>();
            lists.push((c, lists_c));
        }
        RotationLevel {
            shape,
            lists,
            weights,
            counts: [0, 1].map(|c| [m1.classes[c].count, m2.classes[c].count]),
            cos: landing.t12.cos,
            sin: landing.t12.sin,
            terms,
        }
    }
}

/// `v` rounded down to a multiple of `q` (a power of two).
fn align_down(v: i64, q: i64) -> i64 {
    v & !(q - 1)
}

/// The m1 → m2 window width for blocks of side `g` and a hull of width `span` (module docs;
/// `1e-9` covers the rounding of `span` itself, so that the widest table, for `span` at 45°,
/// is wide enough for every rotation).
fn window12(g: i64, span: f64) -> i64 {
    g + 1 + -floor_to_i64(-(span + 2.0 * EPS + 1e-9))
}

/// The group list of the blocks of side `g = 2^shift` holding the cells of `list` (which
/// `cells()` gives) in `table`: a block's origin is `g·⌊cell / g⌋`. Single cells (`g = 1`)
/// are one entry each, in the order given; larger blocks are counted in a grid over their
/// bounding box ([`Cells::blocks`]), in row-major order.
fn groups<'t, 'c>(
    table: &'t Pooled,
    list: &Cells,
    cells: &dyn Fn() -> &'c [[i64; 2]],
    shift: u32,
) -> Groups<'t> {
    let g = 1i64 << shift;
    let mut span = [[i64::MAX; 2], [i64::MIN; 2]];
    let mut entries: Vec<(i64, f32)> = Vec::new();
    let mut rows: Vec<(i64, [f32; LANES])> = Vec::new();
    // Blocks side by side are neighbouring entries: runs of them are summed by loads.
    let by_rows = g > 1 && 1i64 << (table.sample_shift + table.stride_shift) == g;
    if list.count == 0 {
        // No group: the empty list's span and offsets below.
    } else if g == 1 {
        let cells = cells();
        entries.reserve(cells.len());
        for c in cells {
            for a in 0..2 {
                span[0][a] = span[0][a].min(c[a]);
                span[1][a] = span[1][a].max(c[a]);
            }
            entries.push((table.flat(*c), table.step));
        }
    } else {
        let blocks = list.blocks(shift, cells);
        span = blocks.span();
        for (y, row) in blocks.counts.chunks_exact(blocks.dims[0]).enumerate() {
            let key = |x: usize| {
                table.flat([
                    blocks.origin[0] + x as i64 * g,
                    blocks.origin[1] + y as i64 * g,
                ])
            };
            let mut x = 0;
            while x < row.len() {
                if row[x] == 0 {
                    x += 1;
                    continue;
                }
                let run = &row[x..(x + LANES).min(row.len())];
                if by_rows && run.iter().filter(|&&c| c > 0).count() >= MIN_IN_ROW {
                    let mut weights = [0f32; LANES];
                    for (w, &c) in weights.iter_mut().zip(run) {
                        *w = c as f32 * table.step;
                    }
                    rows.push((key(x), weights));
                    x += LANES;
                } else {
                    entries.push((key(x), row[x] as f32 * table.step));
                    x += 1;
                }
            }
        }
    }
    let index_range = entries
        .iter()
        .map(|e| e.0)
        .chain(rows.iter().map(|r| r.0))
        .fold([i64::MAX, i64::MIN], |r, e| [r[0].min(e), r[1].max(e)]);
    // The first and last origin inside the table from the lowest and highest group origins
    // (any offset keeps an empty list inside).
    let offsets = if entries.is_empty() && rows.is_empty() {
        [[i64::MIN; 2], [i64::MAX; 2]]
    } else {
        let last = table.last();
        [
            [table.lo[0] - span[0][0], table.lo[1] - span[0][1]],
            [last[0] - span[1][0], last[1] - span[1][1]],
        ]
    };
    Groups {
        table,
        entries,
        rows,
        offsets,
        index_range,
    }
}

impl Groups<'_> {
    /// Terms summed per box: groups one by one and rows of blocks.
    fn terms(&self) -> usize {
        self.entries.len() + self.rows.len()
    }
}

impl RotationLevel<'_> {
    /// Terms summed per box bound (both maps, every class): a measure of the cost.
    pub fn terms_per_box(&self) -> usize {
        self.lists
            .iter()
            .map(|(_, l)| l.iter().map(Groups::terms).sum::<usize>())
            .sum()
    }

    /// The m2 → m1 and m1 → m2 window offsets of box `(i, j)` (cells).
    fn offsets(&self, i: i64, j: i64) -> [[i64; 2]; 2] {
        let s = 1i64 << self.shape.level;
        let (a0, b0) = ((s * i) as f64, (s * j) as f64);
        let e = (s - 1) as f64;
        let mut lo = [f64::INFINITY; 2];
        for (a, b) in [(a0, b0), (a0 + e, b0), (a0, b0 + e), (a0 + e, b0 + e)] {
            let o = [
                -(self.cos * a - self.sin * b),
                -(self.sin * a + self.cos * b),
            ];
            for x in 0..2 {
                lo[x] = lo[x].min(o[x]);
            }
        }
        [
            [s * i, s * j],
            [floor_to_i64(lo[0] - EPS), floor_to_i64(lo[1] - EPS)],
        ]
    }

    /// Lower bounds of ψ over the boxes `boxes` (at most [`LANES`]; level indices `(i, j)`;
    /// the first `boxes.len()` entries). A box whose windows would leave the tables (not on
    /// the lattice) gets 0, which bounds anything.
    pub fn bounds(&self, boxes: &[(i64, i64)]) -> [f64; LANES] {
        assert!(boxes.len() <= LANES && !boxes.is_empty());
        let mut offs = [[[0i64; 2]; 2]; LANES];
        for (n, &(i, j)) in boxes.iter().enumerate() {
            offs[n] = self.offsets(i, j);
        }
        // Lanes whose windows leave a table get 0; they (and unused lanes) read as a lane
        // that stays inside.
        let mut outside = [false; LANES];
        for (n, o) in offs.iter().enumerate() {
            outside[n] = self.lists.iter().any(|(_, lists)| {
                lists.iter().enumerate().any(|(d, list)| {
                    let o = list.table.align(o[usize::from(d == 2)]);
                    let [lo, hi] = list.offsets;
                    o[0] < lo[0] || o[1] < lo[1] || o[0] > hi[0] || o[1] > hi[1]
                })
            });
        }
        let mut out = [0.0f64; LANES];
        let Some(safe) = (0..boxes.len()).find(|&n| !outside[n]) else {
            return out;
        };
        for n in 0..LANES {
            if n >= boxes.len() || outside[n] {
                offs[n] = offs[safe];
            }
        }
        for (c, lists) in &self.lists {
            let [n1, n2] = self.counts[*c];
            let mut sums = [[0f32; LANES]; 2];
            for (d, list) in lists.iter().enumerate() {
                let side = usize::from(d == 2);
                let flat = offs.map(|o| list.table.shift(list.table.align(o[side])));
                accumulate(&mut sums[side], list, &flat);
            }
            let w = self.weights[*c];
            for n in 0..LANES {
                out[n] += w * (sums[0][n] as f64 / n2 as f64 + sums[1][n] as f64 / n1 as f64);
            }
        }
        let slack = 1.0 - (self.terms as f64 + 2.0) * f64::powi(2.0, -23);
        for (o, &off) in out.iter_mut().zip(&outside) {
            *o = if off { 0.0 } else { *o * slack };
        }
        out
    }
}

/// `acc[n] += weight · table[index + offset[n]]` over the groups `(index, weight)` of `list`.
///
/// # Panics
/// If an index leaves the table (the callers check the group spans first).
fn accumulate(acc: &mut [f32; LANES], list: &Groups, offset: &[i64; LANES]) {
    let (table, groups, rows) = (&list.table.values, &list.entries, &list.rows);
    if groups.is_empty() && rows.is_empty() {
        return;
    }
    let lo = offset.iter().min().expect("lanes") + list.index_range[0];
    let hi = offset.iter().max().expect("lanes") + list.index_range[1];
    // The last entries are padding: a 32-bit load at `hi` stays inside.
    assert!(
        lo >= 0 && hi + (PADDING as i64) < table.len() as i64 && table.len() < i32::MAX as usize
    );
    #[cfg(target_arch = "x86_64")]
    if crate::metric::simd_enabled()
        && std::arch::is_x86_feature_detected!("avx2")
        && std::arch::is_x86_feature_detected!("fma")
    {
        // SAFETY: the CPU has AVX2 and FMA, and every index and the `PADDING` after it lie
        // in `table` (checked above from the smallest and largest entry index and offset).
        unsafe {
            accumulate_avx2(acc, table, groups, offset);
            accumulate_rows_avx2(acc, table, rows, offset);
        }
        return;
    }
    accumulate_portable(acc, table, groups, offset);
    accumulate_rows_portable(acc, table, rows, offset);
}

/// The sum of eight partial sums in the order of [`accumulate_rows_avx2`]'s horizontal sums.
#[inline(always)]
fn sum_of_eight(p: &[f32; LANES]) -> f32 {
    ((p[0] + p[1]) + (p[2] + p[3])) + ((p[4] + p[5]) + (p[6] + p[7]))
}

/// `acc[n] += Σ_k weight[k] · table[index + offset[n] + k]` over the rows of blocks
/// `(index, weight)`: per lane, eight partial sums (one per block of the row) added by
/// [`sum_of_eight`] at the end (the same sums as [`accumulate_rows_avx2`] up to the rounding
/// of its fused multiply-adds).
fn accumulate_rows_portable(
    acc: &mut [f32; LANES],
    table: &[Entry],
    rows: &[(i64, [f32; LANES])],
    offset: &[i64; LANES],
) {
    if rows.is_empty() {
        return;
    }
    for n in 0..LANES {
        let mut partial = [0f32; LANES];
        for (index, weights) in rows {
            let at = (index + offset[n]) as usize;
            for (k, p) in partial.iter_mut().enumerate() {
                *p += weights[k] * table[at + k] as f32;
            }
        }
        acc[n] += sum_of_eight(&partial);
    }
}

/// [`accumulate_rows_portable`] by AVX2 loads: per row and lane one 64-bit load of the row's
/// eight entries, multiplied by the row's weights into the lane's eight partial sums.
///
/// # Safety
/// The CPU must have AVX2 and FMA, and `index + offset[n]` and the 7 entries after it must
/// lie in `table` for every row and lane.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn accumulate_rows_avx2(
    acc: &mut [f32; LANES],
    table: &[Entry],
    rows: &[(i64, [f32; LANES])],
    offset: &[i64; LANES],
) {
    use std::arch::x86_64::*;
    if rows.is_empty() {
        return;
    }
    // SAFETY (whole body): loads and stores of 8 f32 from arrays of 8; 64-bit loads at
    // indices the caller guarantees inside `table` with the 7 entries after them.
    unsafe {
        let base = table.as_ptr();
        let mut s = [_mm256_setzero_ps(); LANES];
        for (index, weights) in rows {
            let w = _mm256_loadu_ps(weights.as_ptr());
            let at = base.offset(*index as isize);
            for n in 0..LANES {
                let v = _mm_loadl_epi64(at.offset(offset[n] as isize).cast());
                let v = _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(v));
                s[n] = _mm256_fmadd_ps(w, v, s[n]);
            }
        }
        // Lane n of the result: ((p0 + p1) + (p2 + p3)) + ((p4 + p5) + (p6 + p7)) of s[n].
        let t0 = _mm256_hadd_ps(s[0], s[1]);
        let t1 = _mm256_hadd_ps(s[2], s[3]);
        let t2 = _mm256_hadd_ps(s[4], s[5]);
        let t3 = _mm256_hadd_ps(s[6], s[7]);
        let u0 = _mm256_hadd_ps(t0, t1);
        let u1 = _mm256_hadd_ps(t2, t3);
        let low = _mm256_permute2f128_ps::<0x20>(u0, u1);
        let high = _mm256_permute2f128_ps::<0x31>(u0, u1);
        let total = _mm256_add_ps(low, high);
        let sum = _mm256_add_ps(_mm256_loadu_ps(acc.as_ptr()), total);
        _mm256_storeu_ps(acc.as_mut_ptr(), sum);
    }
}

/// [`accumulate`] without gathers (the same sums up to rounding: no fused multiply-add).
fn accumulate_portable(
    acc: &mut [f32; LANES],
    table: &[Entry],
    groups: &[(i64, f32)],
    offset: &[i64; LANES],
) {
    for &(index, weight) in groups {
        for n in 0..LANES {
            acc[n] += weight * table[(index + offset[n]) as usize] as f32;
        }
    }
}

/// [`accumulate`] by AVX2 gathers: 32 bits at each 8-bit entry, the upper bytes masked off.
///
/// # Safety
/// The CPU must have AVX2 and FMA, and `index + offset[n]` and the [`PADDING`] entries after
/// it must lie in `table` for every group and lane.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn accumulate_avx2(
    acc: &mut [f32; LANES],
    table: &[Entry],
    groups: &[(i64, f32)],
    offset: &[i64; LANES],
) {
    use std::arch::x86_64::*;
    let off = offset.map(|o| o as i32);
    // SAFETY (whole body): loads and stores of 8 f32 / i32 from arrays of 8; gathers of 32
    // bits at byte steps from indices the caller guarantees inside `table` with the
    // `PADDING` entries after them (x86 is little-endian: the low byte is the entry itself).
    unsafe {
        let mut sum = _mm256_loadu_ps(acc.as_ptr());
        if (1..LANES).all(|n| off[n] == off[0] + n as i32) {
            // Eight neighbouring entries (boxes side by side in an interleaved table): one
            // 64-bit load of `table[index + off[0] ..][..8]`, inside since the last lane's
            // entry is.
            let first = table.as_ptr().offset(off[0] as isize);
            for &(index, weight) in groups {
                let v = _mm_loadl_epi64(first.offset(index as isize).cast());
                let v = _mm256_cvtepu8_epi32(v);
                sum = _mm256_fmadd_ps(_mm256_set1_ps(weight), _mm256_cvtepi32_ps(v), sum);
            }
        } else {
            let lanes = _mm256_loadu_si256(off.as_ptr().cast());
            let low = _mm256_set1_epi32(Entry::MAX as i32);
            let base = table.as_ptr().cast::<i32>();
            for &(index, weight) in groups {
                let at = _mm256_add_epi32(lanes, _mm256_set1_epi32(index as i32));
                let v = _mm256_and_si256(_mm256_i32gather_epi32::<1>(base, at), low);
                sum = _mm256_fmadd_ps(_mm256_set1_ps(weight), _mm256_cvtepi32_ps(v), sum);
            }
        }
        _mm256_storeu_ps(acc.as_mut_ptr(), sum);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metric::{DistanceKind, Objective};
    use crate::search::SearchSpace;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn sliding_min_is_the_window_minimum() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for w in 1..12 {
            let src: Vec<f32> = (0..40).map(|_| rng.random_range(0..9) as f32).collect();
            let mut v = src.clone();
            sliding_min(&mut v, w);
            for n in 0..=src.len() - w {
                let m = src[n..n + w].iter().copied().fold(f32::INFINITY, f32::min);
                assert_eq!(v[n], m, "w {w} n {n}");
            }
        }
    }

    #[test]
    fn pooled_tables_hold_window_minima() {
        let (m1, m2) = crate::search::testing::views_of_rooms();
        let fast = FastPsi::build(&m1, &m2, DistanceKind::Euclidean, 4.0, Some(2.0)).unwrap();
        let base = ClampedTable::<f32>::new(&fast.map1().classes[1].distance).unwrap();
        for w in [1, 2, 5, 9] {
            let layout = TableLayout {
                w,
                lo: [-20, -15],
                hi: [50, 45],
                stride: 1,
                sample: 1,
            };
            let t = Pooled::new(&base, layout);
            // The code compiled for AVX2 (where the CPU has it) and the portable code agree.
            let portable = Pooled::new_body(&base, layout);
            assert_eq!(t.values, portable.values, "w {w}");
            assert_eq!(t.step, portable.step);
            for (x, y) in [(-20, -15), (0, 0), (13, 7), (50, 45), (31, -3)] {
                let mut m = f32::INFINITY;
                for dy in 0..w {
                    for dx in 0..w {
                        m = m.min(base.get(x + dx, y + dy));
                    }
                }
                let v = t.value(t.flat([x, y]) as usize);
                assert!(v <= m && v > m - t.step, "w {w} at ({x}, {y}): {v} vs {m}");
            }
        }
    }

    /// Every entry of a table whose origins reach far beyond the base table on every side
    /// (where only its core is pooled, the rest is the outside cap) is the window's minimum
    /// rounded down to the table's step, as the passes over every entry give it.
    #[test]
    fn every_entry_is_the_rounded_window_minimum_inside_and_beyond_the_core() {
        let (m1, m2) = crate::search::testing::views_of_rooms();
        let fast = FastPsi::build(&m1, &m2, DistanceKind::Euclidean, 4.0, Some(2.0)).unwrap();
        for class in [0, 1] {
            let base = ClampedTable::<f32>::new(&fast.map1().classes[class].distance).unwrap();
            let (tlo, thi) = base.extent();
            for w in [1, 2, 3, 5, 8, 9, 17] {
                for (lo, hi) in [
                    ([tlo - 30, tlo - 25], [thi[0] + 20, thi[1] + 35]),
                    ([tlo + 3, tlo + 2], [thi[0] - 4, thi[1] - 1]),
                    ([thi[0] + 1, tlo - 40], [thi[0] + 30, tlo - 20]),
                ] {
                    let t = Pooled::new(
                        &base,
                        TableLayout {
                            w,
                            lo,
                            hi,
                            stride: 1,
                            sample: 1,
                        },
                    );
                    for y in lo[1]..=hi[1] {
                        for x in lo[0]..=hi[0] {
                            let mut m = f32::INFINITY;
                            for dy in 0..w {
                                for dx in 0..w {
                                    m = m.min(base.get(x + dx, y + dy));
                                }
                            }
                            let want = (m / t.step).floor() as Entry;
                            let got = t.values[t.flat([x, y]) as usize];
                            assert_eq!(got, want, "class {class}, w {w}, ({x}, {y})");
                        }
                    }
                }
            }
        }
    }

    /// Every level's bound is at most the fast ψ of every lattice pose of its box, for both
    /// class weightings, at random rotations, boxes and lane counts (boxes reaching past the
    /// lattice included).
    #[test]
    fn bounds_are_below_psi_everywhere_in_the_box() {
        let (m1, m2) = crate::search::testing::views_of_rooms();
        // Blocks of 2 to 16 cells (map 2's tables subsampled by 1 to 8), blocks as large as
        // the box, single cells.
        let shapes = [
            LevelShape::new(5, 4, 4),
            LevelShape::new(4, 3, 4),
            LevelShape::new(4, 3, 3),
            LevelShape::new(3, 2, 1),
            LevelShape::new(2, 1, 0),
            LevelShape::new(1, 0, 0),
            LevelShape::new(0, 0, 0),
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (mut checked, mut tight) = (0, 0.0);
        for weights in [[1.0, 1.0], [0.0, 1.0]] {
            let fast = FastPsi::build(&m1, &m2, DistanceKind::Euclidean, 4.0, Some(2.0))
                .unwrap()
                .with_class_weights(weights)
                .unwrap();
            let lattice = Lattice::new(&SearchSpace::for_maps(&m1, &m2), &m1, &m2);
            let pooled = PooledBounds::new(&fast, &lattice, &shapes).expect("overlap-aware");
            for (l, shape) in shapes.iter().enumerate() {
                let s = 1i64 << shape.level;
                let ni = (lattice.nx as i64 + s - 1) / s;
                let nj = (lattice.ny as i64 + s - 1) / s;
                for _ in 0..12 {
                    let k = rng.random_range(0..lattice.ntheta);
                    let rotation = pooled.rotation(&pooled.landing(k), l);
                    let lanes = rng.random_range(1..=LANES);
                    let boxes: Vec<(i64, i64)> = if rng.random_bool(0.5) {
                        (0..lanes)
                            .map(|_| (rng.random_range(0..ni), rng.random_range(0..nj)))
                            .collect()
                    } else {
                        // Boxes side by side in a row: the interleaved tables' one-load path.
                        let last = (ni - LANES as i64).max(1);
                        let (i0, j) = (rng.random_range(0..last), rng.random_range(0..nj));
                        (0..LANES as i64).map(|n| (i0 + n, j)).collect()
                    };
                    let bounds = rotation.bounds(&boxes);
                    for (n, &(i, j)) in boxes.iter().enumerate() {
                        let mut least = f64::INFINITY;
                        for b in j * s..((j + 1) * s).min(lattice.ny as i64) {
                            for a in i * s..((i + 1) * s).min(lattice.nx as i64) {
                                let pose = lattice.pose(k, a as usize, b as usize);
                                least = least.min(fast.evaluate(&pose).psi);
                            }
                        }
                        assert!(bounds[n] <= least, "level {l}: {} > {least}", bounds[n]);
                        // Tightness from boxes of side 8 and less (larger ones are looser).
                        if shape.level <= 3 {
                            checked += 1;
                            tight += bounds[n] / least;
                        }
                    }
                }
            }
        }
        // Not vacuous: the bounds of small boxes are close to ψ on average.
        assert!(
            tight / checked as f64 > 0.8,
            "mean bound / ψ {}",
            tight / checked as f64
        );
    }

    /// A table of one plain row holding `values`, step 1.
    fn one_row(values: &[Entry]) -> Pooled {
        let n = values.len() as i64;
        Pooled {
            values: values.to_vec(),
            step: 1.0,
            lo: [0, 0],
            dims: [n, 1],
            sample_shift: 0,
            stride_shift: 0,
            columns: n,
            row: n,
        }
    }

    /// The gather path, the one-load path (lanes at neighbouring entries) and the portable
    /// path add the same values (up to the rounding of the fused multiply-add); the two AVX2
    /// paths bit for bit.
    #[test]
    fn gathers_loads_and_portable_sums_agree() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let table: Vec<Entry> = (0..5000)
            .map(|_| rng.random_range(1..=Entry::MAX))
            .collect();
        let groups: Vec<(i64, f32)> = (0..700)
            .map(|_| {
                (
                    rng.random_range(0..4000i64),
                    rng.random_range(1..9) as f32 / 8192.0,
                )
            })
            .collect();
        let list = Groups {
            table: &one_row(&table),
            entries: groups.clone(),
            rows: Vec::new(),
            offsets: [[0, 0], [999, 0]],
            index_range: [0, 4000],
        };
        let mut by_path = Vec::new();
        for stride in [97, 1] {
            let offset: [i64; LANES] = std::array::from_fn(|n| (n as i64) * stride + 3);
            let mut portable = [0f32; LANES];
            accumulate_portable(&mut portable, &table, &groups, &offset);
            let mut dispatched = [0f32; LANES];
            accumulate(&mut dispatched, &list, &offset);
            for (a, b) in portable.iter().zip(&dispatched) {
                assert!((a - b).abs() <= 1e-5 * a.abs().max(1.0), "{a} vs {b}");
            }
            assert!(portable.iter().all(|&v| v > 0.0));
            by_path.push(dispatched);
        }
        // The same lanes read by a gather (lane 0's offset repeated breaks the run of
        // neighbours) and by one load.
        let run: [i64; LANES] = std::array::from_fn(|n| n as i64 + 3);
        let mut broken = run;
        broken[LANES - 1] = run[0];
        let (mut loaded, mut gathered) = ([0f32; LANES], [0f32; LANES]);
        accumulate(&mut loaded, &list, &run);
        accumulate(&mut gathered, &list, &broken);
        assert_eq!(loaded[..LANES - 1], gathered[..LANES - 1]);
        assert_eq!(loaded, by_path[1]);
    }

    /// Block counts summed from blocks half the side are the counts of the cells themselves,
    /// negative cells and odd grid origins included.
    #[test]
    fn coarser_block_counts_are_the_cells_counts() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let cells: Vec<[i64; 2]> = (0..3000)
            .map(|_| [rng.random_range(-77..190), rng.random_range(-40..61)])
            .collect();
        let blocks = |b: &BlockCounts| {
            let g = 1i64 << b.shift;
            let mut out = Vec::new();
            for (n, &c) in b.counts.iter().enumerate() {
                if c > 0 {
                    let (x, y) = ((n % b.dims[0]) as i64, (n / b.dims[0]) as i64);
                    out.push(([b.origin[0] + x * g, b.origin[1] + y * g], c));
                }
            }
            out.sort_unstable();
            out
        };
        let mut summed = BlockCounts::of_cells(&cells, 1);
        for shift in 2..=6 {
            summed = summed.coarser();
            let direct = BlockCounts::of_cells(&cells, shift);
            assert_eq!(blocks(&summed), blocks(&direct), "shift {shift}");
            // The same bounding box: its edges hold blocks.
            assert_eq!(summed.span(), direct.span(), "shift {shift}");
            let (first, last) = (blocks(&direct)[0].0, blocks(&direct).last().unwrap().0);
            assert_eq!(direct.span()[0][0], first[0]);
            assert_eq!(direct.span()[1][0], last[0]);
            assert_eq!(summed.counts.iter().sum::<u32>(), 3000);
        }
    }

    /// The counts taken while landing, and every block side derived from them or from the
    /// cells landed again, are the counts of the landing cells themselves, for every class
    /// and list at several rotations.
    #[test]
    fn landing_counts_are_the_landing_cells_counts() {
        let (m1, m2) = crate::search::testing::views_of_rooms();
        let fast = FastPsi::build(&m1, &m2, DistanceKind::Euclidean, 4.0, Some(2.0)).unwrap();
        let lattice = Lattice::new(&SearchSpace::for_maps(&m1, &m2), &m1, &m2);
        let shapes = [LevelShape::new(3, 3, 3)];
        let pooled = PooledBounds::new(&fast, &lattice, &shapes).expect("overlap-aware");
        let key = |b: &BlockCounts| (b.shift, b.origin, b.dims, b.counts.clone());
        let mut lists = 0;
        for k in [0, 7, lattice.ntheta / 3, lattice.ntheta - 1] {
            let landing = pooled.landing(k);
            for c in 0..2 {
                let cells = pooled.cells(&landing, c);
                for (n, list) in landing.classes[c].lists.iter().enumerate() {
                    assert_eq!(
                        list.count,
                        cells[n].len(),
                        "rotation {k} class {c} list {n}"
                    );
                    for shift in [1, 2, COUNTED_SHIFT, 4, 6] {
                        let derived = list.blocks(shift, &|| &cells[n]);
                        let direct = BlockCounts::of_cells(&cells[n], shift);
                        assert_eq!(key(derived), key(&direct), "rotation {k} shift {shift}");
                    }
                    lists += usize::from(list.count > 0);
                }
            }
        }
        assert!(lists >= 12, "{lists} lists held cells");
    }

    /// An interleaved table holds the plain table's entries, and moving an origin by a
    /// multiple of the stride moves its flat index by [`Pooled::shift`].
    #[test]
    fn interleaved_tables_hold_the_same_entries() {
        let (m1, m2) = crate::search::testing::views_of_rooms();
        let fast = FastPsi::build(&m1, &m2, DistanceKind::Euclidean, 4.0, Some(2.0)).unwrap();
        let base = ClampedTable::<f32>::new(&fast.map1().classes[1].distance).unwrap();
        let (lo, hi) = ([-20, -15], [61, 45]);
        let layout = |stride| TableLayout {
            w: 5,
            lo,
            hi,
            stride,
            sample: 1,
        };
        let plain = Pooled::new(&base, layout(1));
        for stride in [2, 8, 16] {
            let t = Pooled::new(&base, layout(stride));
            assert!(t.values.len() <= plain.values.len() + (stride as usize) * 61);
            for y in lo[1]..=hi[1] {
                for x in lo[0]..=hi[0] {
                    let v = t.values[t.flat([x, y]) as usize];
                    assert_eq!(v, plain.values[plain.flat([x, y]) as usize], "({x}, {y})");
                    let o = [stride * 2, 3];
                    if x + o[0] <= hi[0] && y + o[1] <= hi[1] {
                        assert_eq!(t.flat([x + o[0], y + o[1]]), t.flat([x, y]) + t.shift(o));
                    }
                }
            }
        }
    }

    /// A subsampled table (every `sample`-th origin, interleaved or not) holds the plain
    /// table's entries at its stored origins, and [`Pooled::shift`] moves an index by any
    /// multiple of the sample step (not only of the stride) from an origin a stride from `lo`.
    #[test]
    fn subsampled_tables_hold_the_plain_entries_at_their_origins() {
        let (m1, m2) = crate::search::testing::views_of_rooms();
        let fast = FastPsi::build(&m1, &m2, DistanceKind::Euclidean, 4.0, Some(2.0)).unwrap();
        let base = ClampedTable::<f32>::new(&fast.map1().classes[1].distance).unwrap();
        let (lo, hi) = ([-24, -16], [70, 45]);
        let layout = |stride, sample| TableLayout {
            w: 7,
            lo,
            hi,
            stride,
            sample,
        };
        let plain = Pooled::new(&base, layout(1, 1));
        let mut checked = 0;
        for (stride, sample) in [(2, 2), (4, 4), (8, 4), (16, 8), (8, 8)] {
            let t = Pooled::new(&base, layout(stride, sample));
            assert!(t.values.len() * (sample * sample) as usize <= plain.values.len() * 2);
            let last = t.last();
            assert!((0..2).all(|a| last[a] <= hi[a] && last[a] + sample > hi[a]));
            for y in (lo[1]..=hi[1]).step_by(sample as usize) {
                for x in (lo[0]..=hi[0]).step_by(sample as usize) {
                    let v = t.values[t.flat([x, y]) as usize];
                    assert_eq!(v, plain.values[plain.flat([x, y]) as usize], "({x}, {y})");
                    checked += 1;
                    if (x - lo[0]) % stride == 0 {
                        for o in [[sample, 0], [3 * sample, sample], [stride + sample, 0]] {
                            if x + o[0] <= hi[0] && y + o[1] <= hi[1] {
                                let moved = t.flat([x + o[0], y + o[1]]);
                                assert_eq!(moved, t.flat([x, y]) + t.shift(o), "{o:?}");
                            }
                        }
                    }
                }
            }
            // Offsets are rounded down to stored origins.
            assert_eq!(t.align([sample + 1, -1]), [sample, -sample]);
        }
        assert!(checked > 500);
    }

    /// Rows of blocks summed by loads (AVX2 where the CPU has it) give the sums of their
    /// blocks one by one, and the portable path the same.
    #[test]
    fn rows_of_blocks_sum_as_their_blocks() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let table: Vec<Entry> = (0..3000)
            .map(|_| rng.random_range(1..=Entry::MAX))
            .collect();
        let rows: Vec<(i64, [f32; LANES])> = (0..90)
            .map(|_| {
                let weights = std::array::from_fn(|_| {
                    if rng.random_bool(0.3) {
                        0.0
                    } else {
                        rng.random_range(1..9) as f32 / 64.0
                    }
                });
                (rng.random_range(0..2000i64), weights)
            })
            .collect();
        let one_by_one: Vec<(i64, f32)> = rows
            .iter()
            .flat_map(|(index, w)| (0..LANES).map(move |k| (index + k as i64, w[k])))
            .filter(|e| e.1 > 0.0)
            .collect();
        let as_rows = Groups {
            table: &one_row(&table),
            entries: Vec::new(),
            rows: rows.clone(),
            offsets: [[0, 0], [900, 0]],
            index_range: [0, 2000],
        };
        let offset: [i64; LANES] = std::array::from_fn(|n| (n as i64) * 113 + 5);
        let (mut by_rows, mut portable, mut by_entries) =
            ([0f32; LANES], [0f32; LANES], [0f32; LANES]);
        accumulate(&mut by_rows, &as_rows, &offset);
        accumulate_rows_portable(&mut portable, &table, &rows, &offset);
        accumulate_portable(&mut by_entries, &table, &one_by_one, &offset);
        for n in 0..LANES {
            let exact: f64 = one_by_one
                .iter()
                .map(|&(i, w)| w as f64 * table[(i + offset[n]) as usize] as f64)
                .sum();
            for v in [by_rows[n], portable[n], by_entries[n]] {
                assert!((v as f64 - exact).abs() <= 1e-5 * exact, "{v} vs {exact}");
            }
            assert!(exact > 100.0);
        }
    }

    /// Without an unknown cap (off-grid cells not all at one cap) there are no tables.
    #[test]
    fn no_tables_for_a_psi_that_is_not_overlap_aware() {
        let (m1, m2) = crate::search::testing::views_of_rooms();
        let fast = FastPsi::truncated(&m1, &m2, DistanceKind::Euclidean, 4.0).unwrap();
        let lattice = Lattice::new(&SearchSpace::for_maps(&m1, &m2), &m1, &m2);
        let shapes = [LevelShape::new(1, 0, 0)];
        assert!(PooledBounds::new(&fast, &lattice, &shapes).is_none());
    }
}
