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
//! Summing slices into per-translation accumulators costs one vector addition per cell and
//! several translations, instead of one scattered load per cell and translation. Sums of f32
//! distances in f64 are exact, so the order of the additions does not change them (in f32,
//! [`Sum`], they are rounded: for correlations that only rank poses); landing cells are computed in
//! f64 (`⌊t(z)⌋`, stepped along rows), which can differ from [`FastPsi`]'s fixed-point walk
//! where a position falls within rounding of a cell edge, so a pose chosen from a correlation
//! is evaluated with the objective before it is reported.

use super::clamped::{ClampedTable, ClampedTables, Sum};
use super::lattice::Lattice;
use crate::metric::FastPsi;
use crate::metric::floor_to_i64;
use crate::metric::psi::CellTransform;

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
/// `bx`, each class term from every `stride`-th cell of each map (1: all of them, the function
/// [`FastPsi`] computes up to landing cells within rounding of a cell edge).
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
    /// The translations.
    pub bx: TranslationBox,
    /// Every this-many-th cell counts.
    pub stride: usize,
}

/// ψ of `correlation` at every translation of its box, indexed `(b − b0)·na + (a − a0)`.
///
/// On x86-64 CPUs with AVX2 the same code runs compiled for AVX2 (chosen at run time): the
/// additions are the same, element by element, so the result is bit-identical.
pub fn correlate<T: Sum>(correlation: &Correlation<'_, T>) -> Vec<f64> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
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
        bx,
        stride,
    } = correlation;
    let (m1, m2) = (fast.map1(), fast.map2());
    let pose = lattice.pose(k, 0, 0);
    let t21 = CellTransform::new(m2, m1, &pose);
    let t12 = CellTransform::new(m1, m2, &pose.inverse());
    let (na, nb) = (bx.na(), bx.nb());
    let (a0, b0) = (bx.a[0] as i64, bx.b[0] as i64);
    let mut psi = vec![0.0f64; na * nb];
    let mut acc = vec![T::default(); na * nb];
    let stride = stride.max(1);
    let cells = |runs: &[crate::metric::psi::Run]| -> Vec<[i64; 2]> {
        runs.iter()
            .flat_map(|r| (0..r.len).map(move |d| [(r.i0 + d) as i64, r.j as i64]))
            .step_by(stride)
            .collect()
    };
    for (c, &w) in fast.class_weights().iter().enumerate() {
        if w == 0.0 {
            continue;
        }
        let [into_m1, into_m2] = &tables[c];
        // Map 2 → map 1: a slice of m1's table per cell and row.
        acc.fill(T::default());
        let from2 = cells(&m2.classes[c].runs);
        for &[i, j] in &from2 {
            let u = t21.apply(i as f64, j as f64);
            let (x, y) = (floor_to_i64(u[0]) + a0, floor_to_i64(u[1]) + b0);
            for (row, slot) in acc.chunks_exact_mut(na).enumerate() {
                into_m1.add_row(slot, x, y + row as i64);
            }
        }
        for (p, &s) in psi.iter_mut().zip(&acc) {
            *p += w * fast.class_term(s.to_f64(), from2.len(), m1.classes[c].count);
        }
        // Map 1 → map 2: F over the offsets z = q − (a, b) the box reaches, z_x reversed.
        acc.fill(T::default());
        let from1 = cells(&m1.classes[c].runs);
        if let Some(f) = OffsetTable::new(&from1, bx, &t12, into_m2) {
            for &[i, j] in &from1 {
                for (row, slot) in acc.chunks_exact_mut(na).enumerate() {
                    let z_y = j - b0 - row as i64;
                    let start = f.index(i - a0, z_y);
                    for (s, &v) in slot.iter_mut().zip(&f.values[start..start + na]) {
                        *s += v;
                    }
                }
            }
        }
        for (p, &s) in psi.iter_mut().zip(&acc) {
            *p += w * fast.class_term(s.to_f64(), from1.len(), m2.classes[c].count);
        }
    }
    psi
}

/// `F[z] = D2(⌊t(z)⌋)` over the offsets `z = q − (a, b)` of the cells `q` and the box's
/// translations, row-major in `z_y`, reversed in `z_x` (see the module docs). Only the
/// offsets some cell reaches are looked up (the others stay 0 and are never read): for a
/// small box over a large map's walls, a fraction of the offsets' bounding box.
struct OffsetTable<T> {
    values: Vec<T>,
    width: usize,
    /// The largest `z_x` and the smallest `z_y`.
    zx_max: i64,
    zy_min: i64,
}

impl<T: Sum> OffsetTable<T> {
    fn new(
        cells: &[[i64; 2]],
        bx: TranslationBox,
        t: &CellTransform,
        table: &ClampedTable<T>,
    ) -> Option<OffsetTable<T>> {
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
        let width = (zx_max - zx_min + 1) as usize;
        // The cells as runs of consecutive columns, per row (cells come row by row).
        let mut rows: Vec<Vec<[i64; 2]>> = vec![Vec::new(); (j_hi - j_lo + 1) as usize];
        for &[i, j] in cells {
            let row = &mut rows[(j - j_lo) as usize];
            match row.last_mut() {
                Some(run) if run[1] + 1 == i => run[1] = i,
                _ => row.push([i, i]),
            }
        }
        let mut values = vec![T::default(); width * (zy_max - zy_min + 1) as usize];
        let mut spans: Vec<[i64; 2]> = Vec::new();
        for zy in zy_min..=zy_max {
            // Offset row z_y is read by the cells of rows z_y + b0 ..= z_y + b1, a run
            // [i, i'] at z_x in [i − a1, i' − a0]: their union, as disjoint spans.
            spans.clear();
            let (first, last) = ((zy + b0).max(j_lo), (zy + b1).min(j_hi));
            for j in first..=last {
                spans.extend(
                    rows[(j - j_lo) as usize]
                        .iter()
                        .map(|r| [r[0] - a1, r[1] - a0]),
                );
            }
            spans.sort_unstable();
            let mut merged = 0;
            for k in 0..spans.len() {
                if merged > 0 && spans[k][0] <= spans[merged - 1][1] + 1 {
                    spans[merged - 1][1] = spans[merged - 1][1].max(spans[k][1]);
                } else {
                    spans[merged] = spans[k];
                    merged += 1;
                }
            }
            // Along a row z_x falls by one per entry, so the landing position moves by
            // −(cos, sin): stepped from the row's start over every entry (the same position,
            // bit for bit, wherever a span starts), looked up only inside the spans.
            let row = &mut values[(zy - zy_min) as usize * width..][..width];
            let mut u = t.apply(zx_max as f64, zy as f64);
            let mut n = 0;
            for span in spans[..merged].iter().rev() {
                let (start, end) = ((zx_max - span[1]) as usize, (zx_max - span[0]) as usize);
                while n < start {
                    u[0] -= t.cos;
                    u[1] -= t.sin;
                    n += 1;
                }
                for v in &mut row[start..=end] {
                    *v = table.get(floor_to_i64(u[0]), floor_to_i64(u[1]));
                    u[0] -= t.cos;
                    u[1] -= t.sin;
                }
                n = end + 1;
            }
        }
        Some(OffsetTable {
            values,
            width,
            zx_max,
            zy_min,
        })
    }

    /// Where the slice of cell column `i − a0` in offset row `z_y` starts: `F[i − a0 − n, z_y]`
    /// for `n = 0, 1, …` follow it.
    #[inline(always)]
    fn index(&self, i_minus_a0: i64, z_y: i64) -> usize {
        ((z_y - self.zy_min) * self.width as i64 + self.zx_max - i_minus_a0) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metric::{DistanceKind, Objective};
    use crate::search::SearchSpace;
    use crate::search::clamped::clamped_tables;

    /// The correlation of rotation `k` over `bx`, from every cell.
    fn correlation<'a, T>(
        fast: &'a FastPsi,
        tables: &'a ClampedTables<T>,
        lattice: &'a Lattice,
        k: usize,
        bx: TranslationBox,
    ) -> Correlation<'a, T> {
        Correlation {
            fast,
            tables,
            lattice,
            k,
            bx,
            stride: 1,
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
            let rounded = clamped_tables::<f32>(&fast).expect("overlap-aware and capped");
            let lattice = Lattice::new(&SearchSpace::for_maps(&m1, &m2), &m1, &m2);
            let inner = TranslationBox {
                a: [3, 3 + lattice.nx / 3],
                b: [5, 5 + lattice.ny / 4],
            };
            let (mut close, mut total) = (0, 0);
            for k in (0..lattice.ntheta).step_by(7) {
                for bx in [TranslationBox::all(&lattice), inner] {
                    let psi = correlate(&correlation(&fast, &tables, &lattice, k, bx));
                    assert_eq!(psi.len(), bx.na() * bx.nb());
                    // Adding in f32 rounds, by less than 10⁻⁵ of ψ.
                    let psi32 = correlate(&correlation(&fast, &rounded, &lattice, k, bx));
                    for (a, b) in psi.iter().zip(&psi32) {
                        assert!((a - b).abs() <= 1e-5 * a.max(1.0), "{a} vs {b}");
                    }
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

    /// The AVX2 build of the body gives the same bits as the portable one.
    #[test]
    fn avx2_and_portable_correlations_are_identical() {
        let (m1, m2) = crate::search::testing::views_of_rooms();
        let fast = FastPsi::build(&m1, &m2, DistanceKind::Euclidean, 4.0, Some(2.0)).unwrap();
        let tables = clamped_tables::<f64>(&fast).unwrap();
        let rounded = clamped_tables::<f32>(&fast).unwrap();
        let lattice = Lattice::new(&SearchSpace::for_maps(&m1, &m2), &m1, &m2);
        for k in (0..lattice.ntheta).step_by(5) {
            let bx = TranslationBox::all(&lattice);
            let portable = correlate_body(&correlation(&fast, &tables, &lattice, k, bx));
            assert_eq!(
                correlate(&correlation(&fast, &tables, &lattice, k, bx)),
                portable
            );
            let portable = correlate_body(&correlation(&fast, &rounded, &lattice, k, bx));
            assert_eq!(
                correlate(&correlation(&fast, &rounded, &lattice, k, bx)),
                portable
            );
        }
    }
}
