//! Maps prepared once for fast evaluations (runs of cells per class, distance maps, cell
//! signs) and the affine map between the cell coordinates of two of them.

use crate::geometry::Pose2;
use crate::grid::{BeliefGrid, CellClass};
use crate::metric::distance::{DistanceKind, DistanceMap};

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
    pub(super) occupied: Vec<u8>,
    /// Per cell, row-major: 1.0 if occupied, else 0.0 (selects a known run's occupied terms).
    pub(super) occupied_mask: Vec<f64>,
    /// `occupied_before[k]`: the number of occupied cells among cells `0..k`, row-major, so
    /// that a known run's occupied cells are counted without walking them.
    pub(super) occupied_before: Vec<u32>,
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
    /// `unknown_cap`, at `unknown_cap` on unknown cells and off the grid (see the [`psi`](super) docs).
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
            let mut distance = DistanceMap::of_grid_truncated(grid, class, kind, cap);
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
        let (free, occupied) = rayon::join(|| prep(CellClass::Free), || prep(CellClass::Occupied));
        let classes = [free, occupied];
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
    /// Known cells (free and occupied).
    pub fn known_cells(&self) -> usize {
        self.classes[0].count + self.classes[1].count
    }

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
