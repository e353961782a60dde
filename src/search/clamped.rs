//! The clamped distance tables of the correlations (beyond the paper): a map's distance map
//! extended past its grid by a ring that holds the outside cap, so that a lookup anywhere is
//! one clamped index. The correlation and branch-and-bound's pooled bounds read them.

use crate::metric::{DistanceMap, FastPsi};

/// The number type a correlation adds in: `f64` (sums of f32 distances in f64 are exact: the
/// fast ψ's values), `f32` (twice the lanes per vector addition, rounded: what a coarse pass
/// that only ranks poses uses) or [`Quanta`] (whole multiples of a table's quantum in 16-bit
/// lanes: four times f64's lanes, exact, for tables of few distinct values).
pub trait Sum:
    Copy
    + Default
    + PartialEq
    + std::ops::AddAssign
    + std::ops::Sub<Output = Self>
    + Send
    + Sync
    + 'static
{
    /// The value as f64, in the units of its table ([`ClampedTable::distance`] converts to
    /// cells).
    fn to_f64(self) -> f64;
    /// `n` times this value (exact in f64 for an f32 value and `n < 2²⁹`; for [`Quanta`]
    /// within the range its tables are made for).
    fn times(self, n: u32) -> Self;
}

/// A float [`Sum`]: holds a distance itself.
pub trait FloatSum: Sum {
    /// A distance in this type.
    fn of(d: f32) -> Self;
}

impl Sum for f64 {
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn times(self, n: u32) -> f64 {
        self * n as f64
    }
}

impl FloatSum for f64 {
    #[inline(always)]
    fn of(d: f32) -> f64 {
        d as f64
    }
}

impl Sum for f32 {
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn times(self, n: u32) -> f32 {
        self * n as f32
    }
}

impl FloatSum for f32 {
    #[inline(always)]
    fn of(d: f32) -> f32 {
        d
    }
}

/// A whole number of a table's quantum, in 16 bits: a [`Sum`] for tables whose every value is
/// a small multiple of one quantum (the coarsest levels of the merge's ψ, whose distances
/// beyond 0 are all capped: 0, the unknown cap and the cap). Its sums are exact (whole numbers)
/// and take a quarter of f64's bits, so a vector addition adds 16 of them. Additions wrap: the
/// tables are made only where no sum can exceed `u16::MAX` ([`quantized_tables`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[repr(transparent)]
pub struct Quanta(u16);

impl std::ops::AddAssign for Quanta {
    #[inline(always)]
    fn add_assign(&mut self, other: Quanta) {
        self.0 = self.0.wrapping_add(other.0);
    }
}

impl std::ops::Sub for Quanta {
    type Output = Quanta;
    #[inline(always)]
    fn sub(self, other: Quanta) -> Quanta {
        Quanta(self.0.wrapping_sub(other.0))
    }
}

impl Sum for Quanta {
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self.0 as f64
    }
    #[inline(always)]
    fn times(self, n: u32) -> Quanta {
        Quanta(self.0.wrapping_mul(n as u16))
    }
}

/// A distance map looked up anywhere: [`DistanceMap::get_extended`] over the grid grown by
/// `cap + 1` cells on every side, so that the outermost ring holds the outside cap, which is
/// what every cell beyond it costs; a lookup clamps its cell into the table.
pub struct ClampedTable<T> {
    values: Vec<T>,
    /// The distance, in cells, of one unit of a value (1 for float values).
    unit: f64,
    /// Width of the table.
    width: i64,
    /// The lowest column (and row) of the table, in the grid's cells.
    lo: i64,
    /// The highest column and row of the table, in the grid's cells.
    hi: [i64; 2],
}

impl<T: FloatSum> ClampedTable<T> {
    /// The table of `map`, or `None` if its outside cap is not finite (then a cell far off
    /// the grid costs its distance, which no ring holds).
    pub fn new(map: &DistanceMap) -> Option<ClampedTable<T>> {
        let cap = map.outside_cap();
        if !cap.is_finite() {
            return None;
        }
        let ring = cap.ceil().max(0.0) as i64 + 1;
        let (w, h) = (map.width() as i64, map.height() as i64);
        let values = (-ring..h + ring)
            .flat_map(|j| (-ring..w + ring).map(move |i| T::of(map.get_extended(i, j))))
            .collect();
        Some(ClampedTable {
            values,
            unit: 1.0,
            width: w + 2 * ring,
            lo: -ring,
            hi: [w + ring - 1, h + ring - 1],
        })
    }
}

/// Distinct values a table may hold to be quantized (more: it stays in floats).
const QUANTIZED_VALUES: usize = 8;

impl ClampedTable<f32> {
    /// The table in [`Quanta`] of the largest quantum `q` (its smallest nonzero value divided
    /// by 1, 2, 3 or 4) of which every value is a whole multiple, exactly, if the table holds at
    /// most [`QUANTIZED_VALUES`] distinct values and the sum of `cells` of its largest value
    /// fits in 16 bits; else `None`. A sum of its values times `q` is then the same sum of the
    /// f32 table's values, exactly (what an f64 sum of them gives).
    pub fn quantized(&self, cells: usize) -> Option<ClampedTable<Quanta>> {
        let mut distinct: Vec<f32> = Vec::with_capacity(QUANTIZED_VALUES);
        for &v in &self.values {
            if !distinct.contains(&v) {
                if distinct.len() == QUANTIZED_VALUES {
                    return None;
                }
                distinct.push(v);
            }
        }
        let smallest = distinct
            .iter()
            .copied()
            .filter(|&v| v > 0.0)
            .reduce(f32::min);
        let Some(smallest) = smallest else {
            // Every value 0 (one quantum of a cell: the sums are 0 whatever it is).
            return Some(self.in_quanta(1.0, |_| Some(0)));
        };
        let largest = distinct.iter().copied().fold(0.0f32, f32::max);
        (1..=4u16).find_map(|m| {
            let q = smallest / m as f32;
            let quanta = |v: f32| {
                // Exact in f64: a 16-bit whole number times a 24-bit mantissa.
                let k = (v / q).round();
                let exact = k as f64 * q as f64 == v as f64;
                (exact && k >= 0.0 && k <= u16::MAX as f32).then_some(k as u16)
            };
            let most = quanta(largest)? as usize;
            if most.checked_mul(cells)? > u16::MAX as usize {
                return None;
            }
            distinct
                .iter()
                .all(|&v| quanta(v).is_some())
                .then(|| self.in_quanta(q, quanta))
        })
    }

    /// The table with each value `v` as `quanta(v)` units of `q`; `quanta` is `Some` for
    /// every value.
    fn in_quanta(&self, q: f32, quanta: impl Fn(f32) -> Option<u16>) -> ClampedTable<Quanta> {
        ClampedTable {
            values: (self.values.iter())
                .map(|&v| Quanta(quanta(v).expect("checked for every distinct value")))
                .collect(),
            unit: q as f64,
            width: self.width,
            lo: self.lo,
            hi: self.hi,
        }
    }
}

impl<T: Sum> ClampedTable<T> {
    /// A sum of this table's values in cells: the sum itself for a float table, its whole
    /// number of quanta times the quantum for a [`Quanta`] table.
    #[inline(always)]
    pub fn distance(&self, sum: T) -> f64 {
        sum.to_f64() * self.unit
    }

    /// What every cell on the table's outermost ring and beyond it costs: the outside cap.
    pub fn beyond(&self) -> T {
        self.values[0]
    }

    /// The table's lowest column and row (the same) and its highest column and row, in the
    /// grid's cells: cells outside `(lo, hi)` (exclusive) cost [`ClampedTable::beyond`].
    pub fn extent(&self) -> (i64, [i64; 2]) {
        (self.lo, self.hi)
    }

    /// The largest distance in the table (every lookup is at most this).
    pub fn largest(&self) -> f64 {
        (self.values.iter())
            .map(|&v| self.distance(v))
            .fold(0.0, f64::max)
    }

    /// The extended distance of cell `(i, j)`.
    #[inline(always)]
    pub fn get(&self, i: i64, j: i64) -> T {
        let x = i.clamp(self.lo, self.hi[0]) - self.lo;
        let y = j.clamp(self.lo, self.hi[1]) - self.lo;
        self.values[(y * self.width + x) as usize]
    }

    /// Writes the distances of cells `(x0 + n, y)`, `n = 0 .. out.len()`, to `out` (cells left
    /// and right of the table cost what its first and last columns hold, the cap).
    pub fn copy_row(&self, out: &mut [T], x0: i64, y: i64) {
        out.fill(T::default());
        self.add_row(out, x0, y);
    }

    /// Adds the distances of cells `(x0 + n, y)`, `n = 0 .. acc.len()`, to `acc`: the cells
    /// off the table (and on its outermost ring) cost the cap, [`ClampedTable::beyond`].
    #[inline(always)]
    pub(crate) fn add_row(&self, acc: &mut [T], x0: i64, y: i64) {
        let [first, end] = self.add_row_inside(acc, x0, y);
        let beyond = self.beyond();
        acc[..first].iter_mut().for_each(|s| *s += beyond);
        acc[end..].iter_mut().for_each(|s| *s += beyond);
    }

    /// The `r` in `0 .. n` whose row `y0 + r` lies strictly inside the table's outermost ring
    /// (every cell of the other rows costs [`ClampedTable::beyond`]).
    #[inline(always)]
    pub(crate) fn inside_rows(&self, y0: i64, n: usize) -> std::ops::Range<usize> {
        self.inside(1, y0, n)
    }

    /// The `n` in `0 .. n` whose column `x0 + n` lies strictly inside the table's outermost
    /// ring.
    #[inline(always)]
    pub(crate) fn inside_columns(&self, x0: i64, n: usize) -> std::ops::Range<usize> {
        self.inside(0, x0, n)
    }

    /// The index in the table's values (and [`ClampedTable::less_beyond`]) of cell `(i, j)`,
    /// which lies in the table.
    #[inline(always)]
    pub(crate) fn index(&self, i: i64, j: i64) -> usize {
        ((j - self.lo) * self.width + i - self.lo) as usize
    }

    /// The table's values, indexed by [`ClampedTable::index`].
    #[inline(always)]
    pub(crate) fn values(&self) -> &[T] {
        &self.values
    }

    /// How far apart in the table two cells one row apart are.
    #[inline(always)]
    pub(crate) fn row_stride(&self) -> usize {
        self.width as usize
    }

    /// The table's values less [`ClampedTable::beyond`]: 0 on its outermost ring (and for
    /// every cell beyond it), indexed by [`ClampedTable::index`].
    pub(crate) fn less_beyond(&self) -> Vec<T> {
        let beyond = self.beyond();
        self.values.iter().map(|&v| v - beyond).collect()
    }

    /// The `r` in `0 .. n` whose coordinate `start + r` along `axis` lies strictly inside the
    /// table's outermost ring.
    #[inline(always)]
    fn inside(&self, axis: usize, start: i64, n: usize) -> std::ops::Range<usize> {
        let first = (self.lo + 1 - start).clamp(0, n as i64);
        let end = (self.hi[axis] - start).clamp(first, n as i64);
        first as usize..end as usize
    }

    /// The distances of cells `(x0 + n, y)`, `n = 0 .. n`, when all of them lie strictly inside
    /// the table's outermost ring (what [`ClampedTable::add_row`] adds for them).
    #[inline(always)]
    pub(crate) fn row_inside(&self, x0: i64, y: i64, n: usize) -> Option<&[T]> {
        let inside = !self.inside_rows(y, 1).is_empty() && self.inside(0, x0, n) == (0..n);
        inside.then(|| &self.values[((y - self.lo) * self.width + x0 - self.lo) as usize..][..n])
    }

    /// Whether none of the cells `(x0 + n, y)`, `n = 0 .. n`, lies strictly inside the table's
    /// outermost ring (each costs [`ClampedTable::beyond`]).
    #[inline(always)]
    pub(crate) fn row_beyond(&self, x0: i64, y: i64, n: usize) -> bool {
        self.inside_rows(y, 1).is_empty() || self.inside(0, x0, n).is_empty()
    }

    /// Adds the distances of the cells `(x0 + n, y)` strictly inside the table's outermost
    /// ring to `acc[n]` (`n = 0 .. acc.len()`), and returns the range `[first, end)` of those
    /// `n`: every other cell of the row costs [`ClampedTable::beyond`], which the caller adds
    /// (what [`ClampedTable::add_row`] adds, without the constant parts).
    #[inline(always)]
    pub(crate) fn add_row_inside(&self, acc: &mut [T], x0: i64, y: i64) -> [usize; 2] {
        let columns = self.inside(0, x0, acc.len());
        if self.inside_rows(y, 1).is_empty() || columns.is_empty() {
            return [0, 0];
        }
        // In i64 throughout: the row's first cell may lie left of the table (`x0 < lo`).
        let start = ((y - self.lo) * self.width + x0 - self.lo + columns.start as i64) as usize;
        let values = &self.values[start..][..columns.len()];
        for (s, &v) in acc[columns.clone()].iter_mut().zip(values) {
            *s += v;
        }
        [columns.start, columns.end]
    }
}

/// Per class, the [`ClampedTable`]s of map 1's and map 2's distance maps.
pub type ClampedTables<T> = [[ClampedTable<T>; 2]; 2];

/// The tables a correlation looks up, made once per fast ψ: `None` unless `fast` is an
/// overlap-aware ψ with capped distances (every cell counts, off the grid at most the cap).
pub fn clamped_tables<T: FloatSum>(fast: &FastPsi) -> Option<ClampedTables<T>> {
    fast.unknown_cap()?;
    let (m1, m2) = (fast.map1(), fast.map2());
    let class = |c: usize| -> Option<[ClampedTable<T>; 2]> {
        Some([
            ClampedTable::new(&m1.classes[c].distance)?,
            ClampedTable::new(&m2.classes[c].distance)?,
        ])
    };
    Some([class(0)?, class(1)?])
}

/// The tables of [`clamped_tables`] in [`Quanta`] ([`ClampedTable::quantized`]), when all
/// four tables can be, each for the cells of its class in the other map (a correlation sums
/// at most that many of its values at a translation); else `None`.
pub fn quantized_tables(fast: &FastPsi) -> Option<ClampedTables<Quanta>> {
    let [free, occupied] = clamped_tables::<f32>(fast)?;
    let (m1, m2) = (fast.map1(), fast.map2());
    let class = |c: usize, [t1, t2]: [ClampedTable<f32>; 2]| {
        Some([
            t1.quantized(m2.classes[c].count)?,
            t2.quantized(m1.classes[c].count)?,
        ])
    };
    Some([class(0, free)?, class(1, occupied)?])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metric::DistanceKind;
    use crate::synthetic::rooms;

    /// A table of a few multiples of one quantum is quantized, each value its quanta times the
    /// quantum; not when a sum of its largest value over the cells would pass 16 bits, nor
    /// when its values share no quantum (√2 beside 1 at the default caps).
    #[test]
    fn tables_of_a_few_multiples_of_a_quantum_are_quantized_exactly() {
        let world = rooms(40, 30, 0.1, 3);
        let coarse = FastPsi::build(&world, &world, DistanceKind::Euclidean, 0.75, Some(0.375));
        let tables = clamped_tables::<f32>(&coarse.unwrap()).unwrap();
        let table = &tables[1][0];
        let quanta = table.quantized(1000).expect("0, 0.375 and 0.75");
        let (lo, hi) = table.extent();
        let mut seen = Vec::new();
        for y in lo - 2..=hi[1] + 2 {
            for x in lo - 2..=hi[0] + 2 {
                let (v, q) = (table.get(x, y), quanta.get(x, y));
                assert_eq!(quanta.distance(q), v as f64, "cell ({x}, {y})");
                if !seen.contains(&v) {
                    seen.push(v);
                }
            }
        }
        seen.sort_by(f32::total_cmp);
        assert_eq!(seen, [0.0, 0.375, 0.75]);
        // The largest value, 2 quanta, over 32 768 cells passes 16 bits.
        assert!(table.quantized(32_767).is_some());
        assert!(table.quantized(32_768).is_none());
        let fine = FastPsi::build(&world, &world, DistanceKind::Euclidean, 6.0, Some(3.0));
        let fine = clamped_tables::<f32>(&fine.unwrap()).unwrap();
        assert!(fine[1][0].quantized(10).is_none());
    }

    /// Without an unknown cap there is no table (off-grid cells are not all at the cap).
    #[test]
    fn no_tables_for_a_psi_that_is_not_overlap_aware() {
        let world = rooms(20, 20, 0.1, 3);
        let fast = FastPsi::truncated(&world, &world, DistanceKind::Euclidean, 4.0).unwrap();
        assert!(clamped_tables::<f64>(&fast).is_none());
    }

    /// A row's cells inside the outermost ring plus the outside cap for the others are the
    /// row's distances cell by cell ([`ClampedTable::get`]), which [`ClampedTable::add_row`]
    /// adds, bit for bit in f64, for rows across, beside and beyond the table; a row wholly
    /// inside is [`ClampedTable::row_inside`], one wholly outside [`ClampedTable::row_beyond`].
    #[test]
    fn the_inside_of_a_row_and_the_cap_make_the_whole_row() {
        let world = rooms(30, 24, 0.1, 3);
        let fast = FastPsi::build(&world, &world, DistanceKind::Euclidean, 4.0, Some(2.0)).unwrap();
        let tables = clamped_tables::<f64>(&fast).unwrap();
        let table = &tables[1][0];
        let (lo, hi) = table.extent();
        let (mut partial, mut empty) = (0, 0);
        for y in lo - 3..=hi[1] + 3 {
            for x0 in (lo - 45..=hi[0] + 2 * (hi[0] - lo) + 10).step_by(4) {
                for n in [1, 7, 40] {
                    let whole: Vec<f64> =
                        (0..n as i64).map(|k| 0.5 + table.get(x0 + k, y)).collect();
                    let mut added = vec![0.5f64; n];
                    table.add_row(&mut added, x0, y);
                    assert_eq!(added, whole, "row {y} from {x0}, {n} cells");
                    let mut parts = vec![0.5f64; n];
                    let [first, end] = table.add_row_inside(&mut parts, x0, y);
                    assert!(first <= end && end <= n);
                    if !table.inside_rows(y, 1).contains(&0) {
                        assert_eq!(first, end, "row {y} is outside");
                    }
                    for (k, p) in parts.iter_mut().enumerate() {
                        if !(first..end).contains(&k) {
                            *p += table.beyond();
                        }
                    }
                    assert_eq!(parts, whole, "row {y} from {x0}, {n} cells");
                    // The whole row inside, or none of it: what the narrow correlations read
                    // and add in place of the row.
                    match table.row_inside(x0, y, n) {
                        Some(values) => {
                            assert_eq!([first, end], [0, n]);
                            let inside: Vec<f64> = values.iter().map(|v| 0.5 + v).collect();
                            assert_eq!(inside, whole);
                        }
                        None => assert!(first > 0 || end < n),
                    }
                    assert_eq!(table.row_beyond(x0, y, n), first == end);
                    if first == end {
                        empty += 1;
                    } else if end - first < n {
                        partial += 1;
                    }
                }
            }
        }
        assert!(
            partial > 50 && empty > 50,
            "{partial} partial, {empty} empty rows"
        );
    }
}
