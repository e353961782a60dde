//! Profiles branch-and-bound on the built-in scenario's pair with the bench's objective:
//! `cargo run --release --example bnb_profile` prints its `Stats` as JSON (time, ψ and
//! evaluations on stderr). Environment: `RUNNER_UP=0` skips the runner-up search,
//! `MARGIN_CAP=x`, `BLOCK_SHIFT=n` (occupied blocks), `ROTATION_SHIFT=n` override
//! `branch_and_bound::Options`, `POOLED=0` bounds node by node instead of by pooled tables,
//! `PAPER=1` searches the paper's ψ (untruncated, both classes) instead; `MAPS=a.yaml,b.yaml`
//! searches that pair as `mapmerge merge a.yaml b.yaml --algo branch-and-bound` does (cropped,
//! prepared, the merge's ψ); `TIME_LIMIT=s` stops the search after s seconds; `SYNTHETIC=side` the scale benchmark's synthetic pair of that side
//! (`mapmerge::scale::synthetic_pair`), prepared the same way.
use mapmerge::bench::{BenchOptions, cases_of_simulation};
use mapmerge::geometry::Pose2;
use mapmerge::grid::BeliefGrid;
use mapmerge::metric::{DistanceKind, FastPsi, PsiSettings};
use mapmerge::scenario::Scenario;
use mapmerge::search::branch_and_bound::{Options, run_with_stats};
use mapmerge::search::cases::PairCase;

fn main() {
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<f64>().ok());
    let mut options = Options::default();
    if let Some(m) = env("MARGIN_CAP") {
        options.margin_cap = m;
    }
    options.runner_up = env("RUNNER_UP") != Some(0.0);
    if let Some(b) = env("BLOCK_SHIFT") {
        options.block_shift[1] = b as u8;
    }
    if let Some(r) = env("ROTATION_SHIFT") {
        options.rotation_shift = r as u8;
    }
    options.pooled_bounds = env("POOLED") != Some(0.0);
    if let Some(side) = env("SYNTHETIC") {
        // The scale benchmark's synthetic pair.
        let pair = mapmerge::scale::synthetic_pair(side as usize);
        return profile_merged(&pair.m1, &pair.m2, pair.truth, &options);
    }
    if let Ok(maps) = std::env::var("MAPS") {
        let paths: Vec<&str> = maps.split(',').collect();
        let [a, b] = paths[..] else {
            fail(&format!(
                "MAPS: expected two map paths a.yaml,b.yaml, got {maps:?}"
            ));
        };
        let load = |p: &str| -> BeliefGrid {
            mapmerge::grid::ros::load_map(std::path::Path::new(p))
                .unwrap_or_else(|e| fail(&format!("{p}: {e}")))
        };
        // The truth is unknown: printed, not used.
        return profile_merged(&load(a), &load(b), Pose2::IDENTITY, &options);
    }
    let cases = cases_of_simulation(&Scenario::builtin_default(), "default").expect("simulates");
    let case = PairCase {
        m1: cases[0].m1.clone(),
        m2: cases[0].m2.clone(),
        truth: cases[0].truth,
    };
    // PAPER=1: the paper's ψ (Euclidean, untruncated, both classes).
    let psi = if env("PAPER") == Some(1.0) {
        PsiSettings::paper(DistanceKind::Euclidean)
    } else {
        BenchOptions::default().psi
    };
    let objective = psi.objective(&case.m1, &case.m2).expect("a valid pair");
    profile(&case, &objective, &options);
}

/// Searches `case` with `objective` and `options`; time, ψ and evaluations on stderr, the
/// statistics as JSON on stdout.
/// Prints `message` and exits with status 1.
fn fail(message: &str) -> ! {
    eprintln!("bnb_profile: {message}");
    std::process::exit(1)
}

/// Profiles `m1` against `m2` as `mapmerge merge --algo branch-and-bound` searches them:
/// cropped to their known cells, prepared, the merge's ψ.
fn profile_merged(m1: &BeliefGrid, m2: &BeliefGrid, truth: Pose2, options: &Options) {
    let merge = mapmerge::merge::MergeOptions::default();
    let prepared = |m: &BeliefGrid| match m.crop_to_known(0) {
        Some(known) => merge.prepared(&known),
        None => fail("a map has no known cell"),
    };
    let case = PairCase {
        m1: prepared(m1),
        m2: prepared(m2),
        truth,
    };
    let objective = merge
        .objective(&case.m1, &case.m2)
        .unwrap_or_else(|e| fail(&format!("the maps cannot be compared: {e}")));
    profile(&case, &objective, options);
}

fn profile(case: &PairCase, objective: &FastPsi, options: &Options) {
    let t = std::time::Instant::now();
    let mut request = case.request(2000, 0);
    // TIME_LIMIT=s: the search's deadline (`SearchRequest::deadline`).
    request.deadline = std::env::var("TIME_LIMIT")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .map(|s| t + std::time::Duration::from_secs_f64(s));
    let (result, stats) = run_with_stats(&case.problem(objective), &request, options, None);
    eprintln!(
        "{:.2} s, psi {:.4}, evaluations {}, pose {:?}, truth {:?}",
        t.elapsed().as_secs_f64(),
        result.best.evaluation.psi,
        result.evaluations,
        result.best.pose,
        case.truth
    );
    println!(
        "{}",
        serde_json::to_string_pretty(&stats).expect("serialises")
    );
}
