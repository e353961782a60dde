//! Synthetic maps with known ground truth, for tests, benchmarks and examples: random
//! room-like layouts, moved copies and partial views of them.

use crate::geometry::Pose2;
use crate::grid::BeliefGrid;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A fully known, non-symmetric room layout of `width × height` cells: outer walls, a few
/// interior walls with gaps and some boxes, occupied = -255 and free = +255. The same seed
/// gives the same map on any machine.
pub fn rooms(width: usize, height: usize, resolution: f64, seed: u64) -> BeliefGrid {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut occ = vec![false; width * height];
    let mut fill = |i0: usize, j0: usize, i1: usize, j1: usize| {
        for j in j0.min(height - 1)..=j1.min(height - 1) {
            for i in i0.min(width - 1)..=i1.min(width - 1) {
                occ[j * width + i] = true;
            }
        }
    };
    let t = 1usize.max(width.min(height) / 60);
    fill(0, 0, width - 1, t);
    fill(0, height - 1 - t, width - 1, height - 1);
    fill(0, 0, t, height - 1);
    fill(width - 1 - t, 0, width - 1, height - 1);
    let n_walls = 3 + (width * height / 4000).min(6);
    for _ in 0..n_walls {
        if rng.random_bool(0.5) {
            let x = rng.random_range(width / 6..width * 5 / 6);
            let gap = rng.random_range(height / 5..height * 4 / 5);
            let g = 4 * t + 3;
            fill(x, 0, x + t, gap.saturating_sub(g));
            fill(x, gap + g, x + t, height - 1);
        } else {
            let y = rng.random_range(height / 6..height * 5 / 6);
            let gap = rng.random_range(width / 5..width * 4 / 5);
            let g = 4 * t + 3;
            fill(0, y, gap.saturating_sub(g), y + t);
            fill(gap + g, y, width - 1, y + t);
        }
    }
    for _ in 0..(4 + width * height / 2500).min(16) {
        let w = rng.random_range(2..=(width / 12).max(3));
        let h = rng.random_range(2..=(height / 12).max(3));
        let i = rng.random_range(t + 2..width - w - t - 2);
        let j = rng.random_range(t + 2..height - h - t - 2);
        fill(i, j, i + w, j + h);
    }
    let cells = occ.iter().map(|&o| if o { -255 } else { 255 }).collect();
    BeliefGrid::from_cells(width, height, resolution, [0.0, 0.0], cells)
        .expect("synthetic sizes are valid")
}

/// A copy of `grid` seen from another frame C, where `pose` is the pose of C in `grid`'s
/// frame: the copy has the same size and origin numbers, and cell (i, j) of the copy takes
/// the belief of the original at `pose.apply(centre)` (nearest cell, 0 off the grid). So the
/// true pose of the copy in the original is `pose`.
pub fn moved_copy(grid: &BeliefGrid, pose: &Pose2) -> BeliefGrid {
    let mut out = BeliefGrid::new(
        grid.width(),
        grid.height(),
        grid.resolution(),
        grid.origin(),
    )
    .expect("same shape as a valid grid");
    let pose = pose.point_transform();
    for j in 0..grid.height() {
        for i in 0..grid.width() {
            let p = pose.apply(out.cell_center(i, j));
            if let Some((a, b)) = grid.cell_at(p) {
                out.set(i, j, grid.get(a, b) as i32);
            }
        }
    }
    out
}

/// The cells of `grid` outside the window `[i0, i1) × [j0, j1)` set to unknown: a partial
/// view in the same frame.
pub fn keep_window(grid: &BeliefGrid, i0: usize, j0: usize, i1: usize, j1: usize) -> BeliefGrid {
    let mut out = grid.clone();
    for j in 0..grid.height() {
        for i in 0..grid.width() {
            if !(i0..i1).contains(&i) || !(j0..j1).contains(&j) {
                out.set(i, j, 0);
            }
        }
    }
    out
}

/// `grid` inside a border of `margin` unknown cells on every side, in the same frame.
pub fn padded(grid: &BeliefGrid, margin: usize) -> BeliefGrid {
    let (w, h) = (grid.width() + 2 * margin, grid.height() + 2 * margin);
    let r = grid.resolution();
    let o = grid.origin();
    let origin = [o[0] - margin as f64 * r, o[1] - margin as f64 * r];
    let mut out = BeliefGrid::new(w, h, r, origin).expect("a grown valid grid is valid");
    for j in 0..grid.height() {
        for i in 0..grid.width() {
            out.set(i + margin, j + margin, grid.get(i, j) as i32);
        }
    }
    out
}

/// An office floor that looks alike turned by 180°: a corridor along x with `rooms` rooms
/// of equal width on each side, the room walls symmetric about the floor's centre, but each
/// room's door at a random place along its corridor wall and a random desk in some rooms
/// (what tells the floor from its turned self). `width × height` cells, fully known,
/// occupied = -255, free = +255; the same seed gives the same floor on any machine.
pub fn turnable_floor(
    width: usize,
    height: usize,
    rooms: usize,
    resolution: f64,
    seed: u64,
) -> BeliefGrid {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut occ = vec![false; width * height];
    let fill = |occ: &mut Vec<bool>, v: bool, i0: usize, j0: usize, i1: usize, j1: usize| {
        for j in j0.min(height - 1)..=j1.min(height - 1) {
            for i in i0.min(width - 1)..=i1.min(width - 1) {
                occ[j * width + i] = v;
            }
        }
    };
    let t = 2usize;
    // Outer walls and the corridor's two walls (rows c0 and c1).
    let (c0, c1) = (height * 2 / 5, height * 3 / 5);
    fill(&mut occ, true, 0, 0, width - 1, t - 1);
    fill(&mut occ, true, 0, height - t, width - 1, height - 1);
    fill(&mut occ, true, 0, 0, t - 1, height - 1);
    fill(&mut occ, true, width - t, 0, width - 1, height - 1);
    fill(&mut occ, true, 0, c0, width - 1, c0 + t - 1);
    fill(&mut occ, true, 0, c1, width - 1, c1 + t - 1);
    // Room partitions, symmetric about the centre: x and width − 1 − x on both sides.
    let room = width / rooms.max(1);
    for k in 1..rooms.max(1) {
        let x = k * room;
        fill(&mut occ, true, x, 0, x + t - 1, c0);
        fill(&mut occ, true, x, c1, x + t - 1, height - 1);
    }
    let door = (room / 4).max(4);
    for k in 0..rooms.max(1) {
        for (row, inner) in [(c0, 0usize), (c1, 1)] {
            // Doors anywhere along the room's corridor wall: not symmetric.
            let x0 = k * room + t + 1;
            let at = rng.random_range(x0..(x0 + room).saturating_sub(door + 2 * t + 1).max(x0 + 1));
            fill(&mut occ, false, at, row, at + door, row + t - 1);
            if rng.random_bool(0.5) {
                // A desk.
                let (w, h) = (room / 4, (c0 / 5).max(2));
                let i =
                    rng.random_range(x0 + 2..(x0 + room).saturating_sub(w + 2 * t + 3).max(x0 + 3));
                let j = if inner == 0 {
                    rng.random_range(t + 3..(c0 - h - 3).max(t + 4))
                } else {
                    rng.random_range(c1 + t + 3..(height - h - t - 3).max(c1 + t + 4))
                };
                fill(&mut occ, true, i, j, i + w, j + h);
            }
        }
    }
    let cells = occ.iter().map(|&o| if o { -255 } else { 255 }).collect();
    BeliefGrid::from_cells(width, height, resolution, [0.0, 0.0], cells)
        .expect("synthetic sizes are valid")
}
