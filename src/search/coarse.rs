//! The coarse modes of a pair (beyond the paper): both maps halved until they are small,
//! every pose of the coarsest [`Lattice`] scored, and the best poses that are pairwise far
//! apart: steps 1–3 of the coarse-to-fine strategy, whose windows refine them; the pooled
//! search of branch-and-bound seeds its incumbent around them.

use super::clamped::{ClampedTables, Sum, clamped_tables, quantized_tables};
use super::correlate::{Correlation, CorrelationCells, TranslationBox, correlate};
use super::lattice::Lattice;
use super::pyramid::{halvings, level_objective, levels_for};
use super::{Problem, Scored, SearchRequest, SearchSpace};
use crate::geometry::Pose2;
use crate::grid::BeliefGrid;
use crate::metric::psi::CellTransform;
use crate::metric::{DistanceKind, FastPsi, Objective};
use rayon::prelude::*;

/// What the coarse modes are made of; `Default` gives the documented values (the
/// coarse-to-fine strategy's options carry them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModeOptions {
    /// Halve the maps until each has at most this many known cells (default 1500: 200 × 200
    /// maps are halved twice).
    pub coarse_known_cells: usize,
    /// Every this-many-th rotation of the coarsest lattice is scored (default 2).
    pub rotation_stride: usize,
    /// Each pose is scored from every this-many-th known cell (default 1: every cell).
    pub cell_stride: usize,
    /// Distinct coarse poses kept (default 16).
    pub candidates: usize,
    /// "Far apart" at the coarsest level: candidate centres more than this many coarse cells
    /// apart … (default 3).
    pub far_cells: f64,
    /// … or rotations more than this many degrees apart (default 10).
    pub far_degrees: f64,
}

impl Default for ModeOptions {
    fn default() -> Self {
        ModeOptions {
            coarse_known_cells: 1500,
            rotation_stride: 2,
            cell_stride: 1,
            candidates: 16,
            far_cells: 3.0,
            far_degrees: 10.0,
        }
    }
}

/// ψ of `fast` at every translation `(a, b)` of `lattice` at rotation `k`, at `a·ny + b`.
///
/// The same function as [`FastPsi::psi_only`] at the lattice poses, computed translation by
/// translation from one walk of the cells: lattice translations are whole cells of map 1, so
/// an m2 cell's landing cell at translation `(a, b)` is its landing cell at `(0, 0)` shifted by
/// `(a, b)`, and an m1 cell's landing position in map 2 moves by `−Rᵀ(a, b)` cells. (Landing
/// cells may differ from [`FastPsi`]'s fixed-point walk where a position falls within
/// rounding of a cell edge; candidates are re-scored at the finer levels.)
///
/// With `clamped` ([`clamped_tables`] or [`quantized_tables`] of `fast`, and the
/// [`CorrelationCells`] of the whole lattice, which fix the cell stride), by [`correlate`],
/// whose sums are exact in f64 and in [`Quanta`](super::clamped::Quanta) alike.
pub fn score_rotation<T: Sum>(
    fast: &FastPsi,
    clamped: Option<(&ClampedTables<T>, &CorrelationCells)>,
    lattice: &Lattice,
    k: usize,
    stride: usize,
) -> Vec<f64> {
    if let Some((tables, cells)) = clamped {
        let bx = cells.translations();
        let psi = correlate(&Correlation {
            fast,
            tables,
            lattice,
            k,
            cells,
        });
        return (0..lattice.nx)
            .flat_map(|a| (0..lattice.ny).map(move |b| (a, b)))
            .map(|(a, b)| psi[b * bx.na() + a])
            .collect();
    }
    let (m1, m2) = (fast.map1(), fast.map2());
    let pose = lattice.pose(k, 0, 0);
    let weights = fast.class_weights();
    let count_outside = fast.unknown_cap().is_some();
    let t21 = CellTransform::new(m2, m1, &pose);
    let t12 = CellTransform::new(m1, m2, &pose.inverse());
    let cells = |runs: &[crate::metric::psi::Run], t: &CellTransform| -> Vec<[f64; 2]> {
        runs.iter()
            .flat_map(|r| (0..r.len).map(move |d| t.apply((r.i0 + d) as f64, r.j as f64)))
            .collect()
    };
    // Per class with weight > 0: m2's landing cells in m1 at (0, 0), m1's positions in m2.
    let mut terms: Vec<ClassLandings> = Vec::new();
    for (c, &w) in weights.iter().enumerate() {
        if w == 0.0 {
            continue;
        }
        let into1: Vec<[i64; 2]> = cells(&m2.classes[c].runs, &t21)
            .iter()
            .step_by(stride)
            .map(|u| [u[0].floor() as i64, u[1].floor() as i64])
            .collect();
        let into2: Vec<[f64; 2]> = cells(&m1.classes[c].runs, &t12)
            .into_iter()
            .step_by(stride)
            .collect();
        terms.push((c, into1, into2));
    }
    let (cs, sn) = (t12.cos, t12.sin);
    let (w1, h1, w2, h2) = (
        m1.width as i64,
        m1.height as i64,
        m2.width as i64,
        m2.height as i64,
    );
    let mut out = Vec::with_capacity(lattice.nx * lattice.ny);
    for a in 0..lattice.nx {
        for b in 0..lattice.ny {
            let mut psi = 0.0f64;
            // −Rᵀ(a, b) with R the rotation of the inverse pose's inverse, i.e. the pose's.
            let (dx, dy) = (
                -(cs * a as f64 - sn * b as f64),
                -(sn * a as f64 + cs * b as f64),
            );
            for (c, into1, into2) in &terms {
                let (d1, d2) = (&m1.classes[*c].distance, &m2.classes[*c].distance);
                let (v1, v2) = (d1.values(), d2.values());
                let (mut sum, mut n) = (0.0f64, 0usize);
                for &[x, y] in into1 {
                    let (x, y) = (x + a as i64, y + b as i64);
                    if x >= 0 && y >= 0 && x < w1 && y < h1 {
                        sum += v1[(y * w1 + x) as usize] as f64;
                        n += 1;
                    } else if count_outside {
                        sum += d1.get_extended(x, y) as f64;
                        n += 1;
                    }
                }
                psi += weights[*c] * fast.class_term(sum, n, m1.classes[*c].count);
                let mut sum = 0.0f64;
                for q in into2 {
                    let (x, y) = ((q[0] + dx).floor() as i64, (q[1] + dy).floor() as i64);
                    sum += if x >= 0 && y >= 0 && x < w2 && y < h2 {
                        v2[(y * w2 + x) as usize]
                    } else {
                        d2.get_extended(x, y)
                    } as f64;
                }
                psi += weights[*c] * fast.class_term(sum, into2.len(), m2.classes[*c].count);
            }
            out.push(psi);
        }
    }
    out
}

/// The tables the coarse scan correlates with, if any.
enum CoarseTables {
    /// Every value a small multiple of one quantum: exact sums in 16 bits.
    Quanta(ClampedTables<super::clamped::Quanta>),
    /// Exact sums in f64.
    Exact(ClampedTables<f64>),
    /// No tables (the objective is not overlap-aware and capped): poses scored cell by cell.
    None,
}

/// One weighted class of a rotation's scores: the class, map 2's cells' landing cells in map 1
/// and map 1's cells' positions in map 2 (cells), both at translation (0, 0).
type ClassLandings = (usize, Vec<[i64; 2]>, Vec<[f64; 2]>);

/// Scored poses ordered at a time while looking for candidates (the rest stay unordered).
const SORTED_AT_ONCE: usize = 4096;

/// Moves the `n` (or all, if fewer) poses `(ψ, index in scan order)` of lowest ψ to the front
/// of `scored`, in order of ψ then scan order (what a stable sort of the scores by ψ gives);
/// returns how many.
fn sort_prefix(scored: &mut [(f64, u64)], n: usize) -> usize {
    let order = |x: &(f64, u64), y: &(f64, u64)| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1));
    let n = n.min(scored.len());
    if n > 0 && n < scored.len() {
        scored.select_nth_unstable_by(n - 1, order);
    }
    scored[..n].sort_unstable_by(order);
    n
}

/// A candidate on its way down the levels: its pose, the rotation step it was found at,
/// and its ψ at that level.
#[derive(Debug, Clone, Copy)]
pub struct Candidate {
    /// The pose and its evaluation (with the level's objective).
    pub best: Scored,
    /// The rotation step of the level it was found at, radians.
    pub step: f64,
}

/// The coarse modes of a pair: the maps halved down to the coarsest level (`pyramid[0]` the
/// maps themselves), every coarse lattice pose scored, and the best distinct modes.
pub struct Coarse {
    /// The maps at every level, finest first.
    pub pyramid: Vec<(BeliefGrid, BeliefGrid)>,
    /// The best distinct coarse poses, best first, with the coarse rotation step.
    pub candidates: Vec<Candidate>,
    /// Coarse poses scored (ψ of the coarsest maps).
    pub scored: usize,
    /// Wall time of the halvings and of the coarsest level's distance maps and tables, and of
    /// the scoring and the choice of modes, seconds.
    pub seconds: [f64; 2],
}

/// Whether two poses are "far apart" at the coarsest level (`space` its resolution).
pub fn far_apart(space: &SearchSpace, options: &ModeOptions, p: &Pose2, q: &Pose2) -> bool {
    let (cp, cq) = (space.candidate(p), space.candidate(q));
    (cp[0] - cq[0]).hypot(cp[1] - cq[1]) > options.far_cells * space.resolution
        || p.rotation_distance(q) > options.far_degrees.to_radians()
}

/// The coarse modes of `problem` in `request.space` (see [`Coarse`]); `None` when the maps are
/// small enough to search at full resolution (no halving).
pub fn coarse_modes(
    problem: &Problem,
    request: &SearchRequest,
    options: &ModeOptions,
) -> Option<Coarse> {
    let levels = levels_for(problem.m1, problem.m2, options.coarse_known_cells);
    if levels == 0 {
        return None;
    }
    let t0 = std::time::Instant::now();
    let pyramid = halvings(problem.m1, problem.m2, levels);
    // Step 2: every coarse lattice pose.
    let (a, b) = &pyramid[levels as usize];
    let coarse = level_objective(problem.objective, a, b, levels, DistanceKind::Euclidean);
    let space = SearchSpace {
        resolution: a.resolution(),
        ..request.space
    };
    let lattice = Lattice::new(&space, a, b);
    let stride = options.cell_stride.max(1);
    // The coarsest tables hold a few multiples of one quantum where every distance beyond 0 is
    // capped (caps below a cell): summed in 16 bits; else in f64 (both exact).
    let tables = match quantized_tables(&coarse) {
        Some(quanta) => CoarseTables::Quanta(quanta),
        None => clamped_tables::<f64>(&coarse).map_or(CoarseTables::None, CoarseTables::Exact),
    };
    let cells = (!matches!(tables, CoarseTables::None))
        .then(|| CorrelationCells::new(&coarse, TranslationBox::all(&lattice), stride));
    let prepared = t0.elapsed().as_secs_f64();
    let rotations: Vec<usize> = (0..lattice.ntheta)
        .step_by(options.rotation_stride.max(1))
        .collect();
    // Every pose as (ψ, index in scan order: rotation, then a, then b), 16 bytes a pose, each
    // rotation writing its own slice.
    let per = lattice.nx * lattice.ny;
    let mut scored: Vec<(f64, u64)> = vec![(0.0, 0); rotations.len() * per];
    scored
        .par_chunks_mut(per.max(1))
        .zip(&rotations)
        .enumerate()
        .for_each(|(r, (slice, &k))| {
            let psi = match (&tables, &cells) {
                (CoarseTables::Quanta(t), Some(c)) => {
                    score_rotation(&coarse, Some((t, c)), &lattice, k, stride)
                }
                (CoarseTables::Exact(t), Some(c)) => {
                    score_rotation(&coarse, Some((t, c)), &lattice, k, stride)
                }
                _ => score_rotation::<f64>(&coarse, None, &lattice, k, stride),
            };
            for (n, (slot, p)) in slice.iter_mut().zip(psi).enumerate() {
                *slot = (p, (r * per + n) as u64);
            }
        });
    let used = scored.len();
    // Step 3: the best distinct modes.
    let far = |p: &Pose2, q: &Pose2| far_apart(&space, options, p, q);
    let mut candidates: Vec<Candidate> = Vec::new();
    let mut sorted = 0;
    for next in 0..scored.len() {
        if next == sorted {
            sorted += sort_prefix(&mut scored[sorted..], SORTED_AT_ONCE);
        }
        let n = scored[next].1 as usize;
        let (k, i, j) = (rotations[n / per], (n % per) / lattice.ny, n % lattice.ny);
        let pose = lattice.pose(k, i, j);
        if candidates.iter().all(|c| far(&c.best.pose, &pose)) {
            candidates.push(Candidate {
                best: Scored {
                    pose,
                    evaluation: coarse.evaluate(&pose),
                },
                step: lattice.dtheta * options.rotation_stride.max(1) as f64,
            });
            if candidates.len() >= options.candidates.max(1) {
                break;
            }
        }
    }
    Some(Coarse {
        pyramid,
        candidates,
        scored: used,
        seconds: [prepared, t0.elapsed().as_secs_f64() - prepared],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rotation's scores are the fast ψ of the lattice poses (up to landing cells
    /// within rounding of a cell edge, and sum order).
    #[test]
    fn rotation_scores_match_the_fast_psi() {
        let (m1, m2) = crate::search::testing::views_of_rooms();
        for (weights, unknown) in [([1.0, 1.0], None), ([0.0, 1.0], Some(2.0))] {
            let fast = FastPsi::build(&m1, &m2, DistanceKind::Euclidean, 4.0, unknown)
                .unwrap()
                .with_class_weights(weights)
                .unwrap();
            let space = SearchSpace::for_maps(&m1, &m2);
            let lattice = Lattice::new(&space, &m1, &m2);
            let (mut close, mut total) = (0, 0);
            for k in (0..lattice.ntheta).step_by(7) {
                let clamped = clamped_tables::<f64>(&fast);
                assert_eq!(clamped.is_some(), unknown.is_some());
                let cells = CorrelationCells::new(&fast, TranslationBox::all(&lattice), 1);
                let correlated = clamped.as_ref().map(|t| (t, &cells));
                let psi = score_rotation(&fast, correlated, &lattice, k, 1);
                assert_eq!(psi.len(), lattice.nx * lattice.ny);
                for (n, psi) in psi.into_iter().enumerate() {
                    let (a, b) = (n / lattice.ny, n % lattice.ny);
                    let exact = fast.psi_only(&lattice.pose(k, a, b));
                    total += 1;
                    if (psi - exact).abs() <= 1e-5 * exact.max(1.0) {
                        close += 1;
                    } else {
                        assert!(
                            (psi - exact).abs() < 0.05 * exact.max(1.0),
                            "{psi} vs {exact}"
                        );
                    }
                }
            }
            assert!(
                close as f64 >= 0.98 * total as f64,
                "{close} of {total} equal"
            );
        }
    }
}
