//! Profiles branch-and-bound on the built-in scenario's pair with the bench's objective:
//! `cargo run --release --example bnb_profile` prints its `BnbStats` as JSON (time, ψ and
//! evaluations on stderr). Environment: `RUNNER_UP=0` skips the runner-up search,
//! `MARGIN_CAP=x`, `BLOCK_SHIFT=n` (occupied blocks), `ROTATION_SHIFT=n` override
//! `BnbOptions`, `SCANNED=0` bounds node by node instead of by scanned tables, `PAPER=1`
//! searches the paper's ψ (untruncated, both classes) instead.
use mapmerge::bench::{BenchOptions, cases_of_simulation};
use mapmerge::metric::FastPsi;
use mapmerge::scenario::Scenario;
use mapmerge::search::branch_and_bound::{BnbOptions, search_with};
use mapmerge::search::{Problem, SearchRequest, SearchSpace};

fn main() {
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<f64>().ok());
    if let Ok(maps) = std::env::var("MAPS") {
        return profile_merge_pair(&maps, env("SCANNED") != Some(0.0));
    }
    let cases = cases_of_simulation(&Scenario::builtin_default(), "default").expect("simulates");
    let case = &cases[0];
    let o = BenchOptions::default();
    // PAPER=1: the paper's ψ (Euclidean, untruncated, both classes).
    let objective = if env("PAPER") == Some(1.0) {
        FastPsi::new(&case.m1, &case.m2, o.distance)
    } else {
        FastPsi::build(&case.m1, &case.m2, o.distance, o.truncation, o.unknown_cap)
            .and_then(|f| f.with_class_weights([o.free_weight, 1.0]))
    }
    .expect("a valid pair");
    let problem = Problem {
        m1: &case.m1,
        m2: &case.m2,
        objective: &objective,
    };
    let request = SearchRequest {
        space: SearchSpace::for_maps(&case.m1, &case.m2),
        budget: 2000,
        seed: 0,
    };
    let mut options = BnbOptions::default();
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
    options.scanned = env("SCANNED") != Some(0.0);
    let t = std::time::Instant::now();
    let (result, stats) = search_with(&problem, &request, &options, None);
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

/// `MAPS=a.yaml,b.yaml`: the merge's pair (cropped, prepared, the merge's ψ), searched as
/// `mapmerge merge a.yaml b.yaml --algo branch-and-bound` searches it.
fn profile_merge_pair(maps: &str, scanned: bool) {
    let paths: Vec<&str> = maps.split(',').collect();
    let load = |p: &str| {
        let grid = mapmerge::grid::ros::load_map(std::path::Path::new(p)).expect("a ROS map");
        grid.crop_to_known(0).expect("known cells")
    };
    let merge = mapmerge::merge::MergeOptions::default();
    let (m1, m2) = (
        merge.prepared(&load(paths[0])),
        merge.prepared(&load(paths[1])),
    );
    let objective = merge.objective(&m1, &m2).expect("a valid pair");
    let problem = Problem {
        m1: &m1,
        m2: &m2,
        objective: &objective,
    };
    let request = SearchRequest {
        space: SearchSpace::for_maps(&m1, &m2),
        budget: 2000,
        seed: 0,
    };
    let options = BnbOptions {
        scanned,
        ..BnbOptions::default()
    };
    let t = std::time::Instant::now();
    let (result, stats) = search_with(&problem, &request, &options, None);
    eprintln!(
        "{:.2} s, psi {:.4}, evaluations {}, pose {:?}",
        t.elapsed().as_secs_f64(),
        result.best.evaluation.psi,
        result.evaluations,
        result.best.pose
    );
    println!(
        "{}",
        serde_json::to_string_pretty(&stats).expect("serialises")
    );
}
