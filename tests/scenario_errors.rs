//! Bad scenario files: each is refused with an error that names the file and the key (and, for
//! a world file, the world file and its key), by the library and by `mapmerge simulate`.

use mapmerge::scenario::Scenario;
use std::path::Path;

const GOOD: &str = r#"
world = "arena10"
duration_s = 10.0
[[robots]]
name = "a"
type = "papa"
start = "left"
"#;

fn err(text: &str) -> String {
    match Scenario::from_toml_str(
        text,
        "scenarios/x.toml",
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .as_path(),
    ) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn assert_err(text: &str, needles: &[&str]) {
    let e = err(text);
    assert!(e.starts_with("scenarios/x.toml"), "{e}");
    for n in needles {
        assert!(e.contains(n), "`{n}` not in: {e}");
    }
}

#[test]
fn good_scenario_is_accepted() {
    Scenario::from_toml_str(GOOD, "x", Path::new(".")).unwrap();
}

#[test]
fn bad_unknown_world() {
    assert_err(&GOOD.replace("arena10", "atlantis"), &["world", "atlantis"]);
}

#[test]
fn bad_unknown_world_file() {
    assert_err(
        &GOOD.replace("\"arena10\"", "\"nowhere/w.toml\""),
        &["world", "does not exist"],
    );
}

#[test]
fn bad_unknown_top_level_key() {
    assert_err(&format!("sead = 3\n{GOOD}"), &["sead"]);
}

#[test]
fn bad_unknown_robot_key() {
    assert_err(&format!("{GOOD}colour = \"red\"\n"), &["colour"]);
}

#[test]
fn bad_unknown_sensor_key() {
    assert_err(
        &format!("{GOOD}[robots.sensors.laser]\nbeems = 3\n"),
        &["robots[0].sensors", "beems"],
    );
}

#[test]
fn bad_start_inside_a_wall() {
    assert_err(
        &GOOD.replace("start = \"left\"", "start = { x = 5.0, y = 1.0 }"),
        &["robots[0].start", "(5, 1)", "inside a wall"],
    );
}

#[test]
fn bad_start_outside_the_arena() {
    assert_err(
        &GOOD.replace("start = \"left\"", "start = { x = 12.0, y = 1.0 }"),
        &["robots[0].start", "outside the arena"],
    );
}

#[test]
fn bad_unknown_named_start() {
    assert_err(
        &GOOD.replace("\"left\"", "\"middle\""),
        &["robots[0].start", "middle", "left"],
    );
}

#[test]
fn bad_negative_noise() {
    assert_err(
        &format!("{GOOD}[sensors.odometry]\ntrans_noise = -0.1\n"),
        &["sensors.odometry.trans_noise", "-0.1"],
    );
    assert_err(
        &format!("{GOOD}[robots.sensors.laser]\nrange_noise_m = -1.0\n"),
        &["robots[0].sensors.laser.range_noise_m"],
    );
}

#[test]
fn bad_zero_beams() {
    assert_err(
        &format!("{GOOD}[sensors.laser]\nbeams = 0\n"),
        &["sensors.laser.beams"],
    );
}

#[test]
fn bad_rates() {
    assert_err(&format!("physics_hz = 0.0\n{GOOD}"), &["physics_hz"]);
    assert_err(&format!("laser_hz = -10.0\n{GOOD}"), &["laser_hz"]);
    assert_err(
        &format!("laser_hz = 100.0\n{GOOD}"),
        &["laser_hz", "physics_hz"],
    );
    assert_err(
        &GOOD.replace("duration_s = 10.0", "duration_s = 0.0"),
        &["duration_s"],
    );
}

#[test]
fn bad_probability() {
    assert_err(
        &format!("{GOOD}[sensors.laser]\nspurious_prob = 1.5\n"),
        &["sensors.laser.spurious_prob"],
    );
}

#[test]
fn bad_duplicate_robot_names() {
    let two = format!("{GOOD}[[robots]]\nname = \"a\"\ntype = \"mama\"\nstart = \"right\"\n");
    assert_err(&two, &["robots[1].name", "twice"]);
}

#[test]
fn bad_robots_too_close() {
    let two = format!(
        "{GOOD}[[robots]]\nname = \"b\"\ntype = \"mama\"\nstart = {{ x = 2.6, y = 5.6 }}\n"
    );
    assert_err(&two, &["robots[1].start", "too close"]);
}

#[test]
fn bad_robot_type() {
    assert_err(&GOOD.replace("\"papa\"", "\"goose\""), &["goose"]);
}

#[test]
fn bad_region() {
    assert_err(
        &format!("{GOOD}region = {{ min = [5.0, 0.0], max = [1.0, 10.0] }}\n"),
        &["robots[0].region"],
    );
}

#[test]
fn bad_mapping() {
    assert_err(
        &format!("{GOOD}[mapping]\nresolution_m = 0.0\n"),
        &["mapping.resolution_m"],
    );
    assert_err(
        &format!("{GOOD}[mapping]\nfree_delta = 300\n"),
        &["mapping.free_delta"],
    );
}

#[test]
fn bad_waypoints() {
    assert_err(
        &format!(
            "{GOOD}[robots.controller]\nkind = \"waypoints\"\npoints = [[1.0, 1.0], [20.0, 3.0]]\n"
        ),
        &["robots[0].controller.points[1]", "outside"],
    );
    assert_err(
        &format!("{GOOD}[robots.controller]\nkind = \"explore\"\nmax_sped_mps = 1.0\n"),
        &["max_sped_mps"],
    );
}

#[test]
fn bad_merge_and_expect_sections() {
    assert_err(
        &format!("{GOOD}[merge]\nalgorithm = \"x\"\n"),
        &["algorithm"],
    );
    assert_err(
        &format!("{GOOD}[expect]\nmax_translation_error_m = -1.0\n"),
        &["expect.max_translation_error_m"],
    );
    assert_err(
        &format!("{GOOD}[merge]\nalgo = \"hill_climb\"\n"),
        &["algo", "hill_climb", "hill-climb"],
    );
    assert_err(
        &format!("{GOOD}[merge]\ntime_limit_s = 0.0\n"),
        &["merge.time_limit_s"],
    );
    assert_err(
        &format!("{GOOD}[merge]\nexact_min_confidence = 1.5\n"),
        &["merge.exact_min_confidence"],
    );
    let ok = format!(
        "{GOOD}[merge]\nalgo = \"hill-climb\"\nbudget = 5000\nseed = 9\nexact_min_confidence = 0.0\n[expect]\nmax_translation_error_m = 0.3\nmax_rotation_error_deg = 3.0\ndeclined = false\n"
    );
    let s = Scenario::from_toml_str(&ok, "x", Path::new(".")).unwrap();
    assert_eq!(
        s.merge.unwrap().algo,
        Some(mapmerge::search::Algorithm::HillClimb)
    );
    assert_eq!(s.expect.unwrap().max_rotation_error_deg, Some(3.0));
    let merge = Scenario::from_toml_str(&ok, "x", Path::new("."))
        .unwrap()
        .merge;
    assert_eq!(merge.unwrap().exact_min_confidence, Some(0.0));
}

#[test]
fn bad_world_file_reports_world_key() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("w.toml"),
        "name = \"w\"\n[arena]\nwidth = -4.0\nheight = 4.0\n",
    )
    .unwrap();
    let e = Scenario::from_toml_str(
        "world = \"w.toml\"\n[[robots]]\nname = \"a\"\ntype = \"papa\"\nstart = { x = 1.0, y = 1.0 }\n",
        "scenarios/x.toml",
        dir.path(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("scenarios/x.toml") && e.contains("w.toml") && e.contains("arena.width"),
        "{e}"
    );
}

#[test]
fn simulate_cli_reports_bad_scenarios() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("bad.toml");
    std::fs::write(&scenario, GOOD.replace("arena10", "atlantis")).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mapmerge"))
        .args(["simulate"])
        .arg(&scenario)
        .arg("--out")
        .arg(dir.path().join("o"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let msg = String::from_utf8_lossy(&out.stderr);
    assert!(
        msg.contains("bad.toml") && msg.contains("world") && msg.contains("atlantis"),
        "{msg}"
    );
}
