//! The options of the branch-and-bound search.

use crate::metric::DistanceKind;
use serde::{Deserialize, Serialize};

/// Options of the branch-and-bound search; `Default` gives the documented values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Options {
    /// Distance of the distance maps the bounds are built from (default Euclidean, the
    /// distance of the default fast ψ). The bounds are valid for a fast ψ of this distance
    /// and, for Euclidean, also for Manhattan.
    pub distance: DistanceKind,
    /// Refine the lattice winner below the lattice (default true).
    pub refine: bool,
    /// Compute the runner-up margin (default true).
    pub runner_up: bool,
    /// "Far from the winner": candidate centres more than this many cells apart … (default 10).
    pub far_cells: f64,
    /// … or rotations more than this many degrees apart (default 10).
    pub far_degrees: f64,
    /// The runner-up search prunes at winner ψ + this (cells of ψ, default 0.5); larger
    /// margins are reported as this value. Acceptance only needs to know whether the
    /// margin is above its threshold (0.2 by default); every cell of ψ the cap grows costs
    /// many bounds (on the built-in pair the runner-up search takes 28 s at 0.5, 71 s at 1.0).
    pub margin_cap: f64,
    /// Cap every ψ evaluation at `request.budget` (default false: an exact search is not cut
    /// short; see the module docs).
    pub honour_budget: bool,
    /// Coarse-to-fine (default 0: exact at full resolution). With `n > 0` the maps are
    /// halved `n` times (`halved`), the search is exact on
    /// the coarsest pair, and each finer level searches exactly a window around the previous
    /// winner (±`COARSE_WINDOW_CELLS` cells of
    /// the coarser level, ±`COARSE_WINDOW_STEPS`
    /// of its rotation steps): the result is the lattice optimum inside the final window, the runner-up margin that of
    /// the coarsest level. About `32ⁿ` times faster; exact only if the coarse optimum lies in
    /// the basin of the fine one.
    pub coarse_levels: u8,
    /// Occupied cells are grouped into blocks of `2^B` cells a side for bounds at level `L`
    /// with `B = L − block_shift[1]`, free cells with `B = L − block_shift[0]` (default
    /// `[1, 2]`: free space is large blobs whose distance terms vary slowly, walls are thin).
    pub block_shift: [u8; 2],
    /// Nodes at level `L` cover `2^g` lattice rotations, `g = L − rotation_shift` (at most
    /// `max_group`), so that coarse nodes bound several rotations at once (default 3: node by
    /// node, on the built-in pair the main search takes 12.5 s, against 16.8 s with 2 and
    /// 21.9 s with 3 and single-cell blocks up to level 3).
    pub rotation_shift: u8,
    /// The largest rotation group, as a power of two (default 5: 32 rotations per root).
    pub max_group: u8,
    /// Bound eight boxes at a time from min-pooled tables (`super::pooled_search`) when the
    /// objective is an overlap-aware fast ψ with capped distances (the merge's ψ; default
    /// true: on the built-in pair 0.5 s against 42 s, same optimum). False forces the
    /// node-by-node bounds (`block_shift`, `rotation_shift` and `max_group` apply only to
    /// those).
    pub pooled_bounds: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            distance: DistanceKind::Euclidean,
            refine: true,
            runner_up: true,
            far_cells: 10.0,
            far_degrees: 10.0,
            margin_cap: 0.5,
            honour_budget: false,
            coarse_levels: 0,
            block_shift: [1, 2],
            rotation_shift: 3,
            max_group: 5,
            pooled_bounds: true,
        }
    }
}
