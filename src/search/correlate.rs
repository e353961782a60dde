//! ψ at every translation of a box of the pose lattice at one rotation, as a correlation
//! (beyond the paper): what the coarse-to-fine search scores poses with when the objective is an
//! overlap-aware ψ with capped distances (the merge's).
//!
//! At a fixed rotation the lattice translations are whole cells of map 1, so both halves of
//! each class term of [`FastPsi`] are correlations over the translation `(a, b)`:
//!
//! - *map 2 → map 1*: an m2 cell landing in m1 cell `u` at `(0, 0)` lands in `u + (a, b)`;
//!   its distance is `D1[u + (a, b)]`, so for one cell and one row `b` the distances of all
//!   the box's `a` are a contiguous slice of m1's (padded) distance table;
//! - *map 1 → map 2*: m1 cell `q` lands at `t(q − (a, b))` in map 2 (`t` the inverse pose's
//!   [`CellTransform`], affine in the cell index), so its distance is `F[q − (a, b)]` with
//!   `F[z] = D2(⌊t(z)⌋)` tabulated once per rotation over the offsets the box reaches, stored
//!   with `z_x` reversed so that the box's `a` are again a contiguous slice.
//!
//! Summing slices into per-translation accumulators costs one vector addition per cell and several
//! translations, instead of one scattered load per cell and translation. In a wide box both
//! tables are read less the outside cap `C` (what every cell off the other map's grid costs), so
//! that a slice that runs off a table adds only its part on it, and every cell's `C` is added
//! once at the end, as count times `C`: over a whole coarse lattice most of each slice is off the
//! table. The
//! offset table is held as prefix sums along its rows, so that a *run* of consecutive cells of a
//! row of map 1 (whose slices are one entry apart) adds one difference of two slices of prefix
//! sums instead of one slice per cell: free space comes in long runs. A narrow box (a finer
//! level's window) is summed one row of translations at a time over every cell, its sums held in
//! registers. The sums are exact, so the order of the additions does not change them: in f64
//! (sums and differences of f32 distances, multiples of their finest step far below 2⁵³ of it)
//! and in [`Quanta`] (whole numbers, for tables of a few multiples of one quantum: the coarsest
//! levels, where every distance beyond 0 is capped), which give the same sums. Landing cells
//! are computed from the float transform (map 2's cell by cell, the offset tables' `⌊t(z)⌋`
//! stepped along rows in 32.32 fixed point), which can differ from [`FastPsi`]'s fixed-point
//! walk where a position falls within rounding of a cell edge, so a pose chosen from a
//! correlation is evaluated with the objective before it is reported.

#[cfg(doc)]
use super::clamped::Quanta;
use super::clamped::{ClampedTable, ClampedTables, Sum};
use super::lattice::Lattice;
use super::pyramid::COARSE_WINDOW_CELLS;
use crate::metric::FastPsi;
use crate::metric::psi::CellTransform;
use crate::metric::{FIX, floor_to_i64};

/// A box of lattice translations: `a` in `a0 ..= a1`, `b` in `b0 ..= b1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TranslationBox {
    /// First and last `a`.
    pub a: [usize; 2],
    /// First and last `b`.
    pub b: [usize; 2],
}

impl TranslationBox {
    /// Every translation of `lattice`.
    pub fn all(lattice: &Lattice) -> TranslationBox {
        TranslationBox {
            a: [0, lattice.nx - 1],
            b: [0, lattice.ny - 1],
        }
    }

    /// Translations along `a`.
    pub fn na(&self) -> usize {
        self.a[1] - self.a[0] + 1
    }

    /// Translations along `b`.
    pub fn nb(&self) -> usize {
        self.b[1] - self.b[0] + 1
    }
}

/// One rotation's correlation: ψ of `fast` (overlap-aware, capped: `tables` from
/// [`super::clamped::clamped_tables`] of it) at lattice rotation `k` and every translation of
/// the box of `cells` ([`CorrelationCells`], the same function [`FastPsi`] computes up to
/// landing cells within rounding of a cell edge when every cell counts).
#[derive(Clone, Copy)]
pub struct Correlation<'a, T> {
    /// The objective.
    pub fast: &'a FastPsi,
    /// Its clamped tables.
    pub tables: &'a ClampedTables<T>,
    /// The pose lattice.
    pub lattice: &'a Lattice,
    /// The lattice rotation.
    pub k: usize,
    /// The cells walked and the translations, built once for every rotation.
    pub cells: &'a CorrelationCells,
}

/// What a correlation walks that does not depend on the rotation, built once for all of a
/// lattice's rotations: per weighted class, every `stride`-th cell of each map, and the rows of
/// offsets `z = q − (a, b)` map 1's cells `q` reach over the box's translations.
pub struct CorrelationCells {
    /// The translations.
    bx: TranslationBox,
    /// Per class (`None` when its weight is 0).
    classes: [Option<ClassWalk>; 2],
}

/// One class's cells of map 2 and of map 1 (map 1's also as runs), and the offsets map 1's
/// reach.
struct ClassWalk {
    from2: Vec<[i64; 2]>,
    from1: Vec<[i64; 2]>,
    /// `from1` as runs of consecutive cells of a row: first column, row, length.
    runs1: Vec<[i64; 3]>,
    /// `None` when map 1 has no cell of the class.
    offsets: Option<OffsetSpans>,
}

impl CorrelationCells {
    /// The cells of `fast`'s maps for the translations of `bx`, every `stride`-th cell of each
    /// class (1: all of them).
    pub fn new(fast: &FastPsi, bx: TranslationBox, stride: usize) -> CorrelationCells {
        let stride = stride.max(1);
        let cells = |runs: &[crate::metric::psi::Run]| -> Vec<[i64; 2]> {
            runs.iter()
                .flat_map(|r| (0..r.len).map(move |d| [(r.i0 + d) as i64, r.j as i64]))
                .step_by(stride)
                .collect()
        };
        let (m1, m2) = (fast.map1(), fast.map2());
        let weights = fast.class_weights();
        let class = |c: usize| {
            (weights[c] != 0.0).then(|| {
                let from1 = cells(&m1.classes[c].runs);
                let mut runs1: Vec<[i64; 3]> = Vec::new();
                for &[i, j] in &from1 {
                    match runs1.last_mut() {
                        Some(run) if run[1] == j && run[0] + run[2] == i => run[2] += 1,
                        _ => runs1.push([i, j, 1]),
                    }
                }
                ClassWalk {
                    from2: cells(&m2.classes[c].runs),
                    offsets: OffsetSpans::new(&from1, bx),
                    from1,
                    runs1,
                }
            })
        };
        CorrelationCells {
            bx,
            classes: [class(0), class(1)],
        }
    }

    /// The translations.
    pub fn translations(&self) -> TranslationBox {
        self.bx
    }
}

/// ψ of `correlation` at every translation of its box, indexed `(b − b0)·na + (a − a0)`.
///
/// On x86-64 CPUs with AVX2 the same code runs compiled for AVX2 (chosen at run time): the
/// additions are the same, element by element, so the result is bit-identical.
pub fn correlate<T: Sum>(correlation: &Correlation<'_, T>) -> Vec<f64> {
    #[cfg(target_arch = "x86_64")]
    if crate::metric::simd_enabled() && std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2, the only requirement of `correlate_avx2`.
        return unsafe { correlate_avx2(correlation) };
    }
    correlate_body(correlation)
}

/// [`correlate_body`] compiled for AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn correlate_avx2<T: Sum>(correlation: &Correlation<'_, T>) -> Vec<f64> {
    correlate_body(correlation)
}

/// The body of [`correlate`].
#[inline(always)]
fn correlate_body<T: Sum>(correlation: &Correlation<'_, T>) -> Vec<f64> {
    let &Correlation {
        fast,
        tables,
        lattice,
        k,
        cells,
    } = correlation;
    let bx = cells.bx;
    let (m1, m2) = (fast.map1(), fast.map2());
    let pose = lattice.pose(k, 0, 0);
    let t21 = CellTransform::new(m2, m1, &pose);
    let t12 = CellTransform::new(m1, m2, &pose.inverse());
    let (na, nb) = (bx.na(), bx.nb());
    let (a0, b0) = (bx.a[0] as i64, bx.b[0] as i64);
    let mut psi = vec![0.0f64; na * nb];
    let mut acc = vec![T::default(); na * nb];
    // Wide boxes read only the part of each slice on the table (narrower, the bookkeeping
    // costs more than it saves: the windows of the finer levels are 9 translations wide).
    let skip_cap = na >= SKIP_CAP_FROM;
    for (c, &w) in fast.class_weights().iter().enumerate() {
        let Some(walk) = &cells.classes[c] else {
            continue;
        };
        let [into_m1, into_m2] = &tables[c];
        // Map 2 → map 1: a slice of m1's table per cell and row (in a wide box, of the table
        // less the outside cap, which is 0 on and beyond its outermost ring: only the part of
        // each slice inside the ring is added, and every cell's cap once at the end).
        acc.fill(T::default());
        let landings = walk.from2.iter().map(|&[i, j]| {
            let u = t21.apply(i as f64, j as f64);
            [floor_to_i64(u[0]) + a0, floor_to_i64(u[1]) + b0]
        });
        if skip_cap {
            let less = into_m1.less_beyond();
            for [x, y] in landings {
                let (rows, columns) = (into_m1.inside_rows(y, nb), into_m1.inside_columns(x, na));
                if rows.is_empty() || columns.is_empty() {
                    continue;
                }
                let (n, stride) = (columns.len(), into_m1.row_stride());
                let mut start = into_m1.index(x + columns.start as i64, y + rows.start as i64);
                for row in rows {
                    add_to(
                        &mut acc[row * na + columns.start..][..n],
                        &less[start..][..n],
                    );
                    start += stride;
                }
            }
            let caps = into_m1.beyond().times(walk.from2.len() as u32);
            acc.iter_mut().for_each(|s| *s += caps);
        } else {
            // Row by row of translations, each row's sums gathered over every cell in turn:
            // first the cells whose every slice lies inside the table's outermost ring (by
            // where their first slice starts), then the others, row by row as they fall.
            let (mut whole, mut edge) = (Vec::new(), Vec::new());
            for [x, y] in landings {
                let inside = into_m1.inside_rows(y, nb) == (0..nb)
                    && into_m1.inside_columns(x, na) == (0..na);
                match inside {
                    true => whole.push(into_m1.index(x, y)),
                    false => edge.push([x, y]),
                }
            }
            let (values, stride) = (into_m1.values(), into_m1.row_stride());
            let beyond = into_m1.beyond();
            let mut crossing = vec![T::default(); na];
            for (row, slot) in acc.chunks_exact_mut(na).enumerate() {
                let down = row * stride;
                accumulate_row(slot, &whole, |sums, start| {
                    add_to(sums, &values[start + down..][..sums.len()]);
                });
                accumulate_row(slot, &edge, |sums, [x, y]| {
                    let y = y + row as i64;
                    if let Some(values) = into_m1.row_inside(x, y, sums.len()) {
                        add_to(sums, values);
                    } else if into_m1.row_beyond(x, y, sums.len()) {
                        sums.iter_mut().for_each(|s| *s += beyond);
                    } else {
                        // Crossing the table's edge (rare): through a separate row, so that
                        // `sums` need not leave registers.
                        let crossing = &mut crossing[..sums.len()];
                        copy_crossing_row(into_m1, crossing, x, y);
                        add_to(sums, crossing);
                    }
                });
            }
        }
        for (p, &s) in psi.iter_mut().zip(&acc) {
            let s = into_m1.distance(s);
            *p += w * fast.class_term(s, walk.from2.len(), m1.classes[c].count);
        }
        // Map 1 → map 2: F over the offsets z = q − (a, b) the box reaches, z_x reversed, as
        // prefix sums along its rows of F − cap: a run of cells `i ..= i + len − 1` of a row
        // reads, at translation `a`, `len` consecutive entries ending at the column of cell `i`
        // shifted by `a`, whose sum is a difference of two prefix sums (plus `len` caps, added
        // for every cell at the end). A wide box adds only where the run's entries reach the
        // row's varying columns (elsewhere F − cap is 0).
        acc.fill(T::default());
        if let Some(spans) = &walk.offsets {
            let f = OffsetTable::new(spans, &t12, into_m2, skip_cap);
            let pw = f.width + 1;
            if skip_cap {
                for &[i, j, len] in &walk.runs1 {
                    let (c, len) = (f.column(i - a0), len as usize);
                    for (row, slot) in acc.chunks_exact_mut(na).enumerate() {
                        let r = f.row(j - b0 - row as i64);
                        let [first, end] = f.varying_for_run(r, c, len, na);
                        let p = &f.prefix[r * pw..][..pw];
                        let (hi, lo) = (&p[c + 1..], &p[c + 1 - len..]);
                        add_differences(&mut slot[first..end], &hi[first..end], &lo[first..end]);
                    }
                }
            } else {
                // Row by row as above; a run's prefix sums for translation row `r` start `r`
                // offset rows before its sums for row 0.
                let ends: Vec<[usize; 2]> = (walk.runs1.iter())
                    .map(|&[i, j, len]| [f.row(j - b0) * pw + f.column(i - a0) + 1, len as usize])
                    .collect();
                for (row, slot) in acc.chunks_exact_mut(na).enumerate() {
                    let back = row * pw;
                    accumulate_row(slot, &ends, |sums, [end, len]| {
                        let n = sums.len();
                        let end = end - back;
                        add_differences(sums, &f.prefix[end..][..n], &f.prefix[end - len..][..n]);
                    });
                }
            }
            let caps = into_m2.beyond().times(walk.from1.len() as u32);
            acc.iter_mut().for_each(|s| *s += caps);
        }
        for (p, &s) in psi.iter_mut().zip(&acc) {
            let s = into_m2.distance(s);
            *p += w * fast.class_term(s, walk.from1.len(), m2.classes[c].count);
        }
    }
    psi
}

/// Boxes of at least this many translations along `a` are *wide*: correlated through the
/// tables less the outside cap, each slice only where it lies on the table; narrower boxes sum
/// whole rows of translations in registers. Measured (`mapmerge merge a.yaml b.yaml --json`,
/// key `stages`, medians of 6 and 3 interleaved runs, 2026-12-18): summing the coarse scan of
/// the development set's Carpin robot0–robot1 pair (a whole coarse lattice 120 translations
/// wide) as narrow boxes takes 2.2 times as long, and the 9-wide windows as wide boxes take
/// 1.24 times as long there and 1.37 times on the E5 building pair.
const SKIP_CAP_FROM: usize = 32;

/// The width of the finer levels' windows, in translations (± [`COARSE_WINDOW_CELLS`] cells of
/// the coarser level, 9): rows this wide are summed in a local array, which the compiler keeps
/// in registers.
const WINDOW_WIDTH: usize = 2 * (2.0 * COARSE_WINDOW_CELLS) as usize + 1;

/// Adds `add(sums, item)` for each of `items` in turn to one row of a correlation's sums,
/// `slot`. Each sum receives the same additions in the same order whether the row is summed in
/// place or, when it is [`WINDOW_WIDTH`] wide, in a local copy: the results are identical.
#[inline(always)]
fn accumulate_row<T: Sum, I: Copy>(slot: &mut [T], items: &[I], mut add: impl FnMut(&mut [T], I)) {
    if let Ok(row) = <&mut [T; WINDOW_WIDTH]>::try_from(&mut *slot) {
        let mut sums = *row;
        for &item in items {
            add(&mut sums, item);
        }
        *row = sums;
    } else {
        for &item in items {
            add(slot, item);
        }
    }
}

/// [`ClampedTable::copy_row`] out of line, for the rare rows that cross the table's edge: it
/// keeps [`accumulate_row`]'s loop small enough to be inlined.
#[cold]
#[inline(never)]
fn copy_crossing_row<T: Sum>(table: &ClampedTable<T>, out: &mut [T], x: i64, y: i64) {
    table.copy_row(out, x, y);
}

/// Adds `hi − lo` to `sums`, element by element.
#[inline(always)]
fn add_differences<T: Sum>(sums: &mut [T], hi: &[T], lo: &[T]) {
    for ((s, &h), &l) in sums.iter_mut().zip(hi).zip(lo) {
        *s += h - l;
    }
}

/// Adds `values` to `sums`, element by element.
#[inline(always)]
fn add_to<T: Sum>(sums: &mut [T], values: &[T]) {
    for (s, &v) in sums.iter_mut().zip(values) {
        *s += v;
    }
}

/// The offsets `z = q − (a, b)` of a class's cells `q` of map 1 and a box's translations:
/// their bounding box, row-major in `z_y`, reversed in `z_x` (see the module docs), and per
/// row the disjoint spans of `z_x` some cell reaches (the union of the cells' rows dilated by
/// the box): for a small box over a large map's walls, a fraction of the bounding box.
struct OffsetSpans {
    width: usize,
    /// The largest `z_x` and the smallest `z_y`.
    zx_max: i64,
    zy_min: i64,
    /// Per row from `zy_min`, the spans `[first, last]` of `z_x` reached, ascending.
    rows: Vec<Vec<[i64; 2]>>,
}

impl OffsetSpans {
    /// The offsets of `cells` (row by row, as a class's runs give them) over `bx`; `None`
    /// without cells.
    fn new(cells: &[[i64; 2]], bx: TranslationBox) -> Option<OffsetSpans> {
        let (i_lo, i_hi) = cells.iter().fold((i64::MAX, i64::MIN), |(lo, hi), c| {
            (lo.min(c[0]), hi.max(c[0]))
        });
        let (j_lo, j_hi) = cells.iter().fold((i64::MAX, i64::MIN), |(lo, hi), c| {
            (lo.min(c[1]), hi.max(c[1]))
        });
        if cells.is_empty() {
            return None;
        }
        let (a0, a1) = (bx.a[0] as i64, bx.a[1] as i64);
        let (b0, b1) = (bx.b[0] as i64, bx.b[1] as i64);
        let (zx_min, zx_max) = (i_lo - a1, i_hi - a0);
        let (zy_min, zy_max) = (j_lo - b1, j_hi - b0);
        // The cells as runs of consecutive columns, per row.
        let mut runs: Vec<Vec<[i64; 2]>> = vec![Vec::new(); (j_hi - j_lo + 1) as usize];
        for &[i, j] in cells {
            let row = &mut runs[(j - j_lo) as usize];
            match row.last_mut() {
                Some(run) if run[1] + 1 == i => run[1] = i,
                _ => row.push([i, i]),
            }
        }
        let rows = (zy_min..=zy_max)
            .map(|zy| {
                // Offset row z_y is read by the cells of rows z_y + b0 ..= z_y + b1, a run
                // [i, i'] at z_x in [i − a1, i' − a0]: their union, as disjoint spans.
                let (first, last) = ((zy + b0).max(j_lo), (zy + b1).min(j_hi));
                let mut spans: Vec<[i64; 2]> = (first..=last)
                    .flat_map(|j| runs[(j - j_lo) as usize].iter())
                    .map(|r| [r[0] - a1, r[1] - a0])
                    .collect();
                spans.sort_unstable();
                let mut merged: Vec<[i64; 2]> = Vec::with_capacity(spans.len());
                for span in spans {
                    match merged.last_mut() {
                        Some(last) if span[0] <= last[1] + 1 => last[1] = last[1].max(span[1]),
                        _ => merged.push(span),
                    }
                }
                merged
            })
            .collect();
        Some(OffsetSpans {
            width: (zx_max - zx_min + 1) as usize,
            zx_max,
            zy_min,
            rows,
        })
    }
}

/// `F[z] = D2(⌊t(z)⌋)` over [`OffsetSpans`]' bounding box, looked up only inside its spans,
/// held as prefix sums of `F − C` (`C` the outside cap) along each span of each row.
struct OffsetTable<T> {
    /// Per row `width + 1` sums: within a span of columns `s ..= e`, entry `x` in `s ..= e + 1`
    /// the sum of entries `s .. x` of `F − C` (the entries outside the spans are never read).
    prefix: Vec<T>,
    /// Per row, the columns `[first, end)` outside which every entry is the outside cap
    /// (`[0, 0]`: all of them).
    varying: Vec<[usize; 2]>,
    width: usize,
    /// The largest `z_x` and the smallest `z_y`.
    zx_max: i64,
    zy_min: i64,
}

impl<T: Sum> OffsetTable<T> {
    /// The table over `spans` of `table` seen through `t`, with each row's varying columns
    /// when `track` (else every row's are all of it).
    fn new(
        spans: &OffsetSpans,
        t: &CellTransform,
        table: &ClampedTable<T>,
        track: bool,
    ) -> OffsetTable<T> {
        let (width, zx_max, zy_min) = (spans.width, spans.zx_max, spans.zy_min);
        let beyond = table.beyond();
        let mut prefix = vec![T::default(); (width + 1) * spans.rows.len()];
        let mut varying = vec![if track { [0, 0] } else { [0, width] }; spans.rows.len()];
        for (r, row_spans) in spans.rows.iter().enumerate() {
            // Along a row z_x falls by one per entry, so the landing position moves by
            // −(cos, sin): stepped in fixed point from the row's start over every entry (the
            // same position, bit for bit, wherever a span starts; integer steps cost a fraction
            // of float ones and a floor), looked up only inside the spans.
            let zy = zy_min + r as i64;
            let u0 = t.apply(zx_max as f64, zy as f64);
            let mut u = [floor_to_i64(u0[0] * FIX), floor_to_i64(u0[1] * FIX)];
            let step = [floor_to_i64(t.cos * FIX), floor_to_i64(t.sin * FIX)];
            let sums = &mut prefix[r * (width + 1)..][..width + 1];
            let mut n = 0;
            for span in row_spans.iter().rev() {
                let (start, end) = ((zx_max - span[1]) as usize, (zx_max - span[0]) as usize);
                while n < start {
                    u[0] -= step[0];
                    u[1] -= step[1];
                    n += 1;
                }
                // A run's entries lie within one span: the sums start again at 0 at each span
                // (only differences within a span are read). Exact: in f64 the entries and
                // their sums are multiples of the f32 distances' finest step far below 2⁵³ of
                // it; in quanta whole numbers (wrapping, every difference read in range).
                let mut total = T::default();
                sums[start] = total;
                for (m, sum) in sums[start + 1..=end + 1].iter_mut().enumerate() {
                    let v = table.get(u[0] >> 32, u[1] >> 32);
                    if track && v != beyond {
                        let column = start + m;
                        let [first, last] = &mut varying[r];
                        if *first == *last {
                            *first = column;
                        }
                        *last = column + 1;
                    }
                    total += v - beyond;
                    *sum = total;
                    u[0] -= step[0];
                    u[1] -= step[1];
                }
                n = end + 1;
            }
        }
        OffsetTable {
            prefix,
            varying,
            width,
            zx_max,
            zy_min,
        }
    }

    /// Of the translations `a` in `0 .. na` of a run of `len` cells whose first cell's column
    /// is `c` (its entries at `a`: columns `c + a − len + 1 ..= c + a`), the range
    /// `[first, end)` whose entries reach row `r`'s varying columns (the others read only the
    /// outside cap).
    #[inline(always)]
    fn varying_for_run(&self, r: usize, c: usize, len: usize, na: usize) -> [usize; 2] {
        let [v0, v1] = self.varying[r];
        if v0 == v1 {
            return [0, 0];
        }
        let first = v0.saturating_sub(c).min(na);
        [first, (v1 + len - 1).saturating_sub(c).clamp(first, na)]
    }

    /// The row of offset row `z_y`.
    #[inline(always)]
    fn row(&self, z_y: i64) -> usize {
        (z_y - self.zy_min) as usize
    }

    /// The column of cell column `i − a0` at translation `a = a0`: at `a0 + n` the cell reads
    /// column `+ n`.
    #[inline(always)]
    fn column(&self, i_minus_a0: i64) -> usize {
        (self.zx_max - i_minus_a0) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metric::{DistanceKind, Objective};
    use crate::search::SearchSpace;
    use crate::search::clamped::clamped_tables;

    /// The correlation of rotation `k` over the translations of `cells`.
    fn correlation<'a, T>(
        fast: &'a FastPsi,
        tables: &'a ClampedTables<T>,
        lattice: &'a Lattice,
        k: usize,
        cells: &'a CorrelationCells,
    ) -> Correlation<'a, T> {
        Correlation {
            fast,
            tables,
            lattice,
            k,
            cells,
        }
    }

    /// The correlation computes the fast ψ of the lattice poses (up to landing cells within
    /// rounding of a cell edge), on the whole lattice and on a box inside it.
    #[test]
    fn correlation_matches_the_fast_psi() {
        let (m1, m2) = crate::search::testing::views_of_rooms();
        for weights in [[1.0, 1.0], [0.0, 1.0]] {
            let fast = FastPsi::build(&m1, &m2, DistanceKind::Euclidean, 4.0, Some(2.0))
                .unwrap()
                .with_class_weights(weights)
                .unwrap();
            let tables = clamped_tables::<f64>(&fast).expect("overlap-aware and capped");
            let lattice = Lattice::new(&SearchSpace::for_maps(&m1, &m2), &m1, &m2);
            // The whole lattice skips the cap, the inner box adds it.
            let inner = TranslationBox {
                a: [3, 3 + (lattice.nx / 3).min(SKIP_CAP_FROM - 2)],
                b: [5, 5 + lattice.ny / 4],
            };
            assert!(TranslationBox::all(&lattice).na() >= SKIP_CAP_FROM);
            assert!(inner.na() < SKIP_CAP_FROM);
            let (mut close, mut total) = (0, 0);
            for k in (0..lattice.ntheta).step_by(7) {
                for bx in [TranslationBox::all(&lattice), inner] {
                    let cells = CorrelationCells::new(&fast, bx, 1);
                    let psi = correlate(&correlation(&fast, &tables, &lattice, k, &cells));
                    assert_eq!(psi.len(), bx.na() * bx.nb());
                    for b in bx.b[0]..=bx.b[1] {
                        for a in bx.a[0]..=bx.a[1] {
                            let got = psi[(b - bx.b[0]) * bx.na() + a - bx.a[0]];
                            let exact = fast.evaluate(&lattice.pose(k, a, b)).psi;
                            total += 1;
                            if (got - exact).abs() <= 1e-9 * exact.max(1.0) {
                                close += 1;
                            } else {
                                assert!((got - exact).abs() < 0.05 * exact.max(1.0));
                            }
                        }
                    }
                }
            }
            assert!(
                close as f64 >= 0.98 * total as f64,
                "{close} of {total} equal"
            );
        }
    }

    /// Where every distance beyond 0 is capped (caps below a cell, as at the coarsest levels),
    /// the tables are a few multiples of one quantum, and the correlation summed in [`Quanta`]
    /// is the exact one, bit for bit, on the whole lattice and on a box inside it, with both
    /// classes and with one.
    #[test]
    fn a_correlation_in_quanta_is_the_exact_one() {
        let (m1, m2) = crate::search::testing::views_of_rooms();
        for weights in [[1.0, 1.0], [0.0, 1.0]] {
            let fast = FastPsi::build(&m1, &m2, DistanceKind::Euclidean, 0.75, Some(0.375))
                .unwrap()
                .with_class_weights(weights)
                .unwrap();
            let exact = clamped_tables::<f64>(&fast).unwrap();
            let quanta = crate::search::clamped::quantized_tables(&fast).expect("quantized");
            let lattice = Lattice::new(&SearchSpace::for_maps(&m1, &m2), &m1, &m2);
            let inner = TranslationBox {
                a: [3, 3 + (lattice.nx / 3).min(SKIP_CAP_FROM - 2)],
                b: [5, 5 + lattice.ny / 4],
            };
            for k in (0..lattice.ntheta).step_by(9) {
                for bx in [TranslationBox::all(&lattice), inner] {
                    let cells = CorrelationCells::new(&fast, bx, 1);
                    let want = correlate(&correlation(&fast, &exact, &lattice, k, &cells));
                    let got = correlate(&correlation(&fast, &quanta, &lattice, k, &cells));
                    assert_eq!(got, want, "rotation {k}, box {bx:?}");
                    let portable =
                        correlate_body(&correlation(&fast, &quanta, &lattice, k, &cells));
                    assert_eq!(got, portable);
                }
            }
        }
    }

    /// The AVX2 build of the body gives the same bits as the portable one.
    #[test]
    fn avx2_and_portable_correlations_are_identical() {
        let (m1, m2) = crate::search::testing::views_of_rooms();
        let fast = FastPsi::build(&m1, &m2, DistanceKind::Euclidean, 4.0, Some(2.0)).unwrap();
        let tables = clamped_tables::<f64>(&fast).unwrap();
        let lattice = Lattice::new(&SearchSpace::for_maps(&m1, &m2), &m1, &m2);
        for k in (0..lattice.ntheta).step_by(5) {
            let cells = CorrelationCells::new(&fast, TranslationBox::all(&lattice), 1);
            let portable = correlate_body(&correlation(&fast, &tables, &lattice, k, &cells));
            assert_eq!(
                correlate(&correlation(&fast, &tables, &lattice, k, &cells)),
                portable
            );
        }
    }
}
