//! A map's cells of one class grouped into square blocks that share one bound (the coarse
//! levels of the node-by-node bounds).

use crate::metric::PreparedMap;

/// The cells of one class grouped into `2^B × 2^B` blocks: per block the bounding box of its
/// cells (inclusive cell indices) and their number.
#[derive(Debug, Clone, Default)]
pub(super) struct Blocks {
    /// `[i_min, i_max, j_min, j_max]` of each block's cells.
    pub(super) boxes: Vec<[i32; 4]>,
    /// Number of the class's cells in each block.
    pub(super) counts: Vec<u32>,
}

impl Blocks {
    /// The cells of class `class` of `prep` in blocks of `2^b` cells a side.
    pub(super) fn of(prep: &PreparedMap, class: usize, b: u32) -> Blocks {
        let side = 1usize << b;
        let bw = prep.width.div_ceil(side);
        let bh = prep.height.div_ceil(side);
        let mut acc: Vec<([i32; 4], u32)> =
            vec![([i32::MAX, i32::MIN, i32::MAX, i32::MIN], 0); bw * bh];
        for run in &prep.classes[class].runs {
            let j = run.j as i32;
            let mut i = run.i0 as usize;
            let end = (run.i0 + run.len) as usize;
            while i < end {
                let bi = i / side;
                let stop = end.min((bi + 1) * side);
                let e = &mut acc[(j as usize / side) * bw + bi];
                e.0[0] = e.0[0].min(i as i32);
                e.0[1] = e.0[1].max(stop as i32 - 1);
                e.0[2] = e.0[2].min(j);
                e.0[3] = e.0[3].max(j);
                e.1 += (stop - i) as u32;
                i = stop;
            }
        }
        let mut out = Blocks::default();
        for (bx, n) in acc {
            if n > 0 {
                out.boxes.push(bx);
                out.counts.push(n);
            }
        }
        out
    }
}
