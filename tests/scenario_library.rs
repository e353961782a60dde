//! The scenario library (`scenarios/*.toml`): every scenario parses, states
//! its expectations, and — simulated — produces maps for which those expectations are
//! achievable: the truncated-ψ best alignment of each map k against map 0, searched on a
//! lattice around `relative_truth(k)`, lies within the stated bounds, and each map overlaps
//! map 0 (or, for `declined = true`, does not) — or, in the N-map scenarios, another map.

use mapmerge::merge::AcceptanceOptions;
use mapmerge::scenario::Scenario;
use mapmerge::sim::audit::{PoseWindow, alignment_to_map0, overlap_fraction};
use mapmerge::sim::{NoObserver, simulate};
use std::path::Path;

/// (file, translation bound m, rotation bound °); `None` = the merge must be declined.
const LIBRARY: &[(&str, Option<(f64, f64)>)] = &[
    ("default.toml", Some((0.15, 2.0))),
    ("halves.toml", Some((0.15, 2.0))),
    ("compass.toml", Some((0.15, 2.0))),
    ("three_robots.toml", Some((0.15, 2.0))),
    ("four_robots.toml", Some((0.15, 2.0))),
    ("small_overlap.toml", Some((0.15, 2.0))),
    ("spurious.toml", Some((0.15, 2.0))),
    ("drift.toml", Some((0.35, 3.0))),
    ("red_clutter.toml", Some((0.15, 2.0))),
    ("red_pair.toml", Some((0.15, 2.0))),
    ("yellow_tour.toml", Some((0.15, 2.0))),
    ("office_floor.toml", Some((0.15, 2.0))),
    ("split_pair.toml", None),
    ("orange_pair.toml", None),
];

fn load(name: &str) -> Scenario {
    Scenario::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(name),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

/// `mapmerge run scenarios/FILE` with the scenario's own options.
fn run_options(file: &str) -> mapmerge::app::run::RunOptions {
    mapmerge::app::run::RunOptions {
        scenario: Some(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("scenarios")
                .join(file),
        ),
        algorithm: None,
        seed: None,
        rrd: None,
        out: None,
    }
}

#[test]
fn library_states_its_expectations() {
    for (file, bounds) in LIBRARY {
        let s = load(file);
        let expect = s
            .expect
            .clone()
            .unwrap_or_else(|| panic!("{file}: no [expect]"));
        assert!(s.merge.is_some(), "{file}: no [merge]");
        match bounds {
            Some((t, r)) => {
                assert_eq!(expect.max_translation_error_m, Some(*t), "{file}");
                assert_eq!(expect.max_rotation_error_deg, Some(*r), "{file}");
                assert_ne!(expect.declined, Some(true), "{file}");
            }
            None => assert_eq!(expect.declined, Some(true), "{file}"),
        }
        assert!(s.end_s() <= 240.0, "{file}: keep the library fast");
    }
}

#[test]
fn library_bounds_are_achievable() {
    let lattice = PoseWindow::default();
    for (file, bounds) in LIBRARY {
        let s = load(file);
        let out = simulate(&s.sim, &mut NoObserver).unwrap();
        for k in 1..out.robots.len() {
            let rel = out.relative_truth(k);
            let ov = overlap_fraction(&out.robots[0].map, &out.robots[k].map, &rel);
            match bounds {
                // Declined because the maps share (almost) nothing: less than the acceptance's
                // minimum overlap, so no merge may accept them.
                None => assert!(
                    ov < AcceptanceOptions::default().min_overlap,
                    "{file}: map {k} overlaps map 0 by {ov}"
                ),
                // N maps merge in a chain: a map that hardly overlaps map 0 must overlap
                // another map, and is then aligned through it, not against map 0.
                Some(_) if ov <= 0.15 => {
                    let best = (1..out.robots.len())
                        .filter(|&m| m != k)
                        .map(|m| {
                            let rel = out
                                .relative_truth(m)
                                .inverse()
                                .compose(&out.relative_truth(k));
                            overlap_fraction(&out.robots[m].map, &out.robots[k].map, &rel)
                        })
                        .fold(ov, f64::max);
                    assert!(
                        best > 0.15,
                        "{file}: map {k} overlaps no map by more than {best}"
                    );
                }
                Some((t, r)) => {
                    let a = alignment_to_map0(&out, k, &lattice).unwrap();
                    let te = a.translation_error_m(out.resolution);
                    let re = a.offset_angle.abs().to_degrees();
                    assert!(
                        te <= *t + 1e-9 && re <= *r + 1e-9,
                        "{file}: map {k}'s best alignment is {te:.3} m / {re:.2}° from the truth"
                    );
                }
            }
        }
    }
}

/// Every scenario runs end to end (simulate → merge → score) with the default
/// strategy and meets its bounds (the ones whose maps share almost nothing are declined); and
/// each *accepted* map is within its scenario's bounds — a wrong merge is never accepted.
#[test]
fn library_runs_end_to_end_and_never_accepts_a_wrong_pose() {
    let mut missed = Vec::new();
    for (file, bounds) in LIBRARY {
        let options = run_options(file);
        let report = mapmerge::app::run::run(&options, &mut NoObserver)
            .unwrap_or_else(|e| panic!("{file}: {e}"));
        assert_eq!(
            report.algorithm,
            mapmerge::merge::DEFAULT_ALGORITHM,
            "{file}"
        );
        for (k, m) in report.maps.iter().enumerate().skip(1) {
            if !m.accepted {
                continue;
            }
            let (t, r) =
                bounds.unwrap_or_else(|| panic!("{file}: map {k} accepted, expected declined"));
            assert!(
                m.error.translation_m <= t && m.error.rotation_deg <= r,
                "{file}: map {k} accepted at {:.3} m / {:.2}° from the truth",
                m.error.translation_m,
                m.error.rotation_deg
            );
        }
        let check = report
            .expectation
            .as_ref()
            .expect("every library scenario states [expect]");
        eprintln!("{file}: bounds met: {} {:?}", check.met, check.failures);
        if !check.met {
            missed.push(format!("{file}: {:?}", check.failures));
        }
    }
    assert!(missed.is_empty(), "bounds not met: {missed:?}");
}

/// Every scenario file is in the library, so every one states bounds the tests check.
#[test]
fn every_scenario_file_is_in_the_library() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .expect("scenarios/ exists")
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    files.sort();
    let mut listed: Vec<String> = LIBRARY.iter().map(|(f, _)| f.to_string()).collect();
    listed.sort();
    assert_eq!(files, listed);
}

/// drift's maps bend (ω 0.930 at its best match, 0.896 at the truth): the default acceptance
/// takes the match on the pair's own evidence, with no threshold lowered in the file, and a
/// user who wants only near-certain matches declines it with `min_confidence`.
#[test]
fn drift_is_accepted_by_default_and_declined_when_stricter() {
    let options = run_options("drift.toml");
    let scenario = mapmerge::app::run::load_scenario(&options).expect("drift.toml loads");
    let defaults = mapmerge::app::run::merge_options(&scenario, &options).expect("valid [merge]");
    assert_eq!(
        defaults.acceptance,
        mapmerge::merge::AcceptanceOptions::default()
    );
    let sim = mapmerge::sim::simulate(&scenario.sim, &mut NoObserver).expect("simulates");
    let maps: Vec<_> = sim.robots.iter().map(|r| r.map.clone()).collect();
    let outcome = mapmerge::merge::merge_maps(&maps, &defaults, None).expect("merges");
    let m = &outcome.maps[1];
    assert!(m.accepted, "declined by default: {}", m.reason);
    let strict = mapmerge::merge::MergeOptions {
        acceptance: mapmerge::merge::AcceptanceOptions {
            min_confidence: (m.confidence + 1.0) / 2.0,
            ..defaults.acceptance
        },
        ..defaults
    };
    let outcome = mapmerge::merge::merge_maps(&maps, &strict, None).expect("merges");
    assert!(!outcome.maps[1].accepted, "{}", outcome.maps[1].reason);
    assert!(
        outcome.maps[1].reason.contains("confidence"),
        "{}",
        outcome.maps[1].reason
    );
}
