//! `mapmerge merge` as a user calls it: a map and a moved copy of it are merged at the known
//! pose (reported in the maps' own ROS frames, whatever unknown border they carry), maps that
//! share nothing are declined and not fused, the output files are written and load back, and
//! bad arguments fail with a message naming the file, writing nothing.
//!
//! The real-map test uses `../shared/data/real/carpin` ([`mapmerge::real_data`]): it skips with
//! a message when the data is absent and fails under CI. The success
//! rates over seeds are an `#[ignore]`d measurement:
//! `cargo test --test cli_merge -- --ignored --nocapture`.

use mapmerge::geometry::Pose2;
use mapmerge::grid::{BeliefGrid, CellClass, ros};
use mapmerge::merge::fuse;
use mapmerge::synthetic::{keep_window, moved_copy, padded, rooms};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn mapmerge() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mapmerge"))
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs `mapmerge merge ARGS --json`, expects success and one JSON object on stdout.
fn merge_json(args: &[&Path], extra: &[&str]) -> Value {
    let o = mapmerge()
        .arg("merge")
        .args(args)
        .args(extra)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "stdout is not one JSON object ({e}): {}",
            String::from_utf8_lossy(&o.stdout)
        )
    })
}

/// The pose rotating the plane by `theta` about `centre`, then shifting it by `shift` metres.
fn rotation_about(centre: [f64; 2], theta: f64, shift: [f64; 2]) -> Pose2 {
    let r = Pose2::new(0.0, 0.0, theta).rotate(centre);
    Pose2::new(
        centre[0] - r[0] + shift[0],
        centre[1] - r[1] + shift[1],
        theta,
    )
}

/// The centre of the box of `grid`'s known cells, metres.
fn known_centre(grid: &BeliefGrid) -> [f64; 2] {
    let (i0, j0, i1, j1) = grid.known_bounds().unwrap();
    let a = grid.cell_center(i0, j0);
    let b = grid.cell_center(i1, j1);
    [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0]
}

/// `grid` seen from a frame whose pose in `grid`'s frame is `truth`, cropped to its known
/// cells and then given a border of `border` unknown cells (all in the same frame), so the
/// pose of the result in `grid` is `truth` and its ROS origin is some odd number.
fn moved(grid: &BeliefGrid, truth: &Pose2, border: usize) -> BeliefGrid {
    let margin = grid.width().max(grid.height()) / 2 + 10;
    let copy = moved_copy(&padded(grid, margin), truth)
        .crop_to_known(0)
        .unwrap();
    padded(&copy, border)
}

fn save(dir: &Path, name: &str, grid: &BeliefGrid) -> PathBuf {
    let p = dir.join(format!("{name}.yaml"));
    ros::save_map(grid, &p).unwrap();
    p
}

fn pose_of(v: &Value) -> Pose2 {
    let f = |k: &str| {
        v[k].as_f64()
            .unwrap_or_else(|| panic!("transform key {k} in {v}"))
    };
    Pose2::new(f("x"), f("y"), f("theta"))
}

/// Checks `found` against `truth` for a moved map `m2`: the translations, and the positions
/// the two poses give the centre of `m2`'s known cells, within `cells` cells of `m2`; the
/// rotations within `degrees`.
fn assert_near(found: &Pose2, truth: &Pose2, m2: &BeliefGrid, cells: f64, degrees: f64) {
    let res = m2.resolution();
    let c = known_centre(m2);
    let (a, b) = (found.apply(c), truth.apply(c));
    let centre_err = (a[0] - b[0]).hypot(a[1] - b[1]) / res;
    let origin_err = found.translation_distance(truth) / res;
    let rot_err = found.rotation_distance(truth).to_degrees();
    assert!(
        centre_err <= cells && origin_err <= cells && rot_err <= degrees,
        "found {found:?}, truth {truth:?}: centre off by {centre_err:.2} cells, \
         translation by {origin_err:.2} cells, rotation by {rot_err:.3}°"
    );
}

const KEYS: [&str; 9] = [
    "algorithm",
    "maps",
    "transforms",
    "accepted",
    "omega",
    "psi",
    "stages",
    "evaluations",
    "seconds",
];

/// The listed keys are there with the right types, one entry per map; map 0 is the identity.
fn check_shape(v: &Value, maps: &[&Path]) {
    for k in KEYS {
        assert!(v.get(k).is_some(), "key {k} missing from {v}");
    }
    assert!(v["algorithm"].is_string());
    let listed: Vec<&str> = v["maps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_str().unwrap())
        .collect();
    let given: Vec<String> = maps.iter().map(|p| p.display().to_string()).collect();
    assert_eq!(listed, given);
    for k in ["transforms", "accepted", "omega", "psi"] {
        assert_eq!(v[k].as_array().unwrap().len(), maps.len(), "{k}");
    }
    for t in v["transforms"].as_array().unwrap() {
        let keys: Vec<&String> = t.as_object().unwrap().keys().collect();
        assert_eq!(keys.len(), 3, "{t}");
        pose_of(t);
    }
    assert_eq!(pose_of(&v["transforms"][0]), Pose2::IDENTITY);
    assert_eq!(v["accepted"][0], true);
    assert!(v["evaluations"].as_u64().unwrap() > 0);
    assert!(v["seconds"].as_f64().unwrap() >= 0.0);
    for k in ["omega", "psi"] {
        assert!(v[k].as_array().unwrap().iter().all(Value::is_f64), "{k}");
    }
    assert!(
        v["accepted"]
            .as_array()
            .unwrap()
            .iter()
            .all(Value::is_boolean)
    );
}

#[test]
fn moved_copy_is_found_in_the_original_frames_and_outputs_are_written() {
    let dir = tempfile::tempdir().unwrap();
    let world = rooms(120, 90, 0.05, 7);
    // Map 0 with an unknown border (origin (-0.6, -0.6)); map 1 a copy seen from a frame
    // turned by 30° and shifted, cropped and then bordered again: merge_maps crops both, the
    // pose must still be the one between the files' frames.
    let m1 = padded(&world, 12);
    let truth = rotation_about(known_centre(&world), 30f64.to_radians(), [0.45, -0.3]);
    let m2 = moved(&world, &truth, 9);
    let a = save(dir.path(), "a", &m1);
    let b = save(dir.path(), "b", &m2);
    assert!(ros::load_map(&b).unwrap().origin() != [0.0, 0.0]);

    let out = dir.path().join("merged.yaml");
    let png = dir.path().join("merged.png");
    let rrd = dir.path().join("merge.rrd");
    let v = merge_json(
        &[&a, &b],
        &[
            "--budget",
            "6000",
            "--out",
            out.to_str().unwrap(),
            "--png",
            png.to_str().unwrap(),
            "--rrd",
            rrd.to_str().unwrap(),
        ],
    );
    check_shape(&v, &[&a, &b]);
    assert_eq!(v["algorithm"], "coarse-to-fine");
    assert_eq!(v["accepted"], serde_json::json!([true, true]), "{v}");
    assert_near(&pose_of(&v["transforms"][1]), &truth, &m2, 2.0, 1.0);
    assert!(v["omega"][1].as_f64().unwrap() >= 0.95, "{v}");

    // The merged map loads back, in map 0's frame: its cells line up with map 0's.
    let merged = ros::load_map(&out).unwrap();
    assert!(ros::image_path_for(&out).is_file());
    assert_eq!(merged.resolution(), m1.resolution());
    let shift = [
        (m1.origin()[0] - merged.origin()[0]) / m1.resolution(),
        (m1.origin()[1] - merged.origin()[1]) / m1.resolution(),
    ];
    assert!(
        shift.iter().all(|s| (s - s.round()).abs() < 1e-6),
        "{shift:?}"
    );
    // Where map 0 knows a cell, the merged map mostly agrees (disagreeing beliefs cancel).
    let (mut known, mut same) = (0, 0);
    for j in 0..m1.height() {
        for i in 0..m1.width() {
            if m1.class(i, j) != CellClass::Unknown {
                known += 1;
                let (a, b) = merged.cell_at(m1.cell_center(i, j)).unwrap();
                same += usize::from(merged.class(a, b) == m1.class(i, j));
            }
        }
    }
    assert!(same as f64 >= 0.95 * known as f64, "{same} of {known}");
    for f in [&png, &dir.path().join("merged.overlay.png"), &rrd] {
        assert!(f.is_file(), "{} missing", f.display());
    }
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        names
            .iter()
            .all(|n| !n.ends_with(".partial") && !n.ends_with(".tmp")),
        "{names:?}"
    );
    verify_with_rerun_cli(&rrd);
    check_stages(&v);
}

/// The `stages` of a merge that wrote outputs: every stage named, none negative, the
/// coarse-to-fine search's parts within the search, the merge's stages within its wall time,
/// and loading and writing took time.
fn check_stages(v: &Value) {
    let stage = |name: &str| {
        v["stages"][name]
            .as_f64()
            .unwrap_or_else(|| panic!("stages.{name} missing: {v}"))
    };
    let merge_stages = [
        "prepare",
        "search",
        "polish",
        "acceptance",
        "placement",
        "fusion",
    ];
    for name in merge_stages
        .iter()
        .chain(&["pyramid", "coarse_scan", "windows", "load", "write"])
    {
        assert!(stage(name) >= 0.0, "{name}: {v}");
    }
    let parts = stage("pyramid") + stage("coarse_scan") + stage("windows");
    assert!(parts > 0.0 && parts <= stage("search") * 1.001, "{v}");
    let merged: f64 = merge_stages.iter().map(|n| stage(n)).sum();
    let seconds = v["seconds"].as_f64().unwrap();
    assert!(merged <= seconds * 1.001 && merged >= 0.5 * seconds, "{v}");
    assert!(stage("load") > 0.0 && stage("write") > 0.0, "{v}");
}

/// Runs `rerun rrd verify` when the rerun CLI is installed; skips with a message otherwise.
fn verify_with_rerun_cli(rrd: &Path) {
    match Command::new("rerun")
        .args(["rrd", "verify"])
        .arg(rrd)
        .output()
    {
        Ok(o) => {
            let said = format!("{}{}", String::from_utf8_lossy(&o.stdout), stderr(&o));
            assert!(
                o.status.success() && said.contains("1 file verified without error"),
                "{said}"
            );
        }
        Err(_) => eprintln!("skipping `rerun rrd verify`: the rerun CLI is not installed"),
    }
}

#[test]
fn maps_that_share_nothing_are_declined_and_not_fused() {
    let dir = tempfile::tempdir().unwrap();
    let a = save(dir.path(), "a", &rooms(90, 70, 0.05, 11));
    let b = save(dir.path(), "b", &rooms(80, 100, 0.05, 12));
    let out = dir.path().join("merged.yaml");
    let o = mapmerge()
        .arg("merge")
        .arg(&a)
        .arg(&b)
        .args(["--budget", "1000", "--algo", "adaptive-walk", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("DECLINED")
            && text.contains("b.yaml")
            && text.contains("1 of 2 maps declined"),
        "{text}"
    );
    // The merged map is map 0 alone, cell for cell, in its frame.
    let merged = ros::load_map(&out).unwrap();
    let first = ros::load_map(&a).unwrap();
    assert_eq!(merged, first);

    let v = merge_json(&[&a, &b], &["--budget", "1000"]);
    check_shape(&v, &[&a, &b]);
    assert_eq!(v["accepted"], serde_json::json!([true, false]), "{v}");
    let reason = v["reasons"][1].as_str().unwrap();
    assert!(reason.contains("declined"), "{reason}");
}

/// By default the exact strategy declines maps that share nothing in about the default's time,
/// without a time limit: the default search's best pose is far below the confidence the proof
/// is run for, so the pair is declined on it, marked unfinished ("declined_before_proof", no
/// gap) with a note on stderr. (A 60 s limit guards the test: a proof that ran would stop
/// there, marked "deadline".) A confidence outside [0, 1] is a usage error
/// (`the_exact_search_stops_at_its_time_limit_and_memory_is_bounded`).
#[test]
fn the_exact_search_declines_maps_that_share_nothing_without_proving() {
    let dir = tempfile::tempdir().unwrap();
    let a = save(dir.path(), "a", &rooms(240, 200, 0.05, 11));
    let b = save(dir.path(), "b", &rooms(220, 240, 0.05, 12));
    let run = |algo: &str| {
        let t0 = std::time::Instant::now();
        let o = mapmerge()
            .arg("merge")
            .arg(&a)
            .arg(&b)
            .args(["--algo", algo, "--time-limit", "60", "--json"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        let v: Value = serde_json::from_slice(&o.stdout).unwrap();
        (v, stderr(&o), t0.elapsed().as_secs_f64())
    };
    let (v, err, exact_s) = run("branch-and-bound");
    assert_eq!(v["accepted"], serde_json::json!([true, false]), "{v}");
    let unfinished = &v["pairs"][0]["unfinished"];
    assert_eq!(unfinished["cause"], "declined_before_proof", "{v}");
    assert!(unfinished["gap"].is_null(), "{v}");
    let reason = v["reasons"][1].as_str().unwrap();
    assert!(reason.contains("the exact search was not run"), "{reason}");
    assert!(err.contains("the exact search was not run"), "{err}");
    // The default's own decision, pose and confidence.
    let (d, _, default_s) = run("coarse-to-fine");
    assert_eq!(d["transforms"], v["transforms"]);
    assert_eq!(d["confidence"], v["confidence"]);
    assert!(d["pairs"][0]["unfinished"].is_null(), "{d}");
    assert!(
        exact_s < 10.0 * default_s + 5.0,
        "{exact_s} s against {default_s} s"
    );
}

/// The exact search honours its time limit on a building floor whose landscape is flat (two
/// E5 Tango maps at 0.05 m, `../shared` data; skipped without it): one stage of its descent,
/// or the poses left at its end, take tens of seconds there, so it looks at the deadline
/// within them. The search cannot stop before its first pose (from coarse-to-fine's coarse
/// modes), so the limit is set that far past the time a tiny limit takes.
#[test]
fn the_exact_search_stops_at_its_time_limit_on_a_flat_building_floor() {
    let Some(data) = mapmerge::real_data::real_data_dir() else {
        return;
    };
    let e5 = data.join("halmstad-e5");
    let run = |limit: f64| {
        let t0 = std::time::Instant::now();
        let o = mapmerge()
            .arg("merge")
            .arg(e5.join("E5_03.yaml"))
            .arg(e5.join("E5_11.yaml"))
            .args(["--algo", "branch-and-bound", "--exact-min-confidence", "0"])
            .args(["--json", "--time-limit"])
            .arg(limit.to_string())
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        let v: Value = serde_json::from_slice(&o.stdout).unwrap();
        assert!(v["pairs"][0]["unfinished"]["gap"].is_number(), "{v}");
        t0.elapsed().as_secs_f64()
    };
    let first_pose = run(1e-6);
    let limit = first_pose + 4.0;
    let took = run(limit);
    // After the limit: the pose's polish and acceptance (well under a second) and the chunk of
    // bounds or the pose in progress; without those checks, the rest of a stage (≈ 20 s).
    assert!(
        took < limit + 6.0,
        "{took:.1} s for a limit of {limit:.1} s"
    );
}

/// The exact search on maps that share nothing (a flat landscape its bounds prune little),
/// asked to prove every pair (`--exact-min-confidence 0`), stops at `--time-limit`: the map
/// is declined, the pair's search is marked unfinished with
/// its gap in the JSON and a note on stderr, and the command returns soon after the limit. A
/// limit that is not a positive number of seconds, a memory limit that is not a positive
/// number of MB and an exact-search confidence outside [0, 1] are usage errors. A memory limit
/// below the merge's estimate refuses it before any work.
#[test]
fn the_exact_search_stops_at_its_time_limit_and_memory_is_bounded() {
    let dir = tempfile::tempdir().unwrap();
    let a = save(dir.path(), "a", &rooms(240, 200, 0.05, 11));
    let b = save(dir.path(), "b", &rooms(220, 240, 0.05, 12));
    let t0 = std::time::Instant::now();
    let o = mapmerge()
        .arg("merge")
        .arg(&a)
        .arg(&b)
        .args([
            "--algo",
            "branch-and-bound",
            "--exact-min-confidence",
            "0",
            "--time-limit",
            "0.3",
            "--json",
        ])
        .output()
        .unwrap();
    let took = t0.elapsed().as_secs_f64();
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["accepted"], serde_json::json!([true, false]), "{v}");
    assert_eq!(v["time_limit"], serde_json::json!(0.3));
    let gap = v["pairs"][0]["unfinished"]["gap"].as_f64();
    assert!(gap.is_some_and(|g| g >= 0.0), "{v}");
    assert!(
        stderr(&o).contains("stopped at the time limit (0.3 s)"),
        "{}",
        stderr(&o)
    );
    // The limit, then the polish and the acceptance of one pose: well under a minute.
    assert!(took < 30.0, "{took} s");
    // Without a limit nothing is marked.
    let v = merge_json(&[&a, &b], &["--budget", "500"]);
    assert!(v["pairs"][0]["unfinished"].is_null(), "{v}");
    // A memory limit below the estimate refuses the merge with both figures, before any work.
    let out = dir.path().join("never.yaml");
    let o = mapmerge()
        .arg("merge")
        .arg(&a)
        .arg(&b)
        .args(["--max-memory", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("would need about") && err.contains("--max-memory"),
        "{err}"
    );
    assert!(!out.exists());
    let v = merge_json(&[&a, &b], &["--max-memory", "none"]);
    assert!(
        v["memory_estimate_mb"].as_f64().is_some_and(|m| m > 1.0),
        "{v}"
    );
    assert!(v["max_memory_mb"].is_null(), "{v}");
    let bad_values = [
        ("--max-memory", &["0", "-5", "lots"][..]),
        ("--time-limit", &["0", "-1", "nan", "inf", "soon"]),
        ("--exact-min-confidence", &["-0.1", "1.5", "nan"]),
    ];
    for (flag, values) in bad_values {
        for bad in values {
            let o = mapmerge()
                .arg("merge")
                .arg(&a)
                .arg(&b)
                .arg(format!("{flag}={bad}"))
                .output()
                .unwrap();
            assert_eq!(o.status.code(), Some(2), "{flag} {bad}");
            assert!(stderr(&o).contains(flag), "{}", stderr(&o));
        }
    }
}

#[test]
fn of_three_maps_the_unrelated_one_is_declined_and_the_others_fused() {
    let dir = tempfile::tempdir().unwrap();
    let world = rooms(100, 80, 0.05, 21);
    let truth = rotation_about(known_centre(&world), -50f64.to_radians(), [0.3, 0.2]);
    let m2 = moved(&world, &truth, 0);
    let a = save(dir.path(), "a", &world);
    let c = save(dir.path(), "c", &rooms(70, 90, 0.05, 22));
    let b = save(dir.path(), "b", &m2);
    let out = dir.path().join("merged.yaml");
    let v = merge_json(
        &[&a, &c, &b],
        &["--budget", "6000", "--out", out.to_str().unwrap()],
    );
    check_shape(&v, &[&a, &c, &b]);
    assert_eq!(v["accepted"], serde_json::json!([true, false, true]), "{v}");
    assert_eq!(v["order"], serde_json::json!([0, 2]), "{v}");
    assert_eq!(v["matched_to"][2], 0);
    assert!(
        v["reasons"][1].as_str().unwrap().contains("declined"),
        "{v}"
    );
    assert_near(&pose_of(&v["transforms"][2]), &truth, &m2, 2.0, 1.0);
    // Every pair is listed, map j in map i's frame, with its own decision; the match that
    // placed map 2 is the one with map 0, and its confidence is map 2's.
    let pairs = v["pairs"].as_array().unwrap();
    let ij: Vec<(u64, u64)> = pairs
        .iter()
        .map(|p| (p["i"].as_u64().unwrap(), p["j"].as_u64().unwrap()))
        .collect();
    assert_eq!(ij, vec![(0, 1), (0, 2), (1, 2)]);
    for p in pairs {
        assert_eq!(p["features"].as_array().unwrap().len(), 6, "{p}");
        assert!(p["evidence"]["overlap_cells"].is_u64(), "{p}");
        assert!(
            p["reason"]
                .as_str()
                .unwrap()
                .starts_with(if p["accepted"] == true {
                    "accepted"
                } else {
                    "declined"
                })
        );
    }
    assert_eq!(pairs[1]["accepted"], true);
    assert_eq!(pairs[1]["confidence"], v["confidence"][2]);
    assert_eq!(pairs[1]["pose"], v["transforms"][2]);
    // The merged map is maps 0 and 2 fused at the reported pose, without map 1.
    let merged = ros::load_map(&out).unwrap();
    let (g0, g2) = (ros::load_map(&a).unwrap(), ros::load_map(&b).unwrap());
    let expected = fuse(&[(&g0, Pose2::IDENTITY), (&g2, pose_of(&v["transforms"][2]))]).unwrap();
    assert!(
        merged == expected.classified(),
        "the merged map is not maps 0 and 2 fused"
    );
}

#[test]
fn bad_arguments_fail_cleanly_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let world = rooms(60, 50, 0.05, 3);
    let a = save(d, "a", &world);
    let b = save(d, "b", &world);
    let listing = || {
        let mut v: Vec<_> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        v.sort();
        v
    };
    let before = listing();
    let bytes = |p: &Path| std::fs::read(p).unwrap();
    let (a_yaml, a_pgm) = (bytes(&a), bytes(&ros::image_path_for(&a)));
    let run = |args: &[&std::ffi::OsStr]| mapmerge().arg("merge").args(args).output().unwrap();

    // Fewer than two maps: a usage error.
    let o = run(&[a.as_os_str()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("at least two maps"), "{}", stderr(&o));
    let o = mapmerge().arg("merge").output().unwrap();
    assert_eq!(o.status.code(), Some(2));

    // A missing file, a malformed YAML: named.
    let missing = d.join("nope.yaml");
    let o = run(&[a.as_os_str(), missing.as_os_str()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("nope.yaml"), "{}", stderr(&o));
    let bad = d.join("bad.yaml");
    std::fs::write(&bad, "image: a.pgm\nresolution: [1, 2\n").unwrap();
    let o = run(&[a.as_os_str(), bad.as_os_str()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("bad.yaml"), "{}", stderr(&o));
    // A map of another resolution is resampled to the first map's, not refused: a's own
    // map at twice the cell size merges at the identity.
    let coarse = d.join("coarse.yaml");
    let a_map = mapmerge::grid::ros::load_map(&a).unwrap();
    mapmerge::grid::ros::save_map(&a_map.resampled(2.0 * a_map.resolution()), &coarse).unwrap();
    let o = run(&[a.as_os_str(), coarse.as_os_str(), "--json".as_ref()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["accepted"][1], true, "{}", v["reasons"][1]);
    let t = &v["transforms"][1];
    let res = a_map.resolution();
    assert!(
        t["x"].as_f64().unwrap().abs() < 2.0 * res && t["y"].as_f64().unwrap().abs() < 2.0 * res,
        "{t}"
    );
    assert!(t["theta"].as_f64().unwrap().abs() < 0.02, "{t}");
    assert!(
        v["confidence"][1].as_f64().unwrap() > 0.5,
        "{}",
        v["confidence"][1]
    );
    std::fs::remove_file(&bad).unwrap();
    std::fs::remove_file(&coarse).unwrap();
    std::fs::remove_file(ros::image_path_for(&coarse)).unwrap();

    // An output that is an input (the YAML, or the image an --out would write) is refused.
    // (b.yml would put its image on b.pgm, an input.)
    for out in [&a, &b, &d.join("./a.yaml"), &d.join("b.yml")] {
        let o = run(&[
            a.as_os_str(),
            b.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ]);
        assert_eq!(o.status.code(), Some(1));
        assert!(
            stderr(&o).contains("is one of the inputs"),
            "{}",
            stderr(&o)
        );
    }
    let o = run(&[
        a.as_os_str(),
        b.as_os_str(),
        "--png".as_ref(),
        ros::image_path_for(&b).as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("b.pgm"), "{}", stderr(&o));
    // Two outputs on one file.
    let same = d.join("x.yaml");
    let o = run(&[
        a.as_os_str(),
        b.as_os_str(),
        "--out".as_ref(),
        same.as_os_str(),
        "--rrd".as_ref(),
        same.as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("both name"), "{}", stderr(&o));

    // An output directory that does not exist.
    let nowhere = d.join("no/such/dir/merged.yaml");
    let o = run(&[
        a.as_os_str(),
        b.as_os_str(),
        "--out".as_ref(),
        nowhere.as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("does not exist"), "{}", stderr(&o));

    // An unknown strategy and a zero budget: usage errors.
    let o = run(&[
        a.as_os_str(),
        b.as_os_str(),
        "--algo".as_ref(),
        "teleport".as_ref(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("teleport"), "{}", stderr(&o));
    let o = run(&[
        a.as_os_str(),
        b.as_os_str(),
        "--budget".as_ref(),
        "0".as_ref(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let o = run(&[
        a.as_os_str(),
        b.as_os_str(),
        "--min-confidence".as_ref(),
        "1.5".as_ref(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("[0, 1]"), "{}", stderr(&o));

    // Nothing was written and the inputs are untouched.
    assert_eq!(listing(), before);
    assert_eq!(bytes(&a), a_yaml);
    assert_eq!(bytes(&ros::image_path_for(&a)), a_pgm);
}

fn real_dir() -> Option<PathBuf> {
    mapmerge::real_data::carpin_dir()
}

#[test]
fn real_map_against_a_moved_copy_of_itself() {
    let Some(d) = real_dir() else { return };
    let r0 = d.join("robot0.yaml");
    let grid = ros::load_map(&r0).unwrap();
    let truth = rotation_about(known_centre(&grid), 30f64.to_radians(), [1.5, -2.0]);
    let copy = moved(&grid, &truth, 0);
    let dir = tempfile::tempdir().unwrap();
    let b = save(dir.path(), "robot0_moved", &copy);
    // Default strategy (coarse-to-fine: deterministic, the seed plays no part). The adaptive
    // walk at budget 2000 found this pose on 12 of 20 seeds (`success_rates_of_the_adaptive_
    // walk`).
    let v = merge_json(&[&r0, &b], &[]);
    check_shape(&v, &[&r0, &b]);
    assert_eq!(v["algorithm"], "coarse-to-fine");
    assert_eq!(v["accepted"], serde_json::json!([true, true]), "{v}");
    assert_near(&pose_of(&v["transforms"][1]), &truth, &copy, 2.0, 1.0);
}

/// Merges `m2` into `m1` with seeds `0..seeds` and the adaptive walk (the default strategy is
/// deterministic: its seed plays no part); prints and returns
/// how many recover `truth` (accepted, within 2 cells and 1° where the centre of `m2`'s known
/// cells lands), and checks that no run accepts a wrong pose.
fn recovered(
    label: &str,
    m1: &Path,
    m2: &BeliefGrid,
    truth: &Pose2,
    budget: u64,
    seeds: u64,
) -> u64 {
    let dir = tempfile::tempdir().unwrap();
    let b = save(dir.path(), "moved", m2);
    let c = known_centre(m2);
    let mut ok = 0;
    for seed in 0..seeds {
        let (seed_arg, budget_arg) = (seed.to_string(), budget.to_string());
        let v = merge_json(
            &[m1, &b],
            &[
                "--algo",
                "adaptive-walk",
                "--seed",
                &seed_arg,
                "--budget",
                &budget_arg,
            ],
        );
        let found = pose_of(&v["transforms"][1]);
        let (p, q) = (found.apply(c), truth.apply(c));
        let cells = (p[0] - q[0]).hypot(p[1] - q[1]) / m2.resolution();
        let degrees = found.rotation_distance(truth).to_degrees();
        let near = cells <= 2.0 && degrees <= 1.0;
        let accepted = v["accepted"][1] == true;
        eprintln!("{label}, seed {seed}: accepted {accepted}, {cells:.2} cells, {degrees:.3}°");
        assert!(
            near || !accepted,
            "{label}, seed {seed}: a wrong pose was accepted"
        );
        ok += u64::from(near && accepted);
    }
    eprintln!("{label}: {ok} of {seeds} seeds recovered");
    ok
}

#[test]
#[ignore = "measurement, 20 seeds × 4 cases × 2 budgets (about 3 minutes in the dev profile): run with --ignored --nocapture"]
fn success_rates_of_the_adaptive_walk() {
    // Measured (adaptive walk, seeds 0..20), recovered of 20 at budget 2000 (the default) and
    // 6000:
    //
    // | case | 2000 | 6000 |
    // | --- | --- | --- |
    // | synthetic 120 × 90, moved copy at 30° | 18 | 20 |
    // | robot0 vs moved copy at 30° | 12 | 19 |
    // | robot0 vs moved copy at 143° | 12 | 19 |
    // | robot0 vs moved copy at 251° | 12 | 18 |
    //
    // Every miss was declined (none fused at a wrong pose).
    let dir = tempfile::tempdir().unwrap();
    let world = rooms(120, 90, 0.05, 7);
    let a = save(dir.path(), "a", &padded(&world, 12));
    let truth = rotation_about(known_centre(&world), 30f64.to_radians(), [0.45, -0.3]);
    let m2 = moved(&world, &truth, 9);
    let real = real_dir();
    for budget in [2000, 6000] {
        let label = format!("synthetic 30°, budget {budget}");
        let n = recovered(&label, &a, &m2, &truth, budget, 20);
        assert!(n >= 15, "{label}: {n}");
        let Some(d) = &real else { continue };
        let r0 = d.join("robot0.yaml");
        let grid = ros::load_map(&r0).unwrap();
        for (deg, shift) in [
            (30.0, [1.5, -2.0]),
            (143.0, [-2.0, 1.0]),
            (251.0, [1.5, -2.0]),
        ] {
            let truth = rotation_about(known_centre(&grid), f64::to_radians(deg), shift);
            let label = format!("robot0 {deg}°, budget {budget}");
            let n = recovered(&label, &r0, &moved(&grid, &truth, 0), &truth, budget, 20);
            assert!(n >= 10, "{label}: {n}");
        }
    }
}

/// Three strips of one floor, each overlapping the next: the third shares nothing with the
/// first, so it is placed through the second, and its confidence is the product of the two
/// matches' along that chain (and its reason names the map it went through).
#[test]
fn a_map_placed_through_another_has_its_chain_confidence() {
    let dir = tempfile::tempdir().unwrap();
    let world = rooms(200, 80, 0.05, 31);
    let strip = |i0, i1| keep_window(&world, i0, 0, i1, 80);
    let t1 = rotation_about(known_centre(&world), 30f64.to_radians(), [0.4, -0.3]);
    let t2 = rotation_about(known_centre(&world), -70f64.to_radians(), [-0.2, 0.5]);
    let (m1, m2) = (
        moved(&strip(45, 165), &t1, 0),
        moved(&strip(115, 200), &t2, 0),
    );
    let a = save(dir.path(), "a", &strip(0, 110));
    let b = save(dir.path(), "b", &m1);
    let c = save(dir.path(), "c", &m2);
    let v = merge_json(&[&a, &b, &c], &[]);
    check_shape(&v, &[&a, &b, &c]);
    assert_eq!(v["accepted"], serde_json::json!([true, true, true]), "{v}");
    assert_eq!(v["matched_to"], serde_json::json!([null, 0, 1]), "{v}");
    assert_near(&pose_of(&v["transforms"][1]), &t1, &m1, 2.0, 1.0);
    assert_near(&pose_of(&v["transforms"][2]), &t2, &m2, 2.0, 1.0);
    let pairs = v["pairs"].as_array().unwrap();
    assert_eq!(
        pairs[1]["accepted"], false,
        "maps 0 and 2 share nothing: {}",
        pairs[1]
    );
    let (c01, c12) = (
        pairs[0]["confidence"].as_f64().unwrap(),
        pairs[2]["confidence"].as_f64().unwrap(),
    );
    let c2 = v["confidence"][2].as_f64().unwrap();
    assert!((c2 - c01 * c12).abs() < 1e-12, "{c2} against {c01} × {c12}");
    let reason = v["reasons"][2].as_str().unwrap();
    assert!(
        reason.contains("through map 1: chain confidence"),
        "{reason}"
    );
}
