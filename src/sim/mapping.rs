//! Mapping: each robot turns its laser scans into its own belief grid, placed by its own
//! pose estimate — so the map's errors are exactly the simulated sensors' errors.
//!
//! **The map frame.** A robot's map lives in its *map frame* M: origin at the robot's start
//! position; with [`MapFrame::Compass`] (the default) its axes are those of the robot's
//! (miscalibrated) compass: a true heading θ reads `θ + δ` (δ the calibration offset), and
//! the fused heading estimate converges to that, so the true pose of M in the world is
//! `(x₀, y₀, −δ)` — the map's content is the world rotated by the compass offset. The robot
//! starts its heading estimate at the mean of its first few compass readings (taken standing
//! still), so the start transient is small. With [`MapFrame::Start`] the x-axis of M is the
//! robot's estimated heading at the start `c̄₀` (estimated heading 0 in M), and M's true
//! pose is `(x₀, y₀, c̄₀ − δ)`, i.e. the start heading up to the mean's compass noise.
//!
//! **Updates.** For every beam, the cells the beam crosses from the sensor to the measured
//! point (a grid DDA, Amanatides & Woo) get `+free_delta` and the cell of the measured point
//! `−occupied_delta`, clamped to [−255, 255]. A beam with no return clears free space up to
//! the maximum range if `clear_on_no_return` (off by default: a dropout then wrongly clears
//! cells behind a wall, even outside the arena) and marks no hit.
//!
//! **Size and cropping.** The internal grid is `width_cells × height_cells` cells centred on
//! M's origin (default: twice the arena's larger side, so any start fits). The output map is
//! cropped to its known cells plus `crop_margin_cells` (if `crop`); cropping keeps the metric
//! frame — cell centres keep their coordinates in M.
//!
//! **Changes.** The mapper records where it writes ([`MapChanges`]): a box holding every
//! cell written, so that the known cells can be found without reading the whole grid, and
//! per tile of 32 × 32 cells the last scan that made a cell of it occupied or not, so that
//! what depends on the occupied cells (the explorer's clearance) is redone only near them.

use crate::geometry::Pose2;
use crate::grid::BeliefGrid;
use serde::Deserialize;

/// How a robot's map frame is oriented (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum MapFrame {
    /// Axes of the robot's compass: the start heading estimate is the first compass reading.
    #[default]
    Compass,
    /// x-axis along the robot's heading at the start.
    Start,
}

/// Mapping parameters (`[mapping]` in a scenario).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MappingParams {
    /// Cell size, metres.
    pub resolution_m: f64,
    /// Grid columns; default twice the arena's larger side.
    pub width_cells: Option<usize>,
    /// Grid rows; default twice the arena's larger side.
    pub height_cells: Option<usize>,
    /// Belief added to each cell a beam crosses, in 1..=255.
    pub free_delta: i32,
    /// Belief subtracted from the cell a beam ends in, in 1..=255. Default 48, twice the
    /// free delta: a spurious return is cleared by the next two beams that cross its cell.
    /// (With 96 it takes four, few come, and the speckle of spurious "walls" makes two robots'
    /// maps disagree at their true alignment: ω 0.85–0.93 on the scenario library, against
    /// 0.91–0.96 with 48.)
    pub occupied_delta: i32,
    /// Whether a beam without return clears free space up to the maximum range.
    pub clear_on_no_return: bool,
    /// Whether the output map is cropped to its known cells.
    pub crop: bool,
    /// Unknown cells kept around the known ones when cropping.
    pub crop_margin_cells: usize,
    /// Orientation of the map frame.
    pub frame: MapFrame,
}

impl Default for MappingParams {
    fn default() -> Self {
        MappingParams {
            resolution_m: 0.05,
            width_cells: None,
            height_cells: None,
            free_delta: 24,
            occupied_delta: 48,
            clear_on_no_return: false,
            crop: true,
            crop_margin_cells: 5,
            frame: MapFrame::Compass,
        }
    }
}

impl MappingParams {
    /// The grid size for an arena of `extent` metres: `(width, height)` cells.
    pub fn grid_size(&self, extent: [f64; 2]) -> (usize, usize) {
        let auto = ((2.0 * extent[0].max(extent[1]) / self.resolution_m).ceil() as usize).max(1);
        (
            self.width_cells.unwrap_or(auto),
            self.height_cells.unwrap_or(auto),
        )
    }
}

/// Where a map has changed, as its [`Mapper`] records while writing: a box holding every
/// cell written so far (so every known cell; a cell can also return to 0, so the box may be
/// larger than the known cells'), and for each tile of [`TILE`](Self::TILE) ×
/// [`TILE`](Self::TILE) cells the last update (integrated scan, counted from 1) at which one
/// of its cells became or stopped being occupied (negative belief).
#[derive(Debug, Clone, PartialEq)]
pub struct MapChanges {
    /// Inclusive cell box `(i0, j0, i1, j1)` of the cells written, `None` before the first.
    written: Option<(usize, usize, usize, usize)>,
    /// Tiles per row and per column.
    tiles: (usize, usize),
    /// Per tile, row-major from the bottom row: the update of its last occupancy change, 0
    /// for none.
    occupancy: Vec<u32>,
    /// Updates so far.
    updates: u32,
}

impl MapChanges {
    /// Side of a tile, cells.
    pub const TILE: usize = 32;

    /// Nothing written yet to a `width × height` grid.
    pub fn new(width: usize, height: usize) -> MapChanges {
        let tiles = (width.div_ceil(Self::TILE), height.div_ceil(Self::TILE));
        MapChanges {
            written: None,
            tiles,
            occupancy: vec![0; tiles.0 * tiles.1],
            updates: 0,
        }
    }

    /// Every cell of `grid` possibly changed, at update 1: for a grid not built by a
    /// [`Mapper`].
    pub fn everything(grid: &BeliefGrid) -> MapChanges {
        let mut c = MapChanges::new(grid.width(), grid.height());
        c.written = Some((0, 0, grid.width() - 1, grid.height() - 1));
        c.updates = 1;
        c.occupancy.fill(1);
        c
    }

    /// An inclusive cell box `(i0, j0, i1, j1)` holding every cell written (every known
    /// cell), or `None` if nothing was written.
    pub fn written(&self) -> Option<(usize, usize, usize, usize)> {
        self.written
    }

    /// Updates (integrated scans) so far.
    pub fn updates(&self) -> u32 {
        self.updates
    }

    /// Tiles per row and per column: the grid's width and height divided by
    /// [`TILE`](Self::TILE), rounded up.
    pub fn tiles(&self) -> (usize, usize) {
        self.tiles
    }

    /// The update at which a cell of tile `(ti, tj)` (cells `ti·TILE ..` and `tj·TILE ..`)
    /// last became or stopped being occupied, 0 if none did. Panics outside the tiles.
    pub fn occupancy_changed(&self, ti: usize, tj: usize) -> u32 {
        assert!(
            ti < self.tiles.0 && tj < self.tiles.1,
            "tile outside the grid"
        );
        self.occupancy[tj * self.tiles.0 + ti]
    }

    /// Records writes to the cells of the inclusive box `(i0, j0, i1, j1)`.
    fn wrote(&mut self, (i0, j0, i1, j1): (usize, usize, usize, usize)) {
        self.written = Some(match self.written {
            None => (i0, j0, i1, j1),
            Some((a0, b0, a1, b1)) => (a0.min(i0), b0.min(j0), a1.max(i1), b1.max(j1)),
        });
    }

    /// Records that cell (i, j) became or stopped being occupied.
    fn flipped(&mut self, i: usize, j: usize) {
        self.occupancy[(j / Self::TILE) * self.tiles.0 + i / Self::TILE] = self.updates;
    }
}

/// One robot's map under construction.
#[derive(Debug, Clone)]
pub struct Mapper {
    grid: BeliefGrid,
    changes: MapChanges,
    free_delta: i32,
    occupied_delta: i32,
    clear_on_no_return: bool,
}

impl Mapper {
    /// An empty map of `width × height` cells of `params.resolution_m`, centred on the map
    /// frame's origin. `width`, `height` ≥ 1 and the resolution positive (validated).
    pub fn new(params: &MappingParams, width: usize, height: usize) -> Mapper {
        let res = params.resolution_m;
        let origin = [-(width as f64) * res / 2.0, -(height as f64) * res / 2.0];
        let grid = BeliefGrid::new(width, height, res, origin)
            .unwrap_or_else(|e| unreachable!("validated mapping parameters: {e}"));
        Mapper {
            grid,
            changes: MapChanges::new(width, height),
            free_delta: params.free_delta,
            occupied_delta: params.occupied_delta,
            clear_on_no_return: params.clear_on_no_return,
        }
    }

    /// The map so far.
    pub fn grid(&self) -> &BeliefGrid {
        &self.grid
    }

    /// Where the map has changed so far.
    pub fn changes(&self) -> &MapChanges {
        &self.changes
    }

    /// The map, consumed.
    pub fn into_grid(self) -> BeliefGrid {
        self.grid
    }

    /// Integrates one scan taken from `sensor` (the sensor's pose in the map frame, as the
    /// robot estimates it): `dirs[k]` is beam `k`'s direction (cos, sin) in the sensor frame
    /// and `ranges[k]` its reading in metres (`None` = no return); `max_range` in metres.
    pub fn integrate(
        &mut self,
        sensor: &Pose2,
        dirs: &[[f64; 2]],
        ranges: &[Option<f64>],
        max_range: f64,
    ) {
        self.changes.updates += 1;
        let (s, c) = (libm::sin(sensor.theta), libm::cos(sensor.theta));
        for (d, r) in dirs.iter().zip(ranges) {
            let (range, hit) = match r {
                Some(r) => (*r, true),
                None if self.clear_on_no_return => (max_range, false),
                None => continue,
            };
            let wx = c * d[0] - s * d[1];
            let wy = s * d[0] + c * d[1];
            self.trace(
                [sensor.x, sensor.y],
                [sensor.x + range * wx, sensor.y + range * wy],
                hit,
            );
        }
    }

    /// Free updates along the segment `a → b` (metres, map frame); the cell of `b` gets an
    /// occupied update if `hit`, a free one otherwise.
    fn trace(&mut self, a: [f64; 2], b: [f64; 2], hit: bool) {
        let res = self.grid.resolution();
        let o = self.grid.origin();
        let (w, h) = (self.grid.width() as i64, self.grid.height() as i64);
        let gx0 = (a[0] - o[0]) / res;
        let gy0 = (a[1] - o[1]) / res;
        let gx1 = (b[0] - o[0]) / res;
        let gy1 = (b[1] - o[1]) / res;
        let (mut i, mut j) = (gx0.floor() as i64, gy0.floor() as i64);
        let (ie, je) = (gx1.floor() as i64, gy1.floor() as i64);
        let (dx, dy) = (gx1 - gx0, gy1 - gy0);
        let si = if dx > 0.0 { 1 } else { -1 };
        let sj = if dy > 0.0 { 1 } else { -1 };
        let tdx = if dx != 0.0 {
            1.0 / dx.abs()
        } else {
            f64::INFINITY
        };
        let tdy = if dy != 0.0 {
            1.0 / dy.abs()
        } else {
            f64::INFINITY
        };
        let mut tx = if dx > 0.0 {
            (i as f64 + 1.0 - gx0) * tdx
        } else if dx < 0.0 {
            (gx0 - i as f64) * tdx
        } else {
            f64::INFINITY
        };
        let mut ty = if dy > 0.0 {
            (j as f64 + 1.0 - gy0) * tdy
        } else if dy < 0.0 {
            (gy0 - j as f64) * tdy
        } else {
            f64::INFINITY
        };
        let n = (ie - i).abs() + (je - j).abs();
        let free = self.free_delta;
        let grid = &mut self.grid;
        let changes = &mut self.changes;
        // The box of the cells this beam writes, recorded once at its end.
        let mut written = (usize::MAX, usize::MAX, 0, 0);
        let mut bump = |i: i64, j: i64, delta: i32| {
            if i >= 0 && j >= 0 && i < w && j < h {
                let (i, j) = (i as usize, j as usize);
                let (old, new) = grid.add(i, j, delta);
                written = (
                    written.0.min(i),
                    written.1.min(j),
                    written.2.max(i),
                    written.3.max(j),
                );
                if (old < 0) != (new < 0) {
                    changes.flipped(i, j);
                }
            }
        };
        for _ in 0..n {
            if i == ie && j == je {
                break;
            }
            bump(i, j, free);
            if tx < ty {
                tx += tdx;
                i += si;
            } else {
                ty += tdy;
                j += sj;
            }
        }
        if hit {
            bump(ie, je, -self.occupied_delta);
        } else {
            bump(ie, je, free);
        }
        if written.0 != usize::MAX {
            changes.wrote(written);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mapper() -> Mapper {
        let p = MappingParams {
            free_delta: 10,
            occupied_delta: 100,
            ..MappingParams::default()
        };
        Mapper::new(&p, 40, 40)
    }

    #[test]
    fn beam_marks_free_then_occupied() {
        let mut m = mapper();
        let dirs = [[1.0, 0.0]];
        m.integrate(&Pose2::new(0.01, 0.01, 0.0), &dirs, &[Some(0.5)], 3.0);
        let g = m.grid();
        let (i0, j0) = g.cell_at([0.01, 0.01]).unwrap();
        for k in 0..10 {
            assert_eq!(g.get(i0 + k, j0), 10, "cell {k}");
        }
        assert_eq!(g.get(i0 + 10, j0), -100);
        assert_eq!(g.get(i0 + 11, j0), 0);
        assert_eq!(g.counts().known(), 11);
    }

    #[test]
    fn diagonal_beams_are_connected_and_clamped() {
        let mut m = mapper();
        let d = std::f64::consts::FRAC_1_SQRT_2;
        for _ in 0..30 {
            m.integrate(&Pose2::new(0.0, 0.0, 0.3), &[[d, d]], &[Some(0.6)], 3.0);
        }
        let g = m.grid();
        assert!(g.cells().iter().all(|v| v.abs() <= 255));
        assert_eq!(g.counts().occupied, 1);
        assert!(g.counts().free >= 12);
        // No return, clearing: free all the way, no hit.
        let p = MappingParams {
            free_delta: 10,
            clear_on_no_return: true,
            ..MappingParams::default()
        };
        let mut m = Mapper::new(&p, 40, 40);
        m.integrate(&Pose2::new(0.0, 0.0, 0.0), &[[0.0, 1.0]], &[None], 0.5);
        assert_eq!(m.grid().counts().occupied, 0);
        assert_eq!(m.grid().counts().free, 11);
    }

    #[test]
    fn changes_hold_the_known_cells_and_the_last_occupancy_change_of_each_tile() {
        let p = MappingParams {
            free_delta: 10,
            occupied_delta: 20,
            clear_on_no_return: true,
            ..MappingParams::default()
        };
        let mut m = Mapper::new(&p, 40, 40);
        assert_eq!(m.changes().written(), None);
        m.integrate(&Pose2::new(0.0, 0.0, 0.0), &[[1.0, 0.0]], &[Some(0.5)], 3.0);
        m.integrate(&Pose2::new(0.0, 0.0, 0.0), &[[0.0, 1.0]], &[Some(0.3)], 3.0);
        let g = m.grid();
        let written = m.changes().written().unwrap();
        assert_eq!(g.known_bounds(), Some(written));
        assert_eq!(g.known_bounds_in(written), g.known_bounds());
        // The end cell of the first beam: -20, then two beams without return clearing up
        // to it make it 0 again (unknown); the box keeps it, the known cells end before.
        let (ie, je) = g.cell_at([0.5, 0.0]).unwrap();
        assert_eq!((g.get(ie, je), written.2), (-20, ie));
        // Every cell is in tile (0, 0); its last occupancy change is the second hit.
        let tile = |m: &Mapper| -> Vec<u32> {
            (0..4)
                .map(|k| m.changes().occupancy_changed(k % 2, k / 2))
                .collect()
        };
        assert_eq!((m.changes().tiles(), m.changes().updates()), ((2, 2), 2));
        assert_eq!(tile(&m), [2, 0, 0, 0]);
        m.integrate(&Pose2::new(0.0, 0.0, 0.0), &[[1.0, 0.0]], &[None], 0.5);
        assert_eq!(m.grid().get(ie, je), -10);
        assert_eq!(tile(&m), [2, 0, 0, 0], "still occupied");
        m.integrate(&Pose2::new(0.0, 0.0, 0.0), &[[1.0, 0.0]], &[None], 0.5);
        assert_eq!(tile(&m), [4, 0, 0, 0], "no longer occupied");
        let g = m.grid();
        assert_eq!(g.get(ie, je), 0);
        let written = m.changes().written().unwrap();
        assert_eq!(written.2, ie, "the box still reaches the cell");
        assert_eq!(g.known_bounds().unwrap().2, ie - 1);
        assert_eq!(g.known_bounds_in(written), g.known_bounds());
    }

    #[test]
    fn beams_leaving_the_grid_are_cut() {
        let mut m = mapper();
        m.integrate(
            &Pose2::new(0.0, 0.0, 0.0),
            &[[-1.0, 0.0]],
            &[Some(2.9)],
            3.0,
        );
        assert_eq!(m.grid().counts().known(), 21, "cells 20 down to 0");
    }
}
