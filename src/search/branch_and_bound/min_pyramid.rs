//! Min pyramids (sparse tables) of distance maps: the minimum over any rectangle of cells in
//! O(1), from at most four overlapping power-of-two windows; what the node-by-node bounds
//! look distances up in.

use crate::metric::{DistanceKind, DistanceMap};

/// A min pyramid (sparse table) over a distance map: `levels[k][y·w + x]` is the minimum over
/// the `2^k × 2^k` window with lower-left cell `(x, y)`, defined where it fits in the grid.
#[derive(Debug, Clone)]
pub(super) struct MinPyramid {
    w: usize,
    levels: Vec<Vec<f32>>,
}

impl MinPyramid {
    /// The min pyramid of `d`.
    pub(super) fn new(d: &DistanceMap) -> MinPyramid {
        let (w, h) = (d.width(), d.height());
        let mut levels = vec![d.values().to_vec()];
        let mut k = 0;
        while (2usize << k) <= w.min(h) {
            let half = 1usize << k;
            let prev = &levels[k];
            let mut next = vec![f32::INFINITY; w * h];
            for y in 0..=(h - 2 * half) {
                for x in 0..=(w - 2 * half) {
                    let r0 = y * w + x;
                    let r1 = (y + half) * w + x;
                    next[r0] = prev[r0]
                        .min(prev[r0 + half])
                        .min(prev[r1])
                        .min(prev[r1 + half]);
                }
            }
            levels.push(next);
            k += 1;
        }
        MinPyramid { w, levels }
    }

    /// The minimum over the cells `[x0, x1] × [y0, y1]` (inclusive, inside the grid,
    /// non-empty): exact, from windows of the largest level that fits.
    #[inline(always)]
    pub(super) fn rect_min(&self, x0: i64, x1: i64, y0: i64, y1: i64) -> f32 {
        let wx = (x1 - x0 + 1) as u64;
        let wy = (y1 - y0 + 1) as u64;
        let m = wx.min(wy);
        let k = ((63 - m.leading_zeros()) as usize).min(self.levels.len() - 1);
        let step = 1i64 << k;
        let lev = &self.levels[k];
        let w = self.w;
        let at = |x: i64, y: i64| lev[y as usize * w + x as usize];
        if wx as i64 <= 2 * step && wy as i64 <= 2 * step {
            let (xb, yb) = (x1 - step + 1, y1 - step + 1);
            return at(x0, y0).min(at(xb, y0)).min(at(x0, yb)).min(at(xb, yb));
        }
        let mut best = f32::INFINITY;
        let mut y = y0;
        loop {
            let yy = y.min(y1 - step + 1);
            let mut x = x0;
            loop {
                let xx = x.min(x1 - step + 1);
                best = best.min(at(xx, yy));
                if xx == x1 - step + 1 {
                    break;
                }
                x += step;
            }
            if yy == y1 - step + 1 {
                break;
            }
            y += step;
        }
        best
    }
}

/// A lower bound of the capped distance at every integer position of the window
/// `[x0, x1] × [y0, y1]` of a `w × h` grid whose distance map (of `kind`) has min pyramid
/// `pyr`, positions off the grid included: the minimum over the window clamped to the grid,
/// plus the gap to the grid, at most `outside_cap` wherever a position may lie off the grid
/// (items 1 and 2 of [`super::bounds::BoundContext`]'s proof).
#[inline]
pub(super) fn window_bound(
    pyr: &MinPyramid,
    kind: DistanceKind,
    outside_cap: f32,
    [x0, x1, y0, y1]: [i64; 4],
    w: i64,
    h: i64,
) -> f32 {
    let l = pyr.rect_min(
        x0.clamp(0, w - 1),
        x1.clamp(0, w - 1),
        y0.clamp(0, h - 1),
        y1.clamp(0, h - 1),
    );
    if x0 < 0 || y0 < 0 || x1 >= w || y1 >= h {
        let gapx = (-x1).max(x0 - (w - 1)).max(0);
        let gapy = (-y1).max(y0 - (h - 1)).max(0);
        (l + kind.of(gapx as f32, gapy as f32)).min(outside_cap)
    } else {
        l
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::rooms;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn pyramid_rect_min_is_exact() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let g = rooms(37, 23, 0.1, 3);
        let d = DistanceMap::of_grid(
            &g,
            crate::grid::CellClass::Occupied,
            DistanceKind::Euclidean,
        );
        let p = MinPyramid::new(&d);
        for _ in 0..2000 {
            let x0 = rng.random_range(0..37i64);
            let x1 = rng.random_range(x0..37);
            let y0 = rng.random_range(0..23i64);
            let y1 = rng.random_range(y0..23);
            let mut m = f32::INFINITY;
            for y in y0..=y1 {
                for x in x0..=x1 {
                    m = m.min(d.get(x as usize, y as usize));
                }
            }
            assert_eq!(p.rect_min(x0, x1, y0, y1), m, "{x0} {x1} {y0} {y1}");
        }
    }
}
