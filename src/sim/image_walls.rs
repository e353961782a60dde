//! Walls from an occupancy image: a ROS map's occupied cells (and optionally its unknown
//! ones) as a bitmap, covered by few axis-aligned rectangles of whole cells.
//!
//! **The cover.** [`WallImage::rectangles`] scans the cells row by row from the bottom-left;
//! at every wall cell not yet covered it grows two candidate rectangles — along the row
//! first (the longest run of uncovered wall cells, then up while the next row holds the same
//! span), and up the column first (then right while the next column holds it) — and keeps
//! the larger, marking its cells covered. The rectangles do not overlap and their union is
//! exactly the wall cells, so a rasterisation at the image's resolution gives the image back;
//! a wall `n` cells long is one rectangle whether it runs along a row or a column.

use crate::grid::BeliefGrid;
use crate::grid::ros::{RosMapError, load_map};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What an image's unknown cells (belief 0) become.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum UnknownCells {
    /// Open space (only occupied cells are walls), as in ROS's `map_server`.
    #[default]
    Free,
    /// Walls: closes a partial map's unexplored outside.
    Wall,
}

/// A rectangle of whole cells: columns `i..i + w`, rows `j..j + h` (row 0 at the bottom).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellRect {
    /// First column.
    pub i: usize,
    /// First row (bottom).
    pub j: usize,
    /// Width, cells (≥ 1).
    pub w: usize,
    /// Height, cells (≥ 1).
    pub h: usize,
}

/// The wall cells of an occupancy image, bottom row first.
#[derive(Debug, Clone, PartialEq)]
pub struct WallImage {
    width: usize,
    height: usize,
    resolution: f64,
    wall: Vec<bool>,
}

impl WallImage {
    /// Reads a ROS map (`map.yaml` and its image); see [`WallImage::from_grid`].
    pub fn load(yaml: &Path, unknown: UnknownCells) -> Result<WallImage, RosMapError> {
        load_map(yaml).map(|g| WallImage::from_grid(&g, unknown))
    }

    /// The walls of a belief grid: its occupied cells (belief < 0), and its unknown cells
    /// (belief 0) with [`UnknownCells::Wall`]. The grid's origin is not kept.
    pub fn from_grid(grid: &BeliefGrid, unknown: UnknownCells) -> WallImage {
        let wall = grid
            .cells()
            .iter()
            .map(|&b| b < 0 || (b == 0 && unknown == UnknownCells::Wall))
            .collect();
        WallImage {
            width: grid.width(),
            height: grid.height(),
            resolution: grid.resolution(),
            wall,
        }
    }

    /// Width, cells.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height, cells.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Metres per cell.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// Whether cell `(i, j)` (row 0 at the bottom) is a wall; `false` outside the image.
    pub fn is_wall(&self, i: usize, j: usize) -> bool {
        i < self.width && j < self.height && self.wall[j * self.width + i]
    }

    /// How many cells are walls.
    pub fn wall_cells(&self) -> usize {
        self.wall.iter().filter(|&&b| b).count()
    }

    /// Non-overlapping rectangles whose union is exactly the wall cells (see the module
    /// docs), in the order they were found.
    pub fn rectangles(&self) -> Vec<CellRect> {
        let (w, h) = (self.width, self.height);
        let mut open = self.wall.clone();
        let mut out = Vec::new();
        for j in 0..h {
            for i in 0..w {
                if !open[j * w + i] {
                    continue;
                }
                let run = |open: &[bool], mut k: usize, step: usize, n: usize| {
                    let mut len = 0;
                    while len < n && open[k] {
                        len += 1;
                        k += step;
                    }
                    len
                };
                let span_open = |open: &[bool], k: usize, step: usize, n: usize| {
                    (0..n).all(|m| open[k + m * step])
                };
                // Along the row first, then up.
                let rw = run(&open, j * w + i, 1, w - i);
                let mut rh = 1;
                while j + rh < h && span_open(&open, (j + rh) * w + i, 1, rw) {
                    rh += 1;
                }
                // Up the column first, then right.
                let ch = run(&open, j * w + i, w, h - j);
                let mut cw = 1;
                while i + cw < w && span_open(&open, j * w + i + cw, w, ch) {
                    cw += 1;
                }
                let r = if cw * ch > rw * rh {
                    CellRect { i, j, w: cw, h: ch }
                } else {
                    CellRect { i, j, w: rw, h: rh }
                };
                for jj in r.j..r.j + r.h {
                    open[jj * w + r.i..jj * w + r.i + r.w].fill(false);
                }
                out.push(r);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::MAX_BELIEF;

    fn image(rows: &[&str], unknown: UnknownCells) -> WallImage {
        // Rows top first, as drawn; '#' wall, '?' unknown, '.' free.
        let h = rows.len();
        let w = rows[0].len();
        let mut cells = vec![0i16; w * h];
        for (r, row) in rows.iter().enumerate() {
            for (i, c) in row.chars().enumerate() {
                cells[(h - 1 - r) * w + i] = match c {
                    '#' => -MAX_BELIEF,
                    '.' => MAX_BELIEF,
                    _ => 0,
                };
            }
        }
        let g = BeliefGrid::from_cells(w, h, 0.1, [0.0, 0.0], cells).unwrap();
        WallImage::from_grid(&g, unknown)
    }

    fn covered(img: &WallImage, rects: &[CellRect]) -> Vec<u32> {
        let mut n = vec![0u32; img.width() * img.height()];
        for r in rects {
            for j in r.j..r.j + r.h {
                for i in r.i..r.i + r.w {
                    n[j * img.width() + i] += 1;
                }
            }
        }
        n
    }

    #[test]
    fn rectangles_cover_the_walls_exactly_once() {
        let img = image(
            &[
                "##########",
                "#....#...#",
                "#....#.#.#",
                "#..###.#.#",
                "#......#?#",
                "##.#######",
            ],
            UnknownCells::Free,
        );
        let rects = img.rectangles();
        let n = covered(&img, &rects);
        for j in 0..img.height() {
            for i in 0..img.width() {
                assert_eq!(
                    n[j * img.width() + i],
                    u32::from(img.is_wall(i, j)),
                    "({i}, {j})"
                );
            }
        }
        // Long walls along rows and columns are single rectangles.
        assert!(
            rects.contains(&CellRect {
                i: 0,
                j: 0,
                w: 1,
                h: 6
            }),
            "{rects:?}"
        );
        assert!(
            rects.contains(&CellRect {
                i: 3,
                j: 0,
                w: 7,
                h: 1
            }),
            "{rects:?}"
        );
        assert!(rects.len() <= 10, "{} rectangles: {rects:?}", rects.len());
    }

    #[test]
    fn unknown_cells_are_walls_on_request() {
        let rows = ["??#", "?.#"];
        assert_eq!(image(&rows, UnknownCells::Free).wall_cells(), 2);
        let walled = image(&rows, UnknownCells::Wall);
        assert_eq!(walled.wall_cells(), 5);
        assert!(walled.is_wall(0, 0) && !walled.is_wall(1, 0) && !walled.is_wall(3, 0));
        let rects = walled.rectangles();
        assert_eq!(covered(&walled, &rects).iter().sum::<u32>(), 5);
        assert_eq!(rects.len(), 3, "{rects:?}");
    }
}
