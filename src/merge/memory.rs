//! The merge's peak memory, estimated from the maps' sizes before it starts (beyond the
//! paper): what `mapmerge merge` states and what [`MergeOptions::max_memory_mb`] refuses.
//!
//! The estimate is linear in the cells of the maps cropped to their known cells: every map is
//! prepared once for all its pairs (its distance maps and runs, kept for the whole merge), and
//! one pair at a time is searched (the pyramid, the correlation tables, the per-thread offset
//! tables; for branch-and-bound its min-pooled tables). Calibrated on this project's
//! development set (`mapmerge merge … --json`, GNU time's peak, 2026-12-18): every measured
//! peak lies below the estimate (docs/reliability.md lists them).

use super::MergeOptions;
use crate::grid::BeliefGrid;
use crate::search::Algorithm;

/// Memory of the process before any map: the binary, the thread pool, buffers.
const BASE_BYTES: f64 = 28e6;
/// Per cell of every map, kept for the whole merge: its prepared side of ψ.
const PREPARED_BYTES_PER_CELL: f64 = 64.0;
/// Per cell of the largest pair, while it is searched: pyramid, tables, polish, acceptance.
const PAIR_BYTES_PER_CELL: f64 = 24.0;
/// Per cell of the largest pair and per thread: a correlation's offset table and sums.
const THREAD_BYTES_PER_CELL: f64 = 6.0;
/// Per cell of the largest pair, for branch-and-bound: its min-pooled tables and landings.
const EXACT_BYTES_PER_CELL: f64 = 120.0;

/// The merge's estimated peak memory, bytes, for `maps` merged with `options` on `threads`
/// threads (see the module docs).
pub fn estimated_peak_bytes(maps: &[BeliefGrid], options: &MergeOptions, threads: usize) -> u64 {
    let cells: Vec<f64> = maps
        .iter()
        .map(|m| {
            m.known_bounds().map_or(0.0, |(i0, j0, i1, j1)| {
                ((i1 - i0 + 1) * (j1 - j0 + 1)) as f64
            })
        })
        .collect();
    let all: f64 = cells.iter().sum();
    let mut sorted = cells.clone();
    sorted.sort_by(|a, b| b.total_cmp(a));
    let pair: f64 = sorted.iter().take(2).sum();
    let mut per_pair_cell = PAIR_BYTES_PER_CELL + THREAD_BYTES_PER_CELL * threads.max(1) as f64;
    if options.algorithm == Algorithm::BranchAndBound {
        per_pair_cell += EXACT_BYTES_PER_CELL;
    }
    (BASE_BYTES + PREPARED_BYTES_PER_CELL * all + per_pair_cell * pair) as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The estimate grows with the maps' known extent (not their canvas), with the threads,
    /// and more for the exact search; a limit below it refuses the merge with both figures,
    /// one above it lets it run.
    #[test]
    fn the_estimate_follows_the_maps_and_a_limit_refuses_it() {
        let small = crate::synthetic::rooms(60, 50, 0.05, 3);
        let large = crate::synthetic::rooms(240, 200, 0.05, 3);
        let padded = crate::synthetic::padded(&large, 300);
        let default = MergeOptions::default();
        let exact = MergeOptions {
            algorithm: Algorithm::BranchAndBound,
            ..default
        };
        let of = |maps: &[BeliefGrid], o: &MergeOptions, t| estimated_peak_bytes(maps, o, t);
        let (s, l) = (
            [small.clone(), small.clone()],
            [large.clone(), large.clone()],
        );
        assert!(of(&l, &default, 2) > of(&s, &default, 2));
        assert_eq!(
            of(&[padded.clone(), padded], &default, 2),
            of(&l, &default, 2)
        );
        assert!(of(&l, &default, 4) > of(&l, &default, 2));
        assert!(of(&l, &exact, 2) > of(&l, &default, 2));
        let estimate_mb = of(&l, &default, rayon::current_num_threads()) as f64 / 1e6;
        let refused = MergeOptions {
            max_memory_mb: Some(estimate_mb * 0.9),
            ..default
        };
        match crate::merge::merge_maps(&l, &refused, None) {
            Err(crate::merge::MergeError::TooMuchMemory {
                estimate_mb: e,
                limit_mb,
            }) => {
                assert!((e - estimate_mb).abs() < 1e-6 && limit_mb < e);
                let text = crate::merge::MergeError::TooMuchMemory {
                    estimate_mb: e,
                    limit_mb,
                }
                .to_string();
                assert!(text.contains("--max-memory"), "{text}");
            }
            other => panic!("not refused: {other:?}"),
        }
        let allowed = MergeOptions {
            max_memory_mb: Some(estimate_mb * 1.1),
            ..default
        };
        let out = crate::merge::merge_maps(&l, &allowed, None).unwrap();
        assert!((out.memory_estimate_mb - estimate_mb).abs() < 1e-6);
        // A limit that is not a positive number of MB is an error naming it, not no limit.
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let o = MergeOptions {
                max_memory_mb: Some(bad),
                ..default
            };
            let e = crate::merge::merge_maps(&s, &o, None).unwrap_err();
            assert!(
                matches!(e, crate::merge::MergeError::MemoryLimit(_)),
                "{bad}: {e}"
            );
        }
    }
}
