//! Belief grids: the maps mapmerge merges (the paper's Definition 1, discretised).
//!
//! A cell holds an `i16` belief in [-255, 255]: positive = believed free, negative = believed
//! occupied, 0 = no information; the absolute value is the degree of belief (the paper's
//! protocol, section 4.2). Cell (i, j) is column i from the left and row j from the bottom
//! (the ROS convention); its centre is at `origin + ((i + 0.5)·res, (j + 0.5)·res)` metres in
//! the map's own frame. Grid indices stay inside this module and `metric`; everything public
//! speaks metres.

pub mod ros;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The colours of maps in pictures, overlays and recordings, one per layer in order (ColorBrewer "Set1"): red, blue, green,
/// orange, purple, brown, pink, grey-teal. Layers beyond eight reuse them cyclically.
pub const PALETTE: [[u8; 3]; 8] = [
    [228, 26, 28],
    [55, 126, 184],
    [77, 175, 74],
    [255, 127, 0],
    [152, 78, 163],
    [166, 86, 40],
    [247, 129, 191],
    [0, 150, 150],
];

/// The strongest belief a cell can hold.
pub const MAX_BELIEF: i16 = 255;

/// What the paper's preprocessing (section 3) makes of a belief: its sign.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum CellClass {
    /// Positive belief: the cell is believed free (class value 255).
    Free,
    /// Negative belief: the cell is believed occupied (class value -255).
    Occupied,
    /// Zero: nothing is known of the cell.
    Unknown,
}

impl CellClass {
    /// The class of a belief value.
    pub fn of(belief: i16) -> CellClass {
        match belief {
            b if b > 0 => CellClass::Free,
            b if b < 0 => CellClass::Occupied,
            _ => CellClass::Unknown,
        }
    }

    /// The belief value the paper assigns the class: 255, -255 or 0.
    pub fn value(self) -> i16 {
        match self {
            CellClass::Free => MAX_BELIEF,
            CellClass::Occupied => -MAX_BELIEF,
            CellClass::Unknown => 0,
        }
    }
}

/// Errors building a grid from values that do not describe one.
#[derive(Debug, Error, PartialEq)]
#[non_exhaustive]
pub enum GridError {
    /// Width or height is zero.
    #[error("a grid needs at least one cell, got {width} × {height}")]
    Empty {
        /// Columns asked for.
        width: usize,
        /// Rows asked for.
        height: usize,
    },
    /// The resolution is not a positive finite number.
    #[error("resolution must be a positive finite number of metres per cell, got {0}")]
    Resolution(f64),
    /// The origin has a non-finite coordinate.
    #[error("origin must be finite, got ({0}, {1})")]
    Origin(f64, f64),
    /// The cell vector does not have width × height entries.
    #[error("a {width} × {height} grid needs {} cells, got {cells}", width * height)]
    CellCount {
        /// Columns.
        width: usize,
        /// Rows.
        height: usize,
        /// Cells supplied.
        cells: usize,
    },
    /// A cell value lies outside [-255, 255].
    #[error("belief {value} at cell ({i}, {j}) is outside [-255, 255]")]
    Belief {
        /// Column.
        i: usize,
        /// Row.
        j: usize,
        /// The value found.
        value: i16,
    },
}

/// How many cells of each class a grid holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ClassCounts {
    /// Cells with positive belief.
    pub free: usize,
    /// Cells with negative belief.
    pub occupied: usize,
    /// Cells with zero belief.
    pub unknown: usize,
}

impl ClassCounts {
    /// Free plus occupied cells.
    pub fn known(&self) -> usize {
        self.free + self.occupied
    }
}

/// A grid of beliefs with its resolution and origin; see the module docs for the frame.
#[derive(Debug, Clone, PartialEq)]
pub struct BeliefGrid {
    width: usize,
    height: usize,
    resolution: f64,
    origin: [f64; 2],
    /// Row-major from the bottom row: cell (i, j) is `cells[j * width + i]`.
    cells: Vec<i16>,
}

impl BeliefGrid {
    /// An all-unknown grid of `width × height` cells of `resolution` metres, whose lower-left
    /// corner is at `origin` (metres, in the map's frame).
    pub fn new(
        width: usize,
        height: usize,
        resolution: f64,
        origin: [f64; 2],
    ) -> Result<Self, GridError> {
        Self::from_cells(width, height, resolution, origin, vec![0; width * height])
    }

    /// A grid from its cells, row-major from the bottom row (`cells[j * width + i]`).
    pub fn from_cells(
        width: usize,
        height: usize,
        resolution: f64,
        origin: [f64; 2],
        cells: Vec<i16>,
    ) -> Result<Self, GridError> {
        if width == 0 || height == 0 {
            return Err(GridError::Empty { width, height });
        }
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(GridError::Resolution(resolution));
        }
        if !(origin[0].is_finite() && origin[1].is_finite()) {
            return Err(GridError::Origin(origin[0], origin[1]));
        }
        if cells.len() != width * height {
            return Err(GridError::CellCount {
                width,
                height,
                cells: cells.len(),
            });
        }
        if let Some(k) = cells.iter().position(|v| v.abs() > MAX_BELIEF) {
            return Err(GridError::Belief {
                i: k % width,
                j: k / width,
                value: cells[k],
            });
        }
        Ok(BeliefGrid {
            width,
            height,
            resolution,
            origin,
            cells,
        })
    }

    /// Number of columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Number of rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Metres per cell.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// Lower-left corner of cell (0, 0), metres in the map's frame.
    pub fn origin(&self) -> [f64; 2] {
        self.origin
    }

    /// Width and height of the grid, metres.
    pub fn extent(&self) -> [f64; 2] {
        [
            self.width as f64 * self.resolution,
            self.height as f64 * self.resolution,
        ]
    }

    /// All cells, row-major from the bottom row.
    pub fn cells(&self) -> &[i16] {
        &self.cells
    }

    /// The belief of cell (i, j); panics if it is outside the grid.
    pub fn get(&self, i: usize, j: usize) -> i16 {
        self.cells[j * self.width + i]
    }

    /// Sets the belief of cell (i, j), clamped to [-255, 255].
    pub fn set(&mut self, i: usize, j: usize, belief: i32) {
        self.cells[j * self.width + i] = clamp_belief(belief);
    }

    /// Adds `delta` to the belief of cell (i, j), clamped to [-255, 255]; the belief before
    /// and after.
    pub fn add(&mut self, i: usize, j: usize, delta: i32) -> (i16, i16) {
        let k = j * self.width + i;
        let old = self.cells[k];
        let new = clamp_belief(i32::from(old) + delta);
        self.cells[k] = new;
        (old, new)
    }

    /// The class of cell (i, j).
    pub fn class(&self, i: usize, j: usize) -> CellClass {
        CellClass::of(self.get(i, j))
    }

    /// The centre of cell (i, j), metres in the map's frame.
    pub fn cell_center(&self, i: usize, j: usize) -> [f64; 2] {
        [
            self.origin[0] + (i as f64 + 0.5) * self.resolution,
            self.origin[1] + (j as f64 + 0.5) * self.resolution,
        ]
    }

    /// The cell containing point `p` (metres), or `None` outside the grid.
    pub fn cell_at(&self, p: [f64; 2]) -> Option<(usize, usize)> {
        let fi = ((p[0] - self.origin[0]) / self.resolution).floor();
        let fj = ((p[1] - self.origin[1]) / self.resolution).floor();
        if fi >= 0.0 && fj >= 0.0 && fi < self.width as f64 && fj < self.height as f64 {
            Some((fi as usize, fj as usize))
        } else {
            None
        }
    }

    /// Counts of free, occupied and unknown cells.
    pub fn counts(&self) -> ClassCounts {
        let mut c = ClassCounts::default();
        for &v in &self.cells {
            match CellClass::of(v) {
                CellClass::Free => c.free += 1,
                CellClass::Occupied => c.occupied += 1,
                CellClass::Unknown => c.unknown += 1,
            }
        }
        c
    }

    /// The cell index range `(i0, j0, i1, j1)` (inclusive) of the known cells, or `None` if
    /// every cell is unknown.
    pub fn known_bounds(&self) -> Option<(usize, usize, usize, usize)> {
        self.known_bounds_in((0, 0, self.width - 1, self.height - 1))
    }

    /// The cell index range `(i0, j0, i1, j1)` (inclusive) of the known cells inside the
    /// inclusive box `within` (same form, clipped to the grid), or `None` if none is known
    /// there. With a box holding every known cell it equals [`known_bounds`](Self::known_bounds)
    /// and reads only the cells of the box.
    pub fn known_bounds_in(
        &self,
        within: (usize, usize, usize, usize),
    ) -> Option<(usize, usize, usize, usize)> {
        let (wi0, wj0) = (within.0, within.1);
        let (wi1, wj1) = (within.2.min(self.width - 1), within.3.min(self.height - 1));
        if wi0 > wi1 || wj0 > wj1 {
            return None;
        }
        let w = self.width;
        let row = |j: usize| &self.cells[j * w + wi0..=j * w + wi1];
        let known = |&v: &i16| v != 0;
        // The first and last rows holding a known cell, with their known columns.
        let (j0, first) = (wj0..=wj1).find_map(|j| Some((j, row(j).iter().position(known)?)))?;
        let (j1, last) = (j0..=wj1)
            .rev()
            .find_map(|j| Some((j, row(j).iter().rposition(known)?)))?;
        let mut i0 = first.min(row(j1).iter().position(known).unwrap_or(first));
        let mut i1 = last.max(row(j0).iter().rposition(known).unwrap_or(last));
        // Between them, only the columns outside the edges found so far can widen the box.
        for j in j0 + 1..j1 {
            let r = row(j);
            if let Some(a) = r[..i0].iter().position(known) {
                i0 = a;
            }
            if let Some(b) = r[i1 + 1..].iter().rposition(known) {
                i1 += 1 + b;
            }
        }
        Some((i0 + wi0, j0, i1 + wi0, j1))
    }

    /// The sub-grid of columns `i0..i0+w` and rows `j0..j0+h`, in the same metric frame (its
    /// origin moves with it). `None` if the window does not fit or is empty.
    pub fn window(&self, i0: usize, j0: usize, w: usize, h: usize) -> Option<BeliefGrid> {
        if w == 0 || h == 0 || i0 + w > self.width || j0 + h > self.height {
            return None;
        }
        let mut cells = Vec::with_capacity(w * h);
        for j in j0..j0 + h {
            cells.extend_from_slice(&self.cells[j * self.width + i0..j * self.width + i0 + w]);
        }
        Some(BeliefGrid {
            width: w,
            height: h,
            resolution: self.resolution,
            origin: [
                self.origin[0] + i0 as f64 * self.resolution,
                self.origin[1] + j0 as f64 * self.resolution,
            ],
            cells,
        })
    }

    /// The grid cropped to the bounding box of its known cells, plus `margin` cells each side
    /// (as far as the grid reaches), in the same metric frame. `None` if nothing is known.
    /// Real ROS maps are often 4000 × 4000 cells, nearly all unknown.
    pub fn crop_to_known(&self, margin: usize) -> Option<BeliefGrid> {
        let (i0, j0, i1, j1) = self.known_bounds()?;
        let i0 = i0.saturating_sub(margin);
        let j0 = j0.saturating_sub(margin);
        let i1 = (i1 + margin).min(self.width - 1);
        let j1 = (j1 + margin).min(self.height - 1);
        self.window(i0, j0, i1 - i0 + 1, j1 - j0 + 1)
    }

    /// The grid with every *isolated* occupied cell (no occupied cell among its eight
    /// neighbours) made unknown: a wall is a line of cells, a lone occupied cell is most
    /// often a spurious return or a passing robot. Idempotent (removing a lone cell leaves
    /// no other cell lone).
    pub fn without_isolated_occupied(&self) -> BeliefGrid {
        let (w, h) = (self.width, self.height);
        let occupied = |i: usize, j: usize| self.cells[j * w + i] < 0;
        let mut out = self.clone();
        for j in 0..h {
            for i in 0..w {
                if !occupied(i, j) {
                    continue;
                }
                let (i0, i1) = (i.saturating_sub(1), (i + 1).min(w - 1));
                let (j0, j1) = (j.saturating_sub(1), (j + 1).min(h - 1));
                let lone =
                    (j0..=j1).all(|y| (i0..=i1).all(|x| (x, y) == (i, j) || !occupied(x, y)));
                if lone {
                    out.cells[j * w + i] = 0;
                }
            }
        }
        out
    }

    /// The grid at another cell size `resolution` (metres), in the same frame: same origin,
    /// about the same extent (the last column and row are partial when the sizes do not
    /// divide). For a coarser target a new cell takes every old cell whose centre falls in it
    /// and is occupied (-255) if any of them is, else free (255) if any is, else unknown (0):
    /// walls survive downsampling. For a finer target a new cell takes the class value of the
    /// old cell under its centre (nearest cell). At the same resolution the grid is returned
    /// unchanged. Panics unless `resolution` is positive and finite.
    pub fn resampled(&self, resolution: f64) -> BeliefGrid {
        assert!(
            resolution.is_finite() && resolution > 0.0,
            "resampling needs a positive finite resolution, got {resolution}"
        );
        if resolution == self.resolution {
            return self.clone();
        }
        let ratio = self.resolution / resolution;
        // Cells of the new size covering the old extent; a ratio that is an integer up to
        // rounding gives no partial cell.
        let cover = |n: usize| {
            let c = n as f64 * ratio;
            (if (c - c.round()).abs() < 1e-9 {
                c.round()
            } else {
                c.ceil()
            } as usize)
                .max(1)
        };
        let (w, h) = (cover(self.width), cover(self.height));
        let mut cells = vec![0i16; w * h];
        if ratio < 1.0 {
            let to_new = |k: usize, n: usize| (((k as f64 + 0.5) * ratio) as usize).min(n - 1);
            let cols: Vec<usize> = (0..self.width).map(|i| to_new(i, w)).collect();
            for j in 0..self.height {
                let row = to_new(j, h) * w;
                for (i, &c) in cols.iter().enumerate() {
                    let v = self.cells[j * self.width + i];
                    let cell = &mut cells[row + c];
                    if v < 0 {
                        *cell = -MAX_BELIEF;
                    } else if v > 0 && *cell == 0 {
                        *cell = MAX_BELIEF;
                    }
                }
            }
        } else {
            let to_old = |k: usize, n: usize| (((k as f64 + 0.5) / ratio) as usize).min(n - 1);
            let cols: Vec<usize> = (0..w).map(|i| to_old(i, self.width)).collect();
            for j in 0..h {
                let row = to_old(j, self.height) * self.width;
                for (i, &c) in cols.iter().enumerate() {
                    cells[j * w + i] = CellClass::of(self.cells[row + c]).value();
                }
            }
        }
        BeliefGrid {
            width: w,
            height: h,
            resolution,
            origin: self.origin,
            cells,
        }
    }

    /// The paper's preprocessing (section 3): every positive belief set to 255 and every
    /// negative one to -255.
    pub fn classified(&self) -> BeliefGrid {
        BeliefGrid {
            cells: self
                .cells
                .iter()
                .map(|&v| CellClass::of(v).value())
                .collect(),
            ..self.clone()
        }
    }
}

/// Clamps a belief to [-255, 255].
pub fn clamp_belief(v: i32) -> i16 {
    v.clamp(-(MAX_BELIEF as i32), MAX_BELIEF as i32) as i16
}

#[cfg(test)]
mod tests {
    #[test]
    fn isolated_occupied_cells_become_unknown_and_walls_stay() {
        let mut g = BeliefGrid::new(6, 5, 0.1, [0.0, 0.0]).unwrap();
        for i in 0..6 {
            for j in 0..5 {
                g.set(i, j, 100);
            }
        }
        g.set(0, 0, -200); // a lone corner cell
        g.set(3, 2, -50); // a lone cell inside
        for (i, j) in [(5, 1), (5, 2), (4, 4)] {
            g.set(i, j, -255); // a wall of two cells, and a lone cell at (4, 4)
        }
        let d = g.without_isolated_occupied();
        assert_eq!((d.get(0, 0), d.get(3, 2), d.get(4, 4)), (0, 0, 0));
        assert_eq!((d.get(5, 1), d.get(5, 2)), (-255, -255));
        assert_eq!(d.get(1, 1), 100);
        assert_eq!(d.without_isolated_occupied(), d);
        let mut diagonal = d.clone();
        diagonal.set(4, 3, -255);
        let kept = diagonal.without_isolated_occupied();
        assert_eq!(
            (kept.get(4, 3), kept.get(5, 2)),
            (-255, -255),
            "diagonal neighbours count"
        );
    }

    use super::*;

    #[test]
    fn constructor_validates() {
        assert!(matches!(
            BeliefGrid::new(0, 3, 0.05, [0.0, 0.0]),
            Err(GridError::Empty { .. })
        ));
        assert!(matches!(
            BeliefGrid::new(2, 2, f64::NAN, [0.0, 0.0]),
            Err(GridError::Resolution(_))
        ));
        assert!(matches!(
            BeliefGrid::new(2, 2, -1.0, [0.0, 0.0]),
            Err(GridError::Resolution(_))
        ));
        assert!(matches!(
            BeliefGrid::from_cells(2, 2, 1.0, [0.0, 0.0], vec![0; 3]),
            Err(GridError::CellCount { .. })
        ));
        assert!(matches!(
            BeliefGrid::from_cells(2, 1, 1.0, [0.0, 0.0], vec![0, 300]),
            Err(GridError::Belief { i: 1, j: 0, .. })
        ));
    }

    #[test]
    fn frame_convention_is_ros() {
        let g = BeliefGrid::new(4, 3, 0.5, [-1.0, 2.0]).unwrap();
        assert_eq!(g.cell_center(0, 0), [-0.75, 2.25]);
        assert_eq!(g.cell_center(3, 2), [0.75, 3.25]);
        assert_eq!(g.cell_at([0.74, 3.2]), Some((3, 2)));
        assert_eq!(g.cell_at([1.01, 3.2]), None);
        assert_eq!(g.cell_at([-1.01, 2.2]), None);
    }

    #[test]
    fn add_clamps_and_classes_follow_sign() {
        let mut g = BeliefGrid::new(2, 1, 1.0, [0.0, 0.0]).unwrap();
        g.add(0, 0, 200);
        g.add(0, 0, 200);
        g.add(1, 0, -1000);
        assert_eq!(g.cells(), &[255, -255]);
        assert_eq!(g.class(0, 0), CellClass::Free);
        assert_eq!(g.class(1, 0), CellClass::Occupied);
        let c = g.counts();
        assert_eq!((c.free, c.occupied, c.unknown), (1, 1, 0));
    }

    #[test]
    fn crop_keeps_metric_frame() {
        let mut g = BeliefGrid::new(10, 8, 0.1, [1.0, 1.0]).unwrap();
        g.set(3, 2, 100);
        g.set(6, 5, -100);
        let c = g.crop_to_known(0).unwrap();
        assert_eq!((c.width(), c.height()), (4, 4));
        assert_eq!(c.get(0, 0), 100);
        assert_eq!(c.get(3, 3), -100);
        let p = g.cell_center(6, 5);
        let q = c.cell_center(3, 3);
        assert!((p[0] - q[0]).abs() < 1e-12 && (p[1] - q[1]).abs() < 1e-12);
        let m = g.crop_to_known(100).unwrap();
        assert_eq!((m.width(), m.height()), (10, 8));
        assert!(
            BeliefGrid::new(3, 3, 0.1, [0.0, 0.0])
                .unwrap()
                .crop_to_known(1)
                .is_none()
        );
    }

    #[test]
    fn known_bounds_in_a_box_holding_the_known_cells() {
        let mut g = BeliefGrid::new(10, 8, 0.1, [0.0, 0.0]).unwrap();
        assert_eq!(g.known_bounds(), None);
        g.set(3, 2, 100);
        g.set(6, 5, -100);
        g.set(5, 1, 7);
        assert_eq!(g.known_bounds(), Some((3, 1, 6, 5)));
        for within in [(0, 0, 9, 7), (3, 1, 6, 5), (2, 0, 8, 6), (0, 0, 100, 100)] {
            assert_eq!(g.known_bounds_in(within), Some((3, 1, 6, 5)), "{within:?}");
        }
        assert_eq!(g.known_bounds_in((4, 2, 9, 7)), Some((6, 5, 6, 5)));
        assert_eq!(g.known_bounds_in((0, 6, 9, 7)), None);
        assert_eq!(g.known_bounds_in((5, 3, 4, 7)), None, "empty box");
    }

    #[test]
    fn known_bounds_in_equals_a_scan_of_every_cell() {
        let mut seed = 12345u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as usize
        };
        for _ in 0..300 {
            let (w, h) = (1 + next() % 12, 1 + next() % 12);
            let mut g = BeliefGrid::new(w, h, 0.1, [0.0, 0.0]).unwrap();
            for _ in 0..next() % 6 {
                g.set(next() % w, next() % h, 50);
            }
            let (a, b) = (next() % (w + 2), next() % (w + 2));
            let (c, d) = (next() % (h + 2), next() % (h + 2));
            let within = (a.min(b), c.min(d), a.max(b), c.max(d));
            let mut want: Option<(usize, usize, usize, usize)> = None;
            for j in within.1..=within.3.min(h - 1) {
                for i in within.0..=within.2.min(w - 1) {
                    if g.get(i, j) != 0 {
                        want = Some(want.map_or((i, j, i, j), |(i0, j0, i1, j1)| {
                            (i0.min(i), j0.min(j), i1.max(i), j1.max(j))
                        }));
                    }
                }
            }
            assert_eq!(g.known_bounds_in(within), want, "{w}x{h} {within:?}");
        }
    }

    #[test]
    fn classified_is_plus_minus_255() {
        let g = BeliefGrid::from_cells(3, 1, 1.0, [0.0, 0.0], vec![3, 0, -7]).unwrap();
        assert_eq!(g.classified().cells(), &[255, 0, -255]);
    }

    #[test]
    fn resampled_coarser_keeps_walls_frame_and_counts() {
        let g = crate::synthetic::rooms(40, 30, 0.05, 7);
        let c = g.resampled(0.1);
        assert_eq!((c.width(), c.height(), c.resolution()), (20, 15, 0.1));
        assert_eq!(c.origin(), g.origin());
        assert!((0..2).all(|k| (c.extent()[k] - g.extent()[k]).abs() < 1e-9));
        // Every occupied fine cell lies in an occupied coarse cell, and the coarse cells
        // are exactly the classes of their four fine cells (occupied wins, then free).
        for j in 0..g.height() {
            for i in 0..g.width() {
                if g.get(i, j) < 0 {
                    assert_eq!(c.get(i / 2, j / 2), -MAX_BELIEF);
                }
            }
        }
        let occupied_blocks = (0..15)
            .flat_map(|j| (0..20).map(move |i| (i, j)))
            .filter(|&(i, j)| (0..4).any(|k| g.get(2 * i + k % 2, 2 * j + k / 2) < 0))
            .count();
        let counts = c.counts();
        assert_eq!(counts.occupied, occupied_blocks);
        assert_eq!(counts.known() + counts.unknown, 300);
        assert_eq!(counts.unknown, 0, "rooms is fully known");
        // A size that does not divide: the last column and row are partial.
        let odd = g.window(0, 0, 39, 29).unwrap().resampled(0.1);
        assert_eq!((odd.width(), odd.height()), (20, 15));
        // Unknown stays unknown.
        let blank = BeliefGrid::new(8, 8, 0.05, [1.0, -2.0])
            .unwrap()
            .resampled(0.2);
        assert_eq!(blank.counts().unknown, 4);
        assert_eq!(blank.origin(), [1.0, -2.0]);
    }

    #[test]
    fn resampled_identity_and_finer() {
        let g = crate::synthetic::rooms(20, 16, 0.1, 3);
        assert_eq!(g.resampled(0.1), g);
        let f = g.resampled(0.05);
        assert_eq!((f.width(), f.height(), f.resolution()), (40, 32, 0.05));
        assert_eq!(f.origin(), g.origin());
        assert!((0..2).all(|k| (f.extent()[k] - g.extent()[k]).abs() < 1e-9));
        for j in 0..f.height() {
            for i in 0..f.width() {
                assert_eq!(f.get(i, j), g.get(i / 2, j / 2));
            }
        }
        assert_eq!(f.counts().occupied, 4 * g.counts().occupied);
        // Back down gives the original (classes only).
        assert_eq!(f.resampled(0.1), g.classified());
    }
}
