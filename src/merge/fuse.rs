//! Fusion: the accepted maps' beliefs added in map 0's frame, clamped to ±255.

use super::{MAX_CANVAS_CELLS, MergeError};
use crate::geometry::Pose2;
use crate::grid::{BeliefGrid, MAX_BELIEF};
use rayon::prelude::*;

/// Fuses `layers` (each a grid and the pose of its frame in the first layer's frame) into the
/// first layer's frame: a canvas of the first layer's resolution, its cells aligned with the
/// first layer's, holding the first layer's whole grid and every other layer's known cells;
/// each layer resampled by nearest cell; beliefs added over the layers and clamped to ±255.
/// The first layer's pose is taken as the identity.
pub fn fuse(layers: &[(&BeliefGrid, Pose2)]) -> Result<BeliefGrid, MergeError> {
    let (base, _) = *layers.first().ok_or(MergeError::NoMaps)?;
    let res = base.resolution();
    let o = base.origin();
    // Canvas bounds, in base cells (may be negative): the base grid …
    let (mut lo, mut hi) = (
        [0i64, 0i64],
        [base.width() as i64 - 1, base.height() as i64 - 1],
    );
    // … grown to hold the corners of every other layer's known cells.
    for (g, pose) in &layers[1..] {
        let Some((i0, j0, i1, j1)) = g.known_bounds() else {
            continue;
        };
        let go = g.origin();
        let gr = g.resolution();
        for (ci, cj) in [(i0, j0), (i1 + 1, j0), (i0, j1 + 1), (i1 + 1, j1 + 1)] {
            let p = pose.apply([go[0] + ci as f64 * gr, go[1] + cj as f64 * gr]);
            let u = [((p[0] - o[0]) / res).floor(), ((p[1] - o[1]) / res).floor()];
            if !(u[0].is_finite() && u[1].is_finite()) || u[0].abs() > 1e9 || u[1].abs() > 1e9 {
                return Err(MergeError::CanvasTooLarge { cells: u64::MAX });
            }
            for a in 0..2 {
                lo[a] = lo[a].min(u[a] as i64);
                hi[a] = hi[a].max(u[a] as i64);
            }
        }
    }
    let (w, h) = ((hi[0] - lo[0] + 1) as u64, (hi[1] - lo[1] + 1) as u64);
    if w * h > MAX_CANVAS_CELLS {
        return Err(MergeError::CanvasTooLarge { cells: w * h });
    }
    let (w, h) = (w as usize, h as usize);
    let origin = [o[0] + lo[0] as f64 * res, o[1] + lo[1] as f64 * res];
    let mut sum = vec![0i32; w * h];
    for (g, pose) in layers {
        let inv = pose.inverse().point_transform();
        let go = g.origin();
        let gr = g.resolution();
        // The canvas cells this layer can reach: its known box moved by the pose.
        let Some((i0, j0, i1, j1)) = g.known_bounds() else {
            continue;
        };
        let (mut clo, mut chi) = ([i64::MAX; 2], [i64::MIN; 2]);
        for (ci, cj) in [(i0, j0), (i1 + 1, j0), (i0, j1 + 1), (i1 + 1, j1 + 1)] {
            let p = pose.apply([go[0] + ci as f64 * gr, go[1] + cj as f64 * gr]);
            let u = [
                ((p[0] - origin[0]) / res).floor() as i64,
                ((p[1] - origin[1]) / res).floor() as i64,
            ];
            for a in 0..2 {
                clo[a] = clo[a].min(u[a] - 1);
                chi[a] = chi[a].max(u[a] + 1);
            }
        }
        let (x0, x1) = (clo[0].max(0) as usize, chi[0].min(w as i64 - 1));
        let (y0, y1) = (clo[1].max(0) as usize, chi[1].min(h as i64 - 1));
        if x1 < 0 || y1 < 0 {
            continue;
        }
        // Rows are independent: in parallel (each cell's sum is the same either way).
        sum.par_chunks_mut(w)
            .enumerate()
            .skip(y0)
            .take(y1 as usize + 1 - y0)
            .for_each(|(y, row)| {
                for (x, cell) in row.iter_mut().enumerate().take(x1 as usize + 1).skip(x0) {
                    let centre = [
                        origin[0] + (x as f64 + 0.5) * res,
                        origin[1] + (y as f64 + 0.5) * res,
                    ];
                    if let Some((a, b)) = g.cell_at(inv.apply(centre)) {
                        *cell += g.get(a, b) as i32;
                    }
                }
            });
    }
    let m = MAX_BELIEF as i32;
    let cells = sum.into_iter().map(|v| v.clamp(-m, m) as i16).collect();
    Ok(BeliefGrid::from_cells(w, h, res, origin, cells).expect("a valid canvas"))
}
