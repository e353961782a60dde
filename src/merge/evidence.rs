//! The evidence a match is judged by: statistics of the pair at the found pose, each
//! measured against the pair's own alternatives, so that no statistic rests on one sensor's
//! absolute agreement level.
//!
//! - **Wall agreement within a cell** ([`WallAgreement`]): of the occupied cells of either map
//!   that land on cells the other map knows, the fraction within [`WALL_TOLERANCE_CELLS`] of an
//!   occupied cell of the other map; beside it the fraction the same test gives for *any*
//!   known cell landing there (the chance that a cell is near a wall), and Cohen's κ of the
//!   two, `(agreement − chance) / (1 − chance)`: 0 for walls that meet no more than chance,
//!   1 for walls that all meet. Thick, noisy walls (a Tango floor) and thin laser walls give
//!   different ω at the right pose, but both put walls on walls.
//! - **The rival**: the alternative mode of the same pair (a distinct pose the search kept)
//!   whose walls agree best; the gaps in ω and κ between the winner and the rival, both as the
//!   search left them, say how far the match stands out from the pair's own landscape.
//! - **Tiles** ([`TileAgreement`]): ω and κ per tile of the overlap, and the share of the overlap
//!   in tiles that disagree much more than the pair as a whole.
//! - **The confidence** ([`MODEL`], [`Evidence::confidence`]): a logistic function of six of
//!   these, fitted on the development set with one source held out (`docs/acceptance.md`).

use crate::geometry::Pose2;
use crate::grid::{BeliefGrid, CellClass};
use crate::metric::{DistanceKind, DistanceMap};
use crate::search::Scored;
use serde::{Deserialize, Serialize};

/// A wall cell agrees when an occupied cell of the other map lies within this many cells
/// (Euclidean, centre to centre: the 8-neighbourhood).
pub const WALL_TOLERANCE_CELLS: f32 = 1.5;

/// Wall agreement of a pair at one pose (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WallAgreement {
    /// Occupied cells (of both maps) landing on a cell the other map knows.
    pub walls: usize,
    /// Of those, the ones within the tolerance of an occupied cell of the other map.
    pub agreeing: usize,
    /// Known cells (of both maps) landing on a cell the other map knows.
    pub known: usize,
    /// Of those, the ones within the tolerance of an occupied cell of the other map.
    pub near_walls: usize,
    /// Known cells landing on a known cell of the other class that no wall within the
    /// tolerance explains: an occupied cell on free space farther than the tolerance from
    /// the other map's walls, or a free cell on a wall farther than the tolerance from its
    /// own map's walls.
    #[serde(default)]
    pub far_disagreeing: usize,
}

impl WallAgreement {
    /// The fraction of landing walls that meet a wall (0 without walls).
    pub fn agreement(&self) -> f64 {
        self.agreeing as f64 / self.walls.max(1) as f64
    }

    /// The fraction of landing known cells near a wall: what agreement chance gives.
    pub fn chance(&self) -> f64 {
        self.near_walls as f64 / self.known.max(1) as f64
    }

    /// ω within a cell's tolerance: the share of landing known cells that no disagreement
    /// farther than [`WALL_TOLERANCE_CELLS`] from a wall contradicts (1 without cells).
    pub fn tolerant_omega(&self) -> f64 {
        1.0 - self.far_disagreeing as f64 / self.known.max(1) as f64
    }

    /// Cohen's κ of agreement against chance: `(agreement − chance) / (1 − chance)`.
    pub fn kappa(&self) -> f64 {
        let c = self.chance();
        if c >= 1.0 {
            return 0.0;
        }
        (self.agreement() - c) / (1.0 - c)
    }
}

/// A pair of prepared maps with the distance of every cell to each map's walls, for
/// measuring wall agreement at many poses.
pub struct WallView<'a> {
    m1: &'a BeliefGrid,
    m2: &'a BeliefGrid,
    to_walls1: DistanceMap,
    to_walls2: DistanceMap,
}

impl<'a> WallView<'a> {
    /// The view of `m1` (reference) and `m2` (moved).
    pub fn new(m1: &'a BeliefGrid, m2: &'a BeliefGrid) -> WallView<'a> {
        let walls = |g: &BeliefGrid| {
            let cap = WALL_TOLERANCE_CELLS + 1.0;
            DistanceMap::of_grid_truncated(g, CellClass::Occupied, DistanceKind::Euclidean, cap)
        };
        let (to_walls1, to_walls2) = rayon::join(|| walls(m1), || walls(m2));
        WallView {
            m1,
            m2,
            to_walls1,
            to_walls2,
        }
    }

    /// Wall agreement with `m2` at `pose` in `m1`'s frame, both ways.
    pub fn at(&self, pose: &Pose2) -> WallAgreement {
        let (mut w, mut back) = (WallAgreement::default(), WallAgreement::default());
        rayon::join(
            || {
                one_way(
                    self.m2,
                    self.m1,
                    [&self.to_walls2, &self.to_walls1],
                    pose,
                    &mut w,
                )
            },
            || {
                one_way(
                    self.m1,
                    self.m2,
                    [&self.to_walls1, &self.to_walls2],
                    &pose.inverse(),
                    &mut back,
                )
            },
        );
        WallAgreement {
            walls: w.walls + back.walls,
            agreeing: w.agreeing + back.agreeing,
            known: w.known + back.known,
            near_walls: w.near_walls + back.near_walls,
            far_disagreeing: w.far_disagreeing + back.far_disagreeing,
        }
    }
}

/// How evenly the maps agree over the overlap: the overlap cut into square tiles of map 1's
/// cells, ω and κ per tile (see [`WallView::tiles`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TileAgreement {
    /// Tiles holding enough overlap to judge.
    pub tiles: usize,
    /// The lowest ω of a tile.
    pub worst_omega: f64,
    /// The lowest κ of a tile.
    pub worst_kappa: f64,
    /// The fraction of the overlap in tiles whose disagreement (1 − ω) is more than twice
    /// the overlap's as a whole.
    pub discordant: f64,
}

/// The overlap is cut into about this many tiles.
pub const TILES: f64 = 16.0;

impl WallView<'_> {
    /// Agreement per tile of the overlap with `m2` at `pose` (map 2's cells landing on map
    /// 1's known cells; tiles of map 1's grid, side `sqrt(overlap / TILES)` cells, judged when
    /// they hold a quarter of an even share of the overlap).
    pub fn tiles(&self, pose: &Pose2, overlap_cells: usize) -> TileAgreement {
        let side = ((overlap_cells as f64 / TILES).sqrt().max(8.0)) as usize;
        let (nx, ny) = (
            self.m1.width().div_ceil(side),
            self.m1.height().div_ceil(side),
        );
        // Per tile: agreeing, disagreeing, walls, agreeing walls, known, near walls.
        let mut t = vec![[0usize; 6]; nx * ny];
        landings(self.m2, self.m1, pose, |v, u, _, [a, b]| {
            let e = &mut t[(b / side) * nx + a / side];
            let (wall, other_wall) = (v < 0, u < 0);
            e[if wall == other_wall { 0 } else { 1 }] += 1;
            let near = self.to_walls1.get(a, b) <= WALL_TOLERANCE_CELLS;
            e[4] += 1;
            e[5] += near as usize;
            if wall {
                e[2] += 1;
                e[3] += near as usize;
            }
        });
        let total: usize = t.iter().map(|e| e[0] + e[1]).sum();
        let omega_all = t.iter().map(|e| e[0]).sum::<usize>() as f64 / total.max(1) as f64;
        let min_cells = (total as f64 / TILES / 4.0).max(20.0) as usize;
        let mut out = TileAgreement {
            worst_omega: 1.0,
            worst_kappa: 1.0,
            ..TileAgreement::default()
        };
        let mut discordant = 0;
        for e in t.iter().filter(|e| e[0] + e[1] >= min_cells) {
            let n = e[0] + e[1];
            let omega = e[0] as f64 / n as f64;
            // Only the tile's κ is read: its far disagreements are not counted.
            let w = WallAgreement {
                walls: e[2],
                agreeing: e[3],
                known: e[4],
                near_walls: e[5],
                ..WallAgreement::default()
            };
            out.tiles += 1;
            out.worst_omega = out.worst_omega.min(omega);
            if e[2] >= 10 {
                out.worst_kappa = out.worst_kappa.min(w.kappa());
            }
            if 1.0 - omega > 2.0 * (1.0 - omega_all) {
                discordant += n;
            }
        }
        out.discordant = discordant as f64 / total.max(1) as f64;
        out
    }
}

/// Adds to `w` the cells of `from` moved by `pose` into `to`'s frame; `walls` holds the
/// distances to `from`'s and to `to`'s walls.
fn one_way(
    from: &BeliefGrid,
    to: &BeliefGrid,
    walls: [&DistanceMap; 2],
    pose: &Pose2,
    w: &mut WallAgreement,
) {
    let [from_walls, to_walls] = walls;
    landings(from, to, pose, |v, u, [i, j], [a, b]| {
        let near = to_walls.get(a, b) <= WALL_TOLERANCE_CELLS;
        w.known += 1;
        w.near_walls += near as usize;
        if v < 0 {
            w.walls += 1;
            w.agreeing += near as usize;
            w.far_disagreeing += (u > 0 && !near) as usize;
        } else if u < 0 && from_walls.get(i, j) > WALL_TOLERANCE_CELLS {
            w.far_disagreeing += 1;
        }
    });
}

/// Calls `f(v, u, [i, j], [a, b])` for every known cell `(i, j)` of `from` (belief `v`) whose
/// centre, moved by `pose` into `to`'s frame, lands on a known cell `(a, b)` of `to` (belief
/// `u`).
fn landings(
    from: &BeliefGrid,
    to: &BeliefGrid,
    pose: &Pose2,
    mut f: impl FnMut(i16, i16, [usize; 2], [usize; 2]),
) {
    let (c, s) = (pose.theta.cos(), pose.theta.sin());
    let (res, o) = (from.resolution(), from.origin());
    let (to_res, to_o) = (to.resolution(), to.origin());
    let (tw, th) = (to.width() as f64, to.height() as f64);
    // Target cell coordinates (fractional) of `from`'s cell (i, j): u0 + i·du, v0 + i·dv.
    let (du, dv) = (c * res / to_res, s * res / to_res);
    let (width, cells, to_cells) = (from.width(), from.cells(), to.cells());
    for j in 0..from.height() {
        let y = o[1] + (j as f64 + 0.5) * res;
        let x0 = o[0] + 0.5 * res;
        let u0 = (c * x0 - s * y + pose.x - to_o[0]) / to_res;
        let v0 = (s * x0 + c * y + pose.y - to_o[1]) / to_res;
        for (i, &v) in cells[j * width..(j + 1) * width].iter().enumerate() {
            if v == 0 {
                continue;
            }
            let (fi, fj) = (u0 + i as f64 * du, v0 + i as f64 * dv);
            if !(fi >= 0.0 && fj >= 0.0 && fi < tw && fj < th) {
                continue;
            }
            let (a, b) = (fi as usize, fj as usize);
            let u = to_cells[b * to.width() + a];
            if u != 0 {
                f(v, u, [i, j], [a, b]);
            }
        }
    }
}

/// What the acceptance knows of a match: the found pose's statistics and its rival's.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Evidence {
    /// ω at the pose.
    pub omega: f64,
    /// Cells known in both maps at the pose.
    pub overlap_cells: usize,
    /// The overlap as a fraction of the smaller map's known cells.
    pub overlap_fraction: f64,
    /// The search's runner-up margin (ψ cells), when it reports one.
    pub margin: Option<f64>,
    /// Agreement per tile of the overlap at the pose.
    pub tiles: TileAgreement,
    /// Occupied cells of the map that has fewer (a map without walls cannot be placed).
    pub fewest_walls: usize,
    /// The winner as the search left it, before the polish: what the rival is compared with.
    pub searched: Mode,
    /// The distinct alternative mode with the most wall agreement, if the search kept one.
    pub rival: Option<Mode>,
}

/// One mode of a pair's landscape: a pose the search kept (its winner before the polish, or an
/// alternative) with its ψ, ω, overlap and wall agreement.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Mode {
    /// Its pose (of map 2 in map 1).
    pub pose: Pose2,
    /// ω there.
    pub omega: f64,
    /// ψ there.
    pub psi: f64,
    /// Cells known in both maps there.
    pub overlap_cells: usize,
    /// Wall agreement there.
    pub walls: WallAgreement,
}

impl Mode {
    /// The scored pose `s` with its wall agreement in `view`.
    pub fn at(s: &Scored, view: &WallView) -> Mode {
        Mode {
            pose: s.pose,
            omega: s.evaluation.omega,
            psi: s.evaluation.psi,
            overlap_cells: s.evaluation.overlap,
            walls: view.at(&s.pose),
        }
    }
}

/// A mode is chosen over the search's winner (mode 0) only when its κ is higher by more than
/// this: otherwise the objective decides. On the development set (`docs/acceptance.md`)
/// right winners were beaten by other modes' κ by at most 0.13 (bent Tango maps), while the
/// right mode beat a wrong winner (an E5 floor turned by 176–178°) by 0.31–0.55, and a
/// synthetic floor of alike rooms' wrong winner by 0.23–0.31.
pub const MODE_SWITCH_KAPPA: f64 = 0.2;

/// The index of the mode that is the match: the one whose walls agree best
/// ([`WallAgreement::kappa`]), the search's winner (index 0) unless another beats it by more
/// than [`MODE_SWITCH_KAPPA`]. ψ favours poses with more overlap than the truth (it charges every
/// cell of map 1 its distance to map 2's known cells); where a floor repeats (rooms of one
/// width, corridors alike turned), a wrong mode with more overlap can win ψ while the right
/// one puts more walls on walls.
pub fn chosen_mode(modes: &[Mode]) -> usize {
    let Some(first) = modes.first() else {
        return 0;
    };
    let mut best = (0, first.walls.kappa() + MODE_SWITCH_KAPPA);
    for (k, m) in modes.iter().enumerate().skip(1) {
        if m.walls.kappa() > best.1 {
            best = (k, m.walls.kappa());
        }
    }
    best.0
}

impl Evidence {
    /// κ of the walls at the chosen mode as the search left it ([`WallAgreement::kappa`]).
    pub fn kappa(&self) -> f64 {
        self.searched.walls.kappa()
    }
}

/// The largest ω gap and κ gap that count (ω and κ, winner minus rival): beyond them a match
/// stands out as clearly as it can, and a match without a rival that overlaps the maps
/// counts as standing out this much.
pub const GAP_CAPS: [f64; 2] = [0.1, 0.3];

/// Names of the features of [`Evidence::features`], in order (also the words the reasons
/// use).
pub const FEATURES: [&str; 6] = [
    "ω",
    "ω gap to the best other mode",
    "wall κ gap to the best other mode",
    "ω of the worst tile",
    "share of the overlap in discordant tiles",
    "runner-up margin",
];

/// The confidence model: a logistic function of the standardised features,
/// `σ(bias + Σ weight_k · (x_k − mean_k) / sd_k)`. Fitted by class-balanced logistic
/// regression (`docs/acceptance.md` says on which cases, and what it measures elsewhere).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfidenceModel {
    /// The constant term.
    pub bias: f64,
    /// One weight per feature.
    pub weights: [f64; 6],
    /// The calibration set's mean of each feature.
    pub means: [f64; 6],
    /// The calibration set's standard deviation of each feature.
    pub sds: [f64; 6],
}

/// The model the merge uses (see [`ConfidenceModel`]).
pub const MODEL: ConfidenceModel = ConfidenceModel {
    bias: 0.257669,
    weights: [7.23176, 1.33554, 0.083266, -0.508569, -1.27634, 1.21234],
    means: [0.914096, 0.0623747, 0.171614, 0.733622, 0.0900914, 0.532253],
    sds: [
        0.0628515, 0.0521803, 0.133733, 0.150664, 0.0488122, 0.344319,
    ],
};

impl ConfidenceModel {
    /// Each feature's contribution to the score (weight × standardised value).
    pub fn contributions(&self, x: &[f64; 6]) -> [f64; 6] {
        std::array::from_fn(|k| self.weights[k] * (x[k] - self.means[k]) / self.sds[k])
    }

    /// The confidence of features `x`, in [0, 1].
    pub fn confidence(&self, x: &[f64; 6]) -> f64 {
        let score = self.bias + self.contributions(x).iter().sum::<f64>();
        1.0 / (1.0 + (-score).exp())
    }
}

impl Evidence {
    /// The features the confidence is computed from, named by [`FEATURES`].
    pub fn features(&self) -> [f64; 6] {
        let rival = self.rival.filter(|r| r.overlap_cells > 0);
        let omega_gap = rival.map_or(GAP_CAPS[0], |r| self.searched.omega - r.omega);
        let kappa_gap = rival.map_or(GAP_CAPS[1], |r| {
            self.searched.walls.kappa() - r.walls.kappa().max(0.0)
        });
        [
            self.omega,
            omega_gap.min(GAP_CAPS[0]),
            kappa_gap.min(GAP_CAPS[1]),
            self.tiles.worst_omega,
            self.tiles.discordant,
            self.margin
                .map_or(0.0, |m| m.clamp(0.0, MARGIN_CAP) / MARGIN_CAP),
        ]
    }

    /// The confidence that the match is right ([`MODEL`]).
    pub fn confidence(&self) -> f64 {
        MODEL.confidence(&self.features())
    }

    /// The feature that speaks most against the match (the most negative contribution), with
    /// its value.
    pub fn weakest(&self) -> (&'static str, f64) {
        let x = self.features();
        let c = MODEL.contributions(&x);
        let k = (0..c.len())
            .min_by(|&a, &b| c[a].total_cmp(&c[b]))
            .unwrap_or(0);
        (FEATURES[k], x[k])
    }
}

/// A map with fewer occupied cells than this cannot be placed by its walls: its matches are
/// declined.
pub const MIN_WALL_CELLS: usize = 20;

/// Runner-up margins (ψ cells) count up to this.
pub const MARGIN_CAP: f64 = 2.0;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::{moved_copy, rooms};

    /// A map agrees with itself wall for wall; moved by a few cells it does not.
    #[test]
    fn walls_meet_at_the_truth_and_not_beside_it() {
        let world = rooms(120, 100, 0.1, 3);
        let view = WallView::new(&world, &world);
        let at = view.at(&Pose2::IDENTITY);
        assert!(at.walls > 500);
        assert_eq!(at.agreeing, at.walls);
        assert!((at.kappa() - 1.0).abs() < 1e-12, "{}", at.kappa());
        assert_eq!(at.far_disagreeing, 0);
        assert_eq!(at.tolerant_omega(), 1.0);
        assert!(at.chance() > 0.05 && at.chance() < 0.8, "{}", at.chance());
        let off = view.at(&Pose2::new(0.45, 0.25, 0.0));
        assert!(off.kappa() < 0.6 * at.kappa(), "{off:?}");
        // Walls four cells off the other map's cross its free space.
        assert!(off.far_disagreeing > off.walls / 4, "{off:?}");
        // One cell off, every wall is within the tolerance.
        let beside = view.at(&Pose2::new(0.1, 0.0, 0.0));
        assert_eq!(beside.far_disagreeing, 0, "{beside:?}");
        // A moved copy agrees at its true pose.
        let truth = Pose2::new(0.3, -0.2, 0.4);
        let moved = moved_copy(&world, &truth);
        let view = WallView::new(&world, &moved);
        let k = view.at(&truth).kappa();
        assert!(k > 0.85, "{k}");
        assert!(view.at(&Pose2::new(0.3, -0.2, 0.5)).kappa() < k);
    }
}
