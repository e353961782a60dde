//! Distance maps: for every cell, the distance (in cells) to the nearest cell of one class.
//!
//! Three transforms, all linear in the number of cells:
//! - [`DistanceMap::manhattan`] is the paper's Algorithm 4 (section 3), two raster passes;
//! - [`DistanceMap::euclidean`] is the exact Euclidean transform of Felzenszwalb and
//!   Huttenlocher ("Distance Transforms of Sampled Functions", 2012): a lower-envelope-of-
//!   parabolas pass along the columns, then along the rows;
//! - [`chamfer`] is Algorithm 4's two raster passes over the 8 neighbours of a cell, with
//!   integer steps of 10 (orthogonal) and 14 (diagonal) in a capped `u16` buffer: a cheap
//!   approximation of the Euclidean distance, in tenths of a cell.

use crate::grid::{BeliefGrid, CellClass};
use rayon::prelude::*;

/// Which distance between cells a distance map (and so ψ) measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DistanceKind {
    /// `|Δi| + |Δj|`, the paper's `md` (section 3) and its Algorithm 4.
    Manhattan,
    /// `sqrt(Δi² + Δj²)`: isotropic, so ψ does not favour rotations by multiples of 90°.
    #[default]
    Euclidean,
}

impl DistanceKind {
    /// The distance of an offset of `(di, dj)` cells.
    pub fn of(self, di: f32, dj: f32) -> f32 {
        match self {
            DistanceKind::Manhattan => di.abs() + dj.abs(),
            DistanceKind::Euclidean => (di * di + dj * dj).sqrt(),
        }
    }
}

/// The largest cap [`DistanceMap::euclidean_within`] takes (its squared distances are held
/// in 16 bits; larger caps go through the exact transform).
pub const WITHIN_CAP_AT_MOST: f32 = 100.0;

/// For every cell of a grid, the distance in cells to the nearest cell of one class;
/// `f32::INFINITY` everywhere when the grid has no cell of that class.
#[derive(Debug, Clone, PartialEq)]
pub struct DistanceMap {
    width: usize,
    height: usize,
    kind: DistanceKind,
    /// Every value is at most this (infinity unless [`DistanceMap::truncated`]).
    cap: f32,
    /// [`DistanceMap::get_extended`] off the grid is at most this (≤ `cap`; see
    /// [`DistanceMap::capped_where_unknown`]).
    outside_cap: f32,
    /// Row-major from the bottom row, like [`BeliefGrid::cells`].
    values: Vec<f32>,
}

impl DistanceMap {
    /// The transform of `kind` for the cells of `class` in `grid`.
    pub fn of_grid(grid: &BeliefGrid, class: CellClass, kind: DistanceKind) -> DistanceMap {
        let targets: Vec<bool> = grid
            .cells()
            .iter()
            .map(|&v| CellClass::of(v) == class)
            .collect();
        Self::of_targets(grid.width(), grid.height(), &targets, kind)
    }

    /// The transform of `kind` for the `targets` cells of a `width` × `height` grid;
    /// `targets` is row-major from the bottom row.
    pub fn of_targets(
        width: usize,
        height: usize,
        targets: &[bool],
        kind: DistanceKind,
    ) -> DistanceMap {
        match kind {
            DistanceKind::Manhattan => Self::manhattan(width, height, targets),
            DistanceKind::Euclidean => Self::euclidean(width, height, targets),
        }
    }

    /// [`DistanceMap::of_grid`] [`truncated`](DistanceMap::truncated) at `cap`, the same map
    /// bit for bit; for Euclidean distances and a finite cap by
    /// [`DistanceMap::euclidean_within`], which looks only within the cap.
    pub fn of_grid_truncated(
        grid: &BeliefGrid,
        class: CellClass,
        kind: DistanceKind,
        cap: f32,
    ) -> DistanceMap {
        let targets: Vec<bool> = grid
            .cells()
            .iter()
            .map(|&v| CellClass::of(v) == class)
            .collect();
        Self::of_targets_truncated(grid.width(), grid.height(), &targets, kind, cap)
    }

    /// [`DistanceMap::of_targets`] [`truncated`](DistanceMap::truncated) at `cap`, the same
    /// map bit for bit (see [`DistanceMap::of_grid_truncated`]).
    pub fn of_targets_truncated(
        width: usize,
        height: usize,
        targets: &[bool],
        kind: DistanceKind,
        cap: f32,
    ) -> DistanceMap {
        match kind {
            DistanceKind::Euclidean if (0.0..=WITHIN_CAP_AT_MOST).contains(&cap) => {
                Self::euclidean_within(width, height, targets, cap)
            }
            _ => Self::of_targets(width, height, targets, kind).truncated(cap),
        }
    }

    /// The Euclidean transform truncated at `cap` (at most [`WITHIN_CAP_AT_MOST`] cells),
    /// looking only within the cap: [`DistanceMap::euclidean`] then
    /// [`DistanceMap::truncated`], bit for bit, in a fraction of the time. With `r = ⌈cap⌉`,
    /// a target more than `r` cells away along either axis is beyond the cap, so per column
    /// the distance to the nearest target (counted up to `r + 1`, by a pass up and one down)
    /// and per cell the least `k² + g(x + k)²` over `|k| ≤ r` (integer vector minima along the
    /// rows) give the exact squared distance wherever it is within the cap and one beyond
    /// it elsewhere; each is then the f32 square root of the exact squared distance, capped,
    /// as the exact transform gives it.
    ///
    /// # Panics
    /// If `targets` does not cover the grid or `cap` is not in `0 ..= WITHIN_CAP_AT_MOST`.
    pub fn euclidean_within(
        width: usize,
        height: usize,
        targets: &[bool],
        cap: f32,
    ) -> DistanceMap {
        assert_eq!(targets.len(), width * height, "targets must cover the grid");
        assert!((0.0..=WITHIN_CAP_AT_MOST).contains(&cap), "cap {cap}");
        let r = cap.ceil() as usize;
        let far = r as u16 + 1;
        // Vertical distance to the nearest target, at most `far`: up the rows, then down.
        let mut up = vec![far; width * height];
        for y in 0..height {
            let (below, row) = up.split_at_mut(y * width);
            let row = &mut row[..width];
            let targets = &targets[y * width..][..width];
            match below.chunks_exact(width).last() {
                Some(prev) => {
                    for ((g, &t), &p) in row.iter_mut().zip(targets).zip(prev) {
                        *g = if t { 0 } else { (p + 1).min(far) };
                    }
                }
                None => {
                    for (g, &t) in row.iter_mut().zip(targets) {
                        *g = if t { 0 } else { far };
                    }
                }
            }
        }
        for y in (0..height.saturating_sub(1)).rev() {
            let (row, above) = up.split_at_mut((y + 1) * width);
            let row = &mut row[y * width..];
            for (g, &a) in row.iter_mut().zip(&above[..width]) {
                *g = (*g).min(a + 1);
            }
        }
        // The capped distance of every squared distance a cell can get.
        let largest = 2 * far as usize * far as usize;
        let root: Vec<f32> = (0..=largest)
            .map(|sq| ((sq as f64).sqrt() as f32).min(cap))
            .collect();
        let mut values = vec![0.0f32; width * height];
        values
            .par_chunks_mut(width.max(1))
            .enumerate()
            .for_each_init(
                || (vec![0u16; width + 2 * r], vec![0u16; width]),
                |(squares, best), (y, out)| {
                    // The row's squared vertical distances, `far²` in the margins.
                    let far_sq = far * far;
                    squares.fill(far_sq);
                    for (s, &g) in squares[r..][..width]
                        .iter_mut()
                        .zip(&up[y * width..][..width])
                    {
                        *s = g * g;
                    }
                    best.fill(u16::MAX);
                    for k in 0..=2 * r {
                        let dk = (k as i64 - r as i64).unsigned_abs() as u16;
                        for (b, &s) in best.iter_mut().zip(&squares[k..][..width]) {
                            *b = (*b).min(dk * dk + s);
                        }
                    }
                    for (o, &b) in out.iter_mut().zip(best.iter()) {
                        *o = root[b as usize];
                    }
                },
            );
        DistanceMap {
            width,
            height,
            kind: DistanceKind::Euclidean,
            cap,
            outside_cap: cap,
            values,
        }
    }

    /// The paper's Algorithm 4: Manhattan distances to the nearest `target` cell by one
    /// initialisation and two raster passes (forward from the bottom-left, backward from the
    /// top-right). `targets` is row-major from the bottom row.
    pub fn manhattan(width: usize, height: usize, targets: &[bool]) -> DistanceMap {
        assert_eq!(targets.len(), width * height, "targets must cover the grid");
        const INF: u32 = u32::MAX / 4;
        // Lines 1-6: 0 on the class, infinity elsewhere.
        let mut d: Vec<u32> = targets.iter().map(|&t| if t { 0 } else { INF }).collect();
        // Lines 7-14: the two raster passes, orthogonal neighbours at 1.
        raster_passes(&mut d, width, height, 1, None);
        let values = d
            .into_iter()
            .map(|v| if v >= INF { f32::INFINITY } else { v as f32 })
            .collect();
        DistanceMap {
            width,
            height,
            kind: DistanceKind::Manhattan,
            cap: f32::INFINITY,
            outside_cap: f32::INFINITY,
            values,
        }
    }

    /// The exact Euclidean distance transform (Felzenszwalb–Huttenlocher), linear time.
    /// `targets` is row-major from the bottom row.
    pub fn euclidean(width: usize, height: usize, targets: &[bool]) -> DistanceMap {
        assert_eq!(targets.len(), width * height, "targets must cover the grid");
        // Squared distances; a large finite value stands for "no target" so that the
        // parabola intersections stay finite.
        const FAR: f64 = 1e20;
        // Columns first, in strips of `STRIP` neighbouring columns (in parallel): a strip is
        // read row by row and held column by column, so that both passes read memory in
        // order. Each column and row gets the same one-dimensional transform as a plain
        // column-then-row loop would give it, so the result is the same, bit for bit.
        const STRIP: usize = 16;
        let mut values = vec![0.0f32; width * height];
        if !values.is_empty() {
            let strips: Vec<Vec<f64>> = (0..width.div_ceil(STRIP))
                .into_par_iter()
                .map_init(
                    || Envelope::new(height),
                    |env, s| {
                        let x0 = s * STRIP;
                        let n = STRIP.min(width - x0);
                        let mut columns = vec![0.0; n * height];
                        for y in 0..height {
                            let row = &targets[y * width + x0..][..n];
                            for (k, &t) in row.iter().enumerate() {
                                columns[k * height + y] = if t { 0.0 } else { FAR };
                            }
                        }
                        for column in columns.chunks_exact_mut(height) {
                            env.transform(column);
                        }
                        columns
                    },
                )
                .collect();
            // Then rows (in parallel), gathered from the strips.
            values.par_chunks_mut(width).enumerate().for_each_init(
                || (Envelope::new(width), vec![0.0; width]),
                |(env, row), (y, out)| {
                    for (s, columns) in strips.iter().enumerate() {
                        let x0 = s * STRIP;
                        for (k, c) in columns.chunks_exact(height).enumerate() {
                            row[x0 + k] = c[y];
                        }
                    }
                    env.transform(row);
                    for (o, &sq) in out.iter_mut().zip(row.iter()) {
                        *o = if sq >= FAR / 2.0 {
                            f32::INFINITY
                        } else {
                            sq.sqrt() as f32
                        };
                    }
                },
            );
        }
        DistanceMap {
            width,
            height,
            kind: DistanceKind::Euclidean,
            cap: f32::INFINITY,
            outside_cap: f32::INFINITY,
            values,
        }
    }

    /// Number of columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Number of rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Which distance the map holds.
    pub fn kind(&self) -> DistanceKind {
        self.kind
    }

    /// All values, row-major from the bottom row.
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// The distance at cell (i, j); panics outside the grid.
    pub fn get(&self, i: usize, j: usize) -> f32 {
        self.values[j * self.width + i]
    }

    /// The distance at any integer cell position, also outside the grid: there it is the
    /// distance to the nearest edge cell plus that cell's value. For Manhattan distances this
    /// is exact (the L1 distance to a point of an axis-aligned box splits at the box's edge);
    /// for Euclidean distances it is an upper bound, tight near the grid.
    #[inline]
    pub fn get_extended(&self, i: i64, j: i64) -> f32 {
        let ci = i.clamp(0, self.width as i64 - 1);
        let cj = j.clamp(0, self.height as i64 - 1);
        let base = self.values[cj as usize * self.width + ci as usize];
        if ci == i && cj == j {
            base
        } else {
            (base + self.kind.of((i - ci) as f32, (j - cj) as f32)).min(self.outside_cap)
        }
    }

    /// The map with every distance capped at `cap` cells (a truncated distance transform):
    /// beyond `cap` all mismatches cost the same. Also caps [`DistanceMap::get_extended`].
    pub fn truncated(mut self, cap: f32) -> DistanceMap {
        self.cap = self.cap.min(cap);
        self.outside_cap = self.outside_cap.min(cap);
        for v in &mut self.values {
            *v = v.min(cap);
        }
        self
    }

    /// The cap of a truncated map (infinity if not truncated).
    pub fn cap(&self) -> f32 {
        self.cap
    }

    /// The map with the distance capped at `unknown_cap` on every cell where `unknown` is
    /// true and everywhere off the grid ([`DistanceMap::get_extended`]): the overlap-aware
    /// truncation of [`crate::metric::psi`], where a cell landing where the other map knows
    /// nothing costs at most `unknown_cap`, less than a contradiction.
    pub fn capped_where_unknown(mut self, unknown: &[bool], unknown_cap: f32) -> DistanceMap {
        assert_eq!(unknown.len(), self.values.len(), "one flag per cell");
        for (v, &u) in self.values.iter_mut().zip(unknown) {
            if u {
                *v = v.min(unknown_cap);
            }
        }
        self.outside_cap = self.outside_cap.min(unknown_cap);
        self
    }

    /// The largest value [`DistanceMap::get_extended`] takes off the grid.
    pub fn outside_cap(&self) -> f32 {
        self.outside_cap
    }
}

/// The orthogonal step of [`chamfer`]: one cell is 10 units.
pub const CHAMFER_ORTHOGONAL: u16 = 10;

/// The diagonal step of [`chamfer`]: 14 units, about 10·√2.
pub const CHAMFER_DIAGONAL: u16 = 14;

/// The chamfer distance transform, in place: `d` (row-major from the bottom row, `width` ×
/// `height`) holds 0 on the target cells and a cap elsewhere; afterwards every cell holds
/// the least of its value and its chamfer distance to the nearest target, where a step to
/// one of the 8 neighbours costs [`CHAMFER_ORTHOGONAL`] or [`CHAMFER_DIAGONAL`] (units of a
/// tenth of a cell, roughly). Algorithm 4's two raster passes with the diagonal neighbours
/// added; sums saturate at `u16::MAX`.
pub fn chamfer(d: &mut [u16], width: usize, height: usize) {
    assert_eq!(d.len(), width * height, "one value per cell");
    raster_passes(d, width, height, CHAMFER_ORTHOGONAL, Some(CHAMFER_DIAGONAL));
}

/// A distance value of [`raster_passes`]: adding a step saturates rather than overflows.
trait Step: Copy + Ord {
    /// `self + step`, at most the type's largest value.
    fn plus(self, step: Self) -> Self;
}

impl Step for u16 {
    fn plus(self, step: u16) -> u16 {
        self.saturating_add(step)
    }
}

impl Step for u32 {
    fn plus(self, step: u32) -> u32 {
        self.saturating_add(step)
    }
}

/// The two raster passes of Algorithm 4 (lines 7-14) over `d`, row-major from the bottom
/// row: forward from the bottom-left, each cell takes the least of its value and each
/// visited neighbour's plus that neighbour's step; then backward from the top-right, the
/// same with the other neighbours. The neighbours are the orthogonal ones at `step` and,
/// with `diagonal`, the diagonal ones at that step.
///
/// Row by row: a row first takes the other row's neighbours (final by then, so this part is
/// a loop over slices the compiler vectorises), then its own left (right) neighbour in
/// order. `min` being associative, each cell ends with the value of the cell-by-cell order.
fn raster_passes<T: Step>(d: &mut [T], width: usize, height: usize, step: T, diagonal: Option<T>) {
    if width == 0 {
        return;
    }
    // Lines 7-10: forward pass, neighbours (x-1, y) and (x, y-1) (and (x±1, y-1)).
    for y in 0..height {
        let (done, rest) = d.split_at_mut(y * width);
        let row = &mut rest[..width];
        if y > 0 {
            from_row(row, &done[(y - 1) * width..], step, diagonal);
        }
        for x in 1..width {
            row[x] = row[x].min(row[x - 1].plus(step));
        }
    }
    // Lines 11-14: backward pass, neighbours (x+1, y) and (x, y+1) (and (x±1, y+1)).
    for y in (0..height).rev() {
        let (rest, done) = d.split_at_mut((y + 1) * width);
        let row = &mut rest[y * width..];
        if y + 1 < height {
            from_row(row, &done[..width], step, diagonal);
        }
        for x in (0..width - 1).rev() {
            row[x] = row[x].min(row[x + 1].plus(step));
        }
    }
}

/// Each cell of `row` takes the least of its value and those of the cells of `other` (the
/// row below or above) at `(x, ·)` plus `step` and, with `diagonal`, at `(x ± 1, ·)` plus it.
fn from_row<T: Step>(row: &mut [T], other: &[T], step: T, diagonal: Option<T>) {
    for (r, &o) in row.iter_mut().zip(other) {
        *r = (*r).min(o.plus(step));
    }
    if let Some(c) = diagonal {
        for (r, &o) in row[1..].iter_mut().zip(other) {
            *r = (*r).min(o.plus(c));
        }
        for (r, &o) in row.iter_mut().zip(&other[1..]) {
            *r = (*r).min(o.plus(c));
        }
    }
}

/// The scratch of [`lower_envelope`] for lines of up to `n` cells.
struct Envelope {
    f: Vec<f64>,
    v: Vec<usize>,
    z: Vec<f64>,
}

impl Envelope {
    fn new(n: usize) -> Envelope {
        Envelope {
            f: vec![0.0; n],
            v: vec![0; n.max(1)],
            z: vec![0.0; n + 1],
        }
    }

    /// `line`'s squared-distance transform, in place.
    fn transform(&mut self, line: &mut [f64]) {
        let n = line.len();
        if n == 0 {
            return;
        }
        self.f[..n].copy_from_slice(line);
        lower_envelope(&self.f[..n], line, &mut self.v, &mut self.z);
    }
}

/// One-dimensional squared-distance transform of `f` into `d` (Felzenszwalb–Huttenlocher,
/// Algorithm 1): the lower envelope of the parabolas `(q - p)² + f(p)`.
fn lower_envelope(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        let qf = q as f64;
        loop {
            let p = v[k] as f64;
            let s = ((f[q] + qf * qf) - (f[v[k]] + p * p)) / (2.0 * qf - 2.0 * p);
            if s <= z[k] && k > 0 {
                k -= 1;
                continue;
            }
            if s <= z[k] {
                // k == 0 and the new parabola is lower everywhere.
                v[0] = q;
                z[0] = f64::NEG_INFINITY;
                z[1] = f64::INFINITY;
            } else {
                k += 1;
                v[k] = q;
                z[k] = s;
                z[k + 1] = f64::INFINITY;
            }
            break;
        }
    }
    k = 0;
    for (q, dq) in d.iter_mut().enumerate().take(n) {
        let qf = q as f64;
        while z[k + 1] < qf {
            k += 1;
        }
        let p = v[k] as f64;
        *dq = (qf - p) * (qf - p) + f[v[k]];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Algorithm 4's raster passes cell by cell, as the paper writes them: what the row-wise
    /// [`raster_passes`] must equal.
    fn raster_passes_cell_by_cell<T: Step>(
        d: &mut [T],
        width: usize,
        height: usize,
        step: T,
        diagonal: Option<T>,
    ) {
        let relax = |d: &mut [T], k: usize, m: usize, c: T| {
            let v = d[m].plus(c);
            if v < d[k] {
                d[k] = v;
            }
        };
        for y in 0..height {
            for x in 0..width {
                let k = y * width + x;
                if x > 0 {
                    relax(d, k, k - 1, step);
                }
                if let (true, Some(c)) = (y > 0, diagonal) {
                    relax(d, k, k - width, step);
                    if x > 0 {
                        relax(d, k, k - width - 1, c);
                    }
                    if x + 1 < width {
                        relax(d, k, k - width + 1, c);
                    }
                } else if y > 0 {
                    relax(d, k, k - width, step);
                }
            }
        }
        for y in (0..height).rev() {
            for x in (0..width).rev() {
                let k = y * width + x;
                if x + 1 < width {
                    relax(d, k, k + 1, step);
                }
                if y + 1 < height {
                    relax(d, k, k + width, step);
                    if let Some(c) = diagonal {
                        if x + 1 < width {
                            relax(d, k, k + width + 1, c);
                        }
                        if x > 0 {
                            relax(d, k, k + width - 1, c);
                        }
                    }
                }
            }
        }
    }

    proptest! {
        /// The row-wise passes give every cell the value of the cell-by-cell ones: the
        /// chamfer (u16, saturating near the top) and the Manhattan map (u32).
        #[test]
        fn row_wise_passes_equal_the_cell_by_cell_ones(
            width in 1usize..24,
            height in 1usize..24,
            seeds in proptest::collection::vec(0u32..6, 1..600),
        ) {
            let n = width * height;
            let start: Vec<u16> = (0..n)
                .map(|k| match seeds[k % seeds.len()] {
                    0 => 0,
                    1 => u16::MAX - 3,
                    s => 40 * s as u16,
                })
                .collect();
            let (mut a, mut b) = (start.clone(), start.clone());
            raster_passes(&mut a, width, height, CHAMFER_ORTHOGONAL, Some(CHAMFER_DIAGONAL));
            raster_passes_cell_by_cell(&mut b, width, height, CHAMFER_ORTHOGONAL, Some(CHAMFER_DIAGONAL));
            prop_assert_eq!(&a, &b);
            let start: Vec<u32> = start.iter().map(|&v| if v == 0 { 0 } else { u32::MAX - 1 }).collect();
            let (mut a, mut b) = (start.clone(), start);
            raster_passes(&mut a, width, height, 1, None);
            raster_passes_cell_by_cell(&mut b, width, height, 1, None);
            prop_assert_eq!(a, b);
        }
    }

    fn brute(width: usize, height: usize, targets: &[bool], kind: DistanceKind) -> Vec<f32> {
        let mut out = vec![f32::INFINITY; width * height];
        for j in 0..height {
            for i in 0..width {
                for tj in 0..height {
                    for ti in 0..width {
                        if targets[tj * width + ti] {
                            let d = kind.of(i as f32 - ti as f32, j as f32 - tj as f32);
                            let o = &mut out[j * width + i];
                            *o = o.min(d);
                        }
                    }
                }
            }
        }
        out
    }

    /// The Euclidean transform as a plain loop, each column then each row through
    /// [`lower_envelope`]: what the strip-wise, parallel [`DistanceMap::euclidean`] must equal
    /// bit for bit.
    fn euclidean_by_loops(width: usize, height: usize, targets: &[bool]) -> Vec<f32> {
        let far = 1e20;
        let mut sq: Vec<f64> = targets.iter().map(|&t| if t { 0.0 } else { far }).collect();
        let n = width.max(height);
        let (mut f, mut out, mut v, mut z) =
            (vec![0.0; n], vec![0.0; n], vec![0; n], vec![0.0; n + 1]);
        for x in 0..width {
            for y in 0..height {
                f[y] = sq[y * width + x];
            }
            lower_envelope(&f[..height], &mut out[..height], &mut v, &mut z);
            for y in 0..height {
                sq[y * width + x] = out[y];
            }
        }
        for y in 0..height {
            let row = &mut sq[y * width..(y + 1) * width];
            f[..width].copy_from_slice(row);
            lower_envelope(&f[..width], &mut out[..width], &mut v, &mut z);
            row.copy_from_slice(&out[..width]);
        }
        sq.into_iter()
            .map(|s| {
                if s >= far / 2.0 {
                    f32::INFINITY
                } else {
                    s.sqrt() as f32
                }
            })
            .collect()
    }

    proptest! {
        /// Strips, gathered rows and threads change nothing: widths and heights around the
        /// strip width, sparse and dense targets.
        #[test]
        fn euclidean_equals_the_plain_loops(
            (w, h, t) in (1usize..70, 1usize..40, 0.0f64..0.3).prop_flat_map(|(w, h, p)| {
                (Just(w), Just(h), proptest::collection::vec(proptest::bool::weighted(p), w * h))
            })
        ) {
            let fast = DistanceMap::euclidean(w, h, &t);
            let plain = euclidean_by_loops(w, h, &t);
            prop_assert!(
                fast.values().iter().zip(&plain).all(|(a, b)| a.to_bits() == b.to_bits()),
                "differs on a {w} × {h} grid"
            );
        }
    }

    /// Caps below a cell, between cells and whole, and one past the grids' sides.
    const CAPS: [f32; 9] = [0.0, 0.09375, 0.375, 0.75, 1.0, 1.5, 3.0, 6.3, 30.0];

    fn grid_strategy() -> impl Strategy<Value = (usize, usize, Vec<bool>)> {
        (1usize..24, 1usize..24).prop_flat_map(|(w, h)| {
            (
                Just(w),
                Just(h),
                proptest::collection::vec(proptest::bool::weighted(0.08), w * h),
            )
        })
    }

    proptest! {
        #[test]
        fn manhattan_equals_brute_force((w, h, t) in grid_strategy()) {
            let d = DistanceMap::manhattan(w, h, &t);
            prop_assert_eq!(d.values(), &brute(w, h, &t, DistanceKind::Manhattan)[..]);
        }

        #[test]
        fn euclidean_equals_brute_force((w, h, t) in grid_strategy()) {
            let d = DistanceMap::euclidean(w, h, &t);
            let b = brute(w, h, &t, DistanceKind::Euclidean);
            for (x, y) in d.values().iter().zip(&b) {
                prop_assert!((x == y) || (x - y).abs() < 1e-4, "{} vs {}", x, y);
            }
        }

        /// The transform within the cap is the exact one truncated, bit for bit (values, caps),
        /// for every cap, with and without targets.
        #[test]
        fn the_transform_within_the_cap_is_the_exact_one_truncated(
            (w, h, t) in grid_strategy(),
            dense in proptest::bool::ANY,
        ) {
            // Denser grids as well (walls), and the grids' complements (free space).
            let t: Vec<bool> = if dense { t.iter().map(|&x| !x).collect() } else { t };
            for cap in CAPS {
                let want = DistanceMap::euclidean(w, h, &t).truncated(cap);
                let got = DistanceMap::euclidean_within(w, h, &t, cap);
                prop_assert_eq!((got.cap(), got.outside_cap()), (want.cap(), want.outside_cap()));
                prop_assert!(
                    got.values().iter().zip(want.values()).all(|(a, b)| a.to_bits() == b.to_bits()),
                    "differs at cap {} on a {} × {} grid", cap, w, h
                );
            }
        }

        #[test]
        fn extension_is_exact_for_manhattan((w, h, t) in grid_strategy(), i in -6i64..30, j in -6i64..30) {
            let d = DistanceMap::manhattan(w, h, &t);
            let mut best = f32::INFINITY;
            for tj in 0..h {
                for ti in 0..w {
                    if t[tj * w + ti] {
                        best = best.min(((i - ti as i64).abs() + (j - tj as i64).abs()) as f32);
                    }
                }
            }
            prop_assert_eq!(d.get_extended(i, j), best);
        }
    }

    proptest! {
        /// On a grid without obstacles the two passes give the exact 8-neighbour path cost:
        /// 14 per diagonal and 10 per orthogonal step, capped.
        #[test]
        fn chamfer_equals_brute_force((w, h, t) in grid_strategy(), cap in 0u16..400) {
            let mut d: Vec<u16> = t.iter().map(|&t| if t { 0 } else { cap }).collect();
            chamfer(&mut d, w, h);
            for j in 0..h {
                for i in 0..w {
                    let mut best = cap;
                    for tj in 0..h {
                        for ti in 0..w {
                            if t[tj * w + ti] {
                                let (a, b) = (i.abs_diff(ti) as u16, j.abs_diff(tj) as u16);
                                let cost = 14 * a.min(b) + 10 * (a.max(b) - a.min(b));
                                best = best.min(cost);
                            }
                        }
                    }
                    prop_assert_eq!(d[j * w + i], best, "cell ({}, {})", i, j);
                }
            }
        }
    }

    #[test]
    fn chamfer_distances() {
        let (w, h) = (7, 5);
        let mut d = vec![u16::MAX / 2; w * h];
        d[2 * w + 3] = 0;
        chamfer(&mut d, w, h);
        assert_eq!(d[2 * w + 3], 0);
        assert_eq!(d[2 * w + 5], 20);
        assert_eq!(d[3 * w + 4], 14);
        assert_eq!(d[4 * w + 3], 20);
    }

    #[test]
    fn truncation_caps_values_and_extension() {
        let mut t = vec![false; 25];
        t[0] = true;
        let d = DistanceMap::manhattan(5, 5, &t).truncated(3.0);
        assert_eq!(d.get(4, 4), 3.0);
        assert_eq!(d.get(1, 1), 2.0);
        assert_eq!(d.get_extended(-1, 0), 1.0);
        assert_eq!(d.get_extended(-9, 0), 3.0);
    }

    #[test]
    fn no_target_gives_infinity() {
        let d = DistanceMap::euclidean(3, 2, &[false; 6]);
        assert!(d.values().iter().all(|v| v.is_infinite()));
        let d = DistanceMap::manhattan(3, 2, &[false; 6]);
        assert!(d.values().iter().all(|v| v.is_infinite()));
    }

    #[test]
    fn of_grid_uses_the_class() {
        let g = BeliefGrid::from_cells(3, 1, 1.0, [0.0, 0.0], vec![-9, 0, 40]).unwrap();
        let occ = DistanceMap::of_grid(&g, CellClass::Occupied, DistanceKind::Manhattan);
        let free = DistanceMap::of_grid(&g, CellClass::Free, DistanceKind::Manhattan);
        assert_eq!(occ.values(), &[0.0, 1.0, 2.0]);
        assert_eq!(free.values(), &[2.0, 1.0, 0.0]);
    }
}
