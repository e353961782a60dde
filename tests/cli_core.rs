//! `mapmerge info` and `mapmerge psi` as a user calls them: exit codes, JSON, errors.

use std::path::{Path, PathBuf};
use std::process::Command;

fn mapmerge() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mapmerge"))
}

fn real_dir() -> Option<PathBuf> {
    mapmerge::real_data::carpin_dir()
}

/// Writes a small trinary map (PGM + YAML) and returns the YAML path.
fn write_map(dir: &Path, name: &str, rows: &[&str]) -> PathBuf {
    let h = rows.len();
    let w = rows[0].len();
    let mut pgm = format!("P5\n{w} {h}\n255\n").into_bytes();
    for r in rows {
        pgm.extend(r.bytes().map(|c| match c {
            b'#' => 0u8,
            b'.' => 254,
            _ => 205,
        }));
    }
    std::fs::write(dir.join(format!("{name}.pgm")), pgm).unwrap();
    let yaml = dir.join(format!("{name}.yaml"));
    std::fs::write(
        &yaml,
        format!(
            "image: {name}.pgm\nresolution: 0.1\norigin: [1.0, -2.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
        ),
    )
    .unwrap();
    yaml
}

#[test]
fn info_prints_sizes_and_counts() {
    let dir = tempfile::tempdir().unwrap();
    let yaml = write_map(dir.path(), "m", &["##..", "#..?", "????"]);
    let out = mapmerge()
        .arg("info")
        .arg(&yaml)
        .arg("--json")
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["width"], 4);
    assert_eq!(v["height"], 3);
    assert_eq!(v["resolution"], 0.1);
    assert_eq!(v["origin"], serde_json::json!([1.0, -2.0]));
    assert_eq!(
        (
            v["free"].clone(),
            v["occupied"].clone(),
            v["unknown"].clone()
        ),
        (4.into(), 3.into(), 5.into())
    );
    let text = mapmerge().arg("info").arg(&yaml).output().unwrap();
    assert!(text.status.success());
    assert!(String::from_utf8_lossy(&text.stdout).contains("4 × 3 cells"));
}

#[test]
fn info_of_the_real_maps() {
    let Some(d) = real_dir() else { return };
    let out = mapmerge()
        .arg("info")
        .arg(d.join("robot0.yaml"))
        .arg("--json")
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (v["width"].as_u64(), v["height"].as_u64()),
        (Some(450), Some(300))
    );
    let total = v["free"].as_u64().unwrap()
        + v["occupied"].as_u64().unwrap()
        + v["unknown"].as_u64().unwrap();
    assert_eq!(total, 450 * 300);
}

#[test]
fn psi_of_a_map_with_itself_is_zero_and_grows_when_moved() {
    let dir = tempfile::tempdir().unwrap();
    let a = write_map(
        dir.path(),
        "a",
        &["#######", "#.....#", "#..#..#", "#.....#", "#######"],
    );
    let run = |extra: &[&str]| {
        let out = mapmerge()
            .arg("psi")
            .arg(&a)
            .arg(&a)
            .args(extra)
            .arg("--json")
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    let same = run(&[]);
    assert_eq!(same["reference"]["psi"], 0.0);
    assert_eq!(same["fast"]["psi"], 0.0);
    assert_eq!(same["reference"]["omega"], 1.0);
    let moved = run(&["--x", "-0.1", "--theta", "0.3", "--distance", "manhattan"]);
    assert!(moved["reference"]["psi"].as_f64().unwrap() > 0.1);
    assert!(moved["fast"]["psi"].as_f64().unwrap() > 0.1);
    assert_eq!(moved["distance"], "manhattan");
}

#[test]
fn bad_input_names_the_file_and_fails() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.yaml");
    let out = mapmerge().arg("info").arg(&missing).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("nope.yaml"));
    let bad = dir.path().join("bad.yaml");
    std::fs::write(&bad, "image: x.pgm\nresolution: -1\norigin: [0,0,0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    let out = mapmerge().arg("psi").arg(&bad).arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.yaml") && err.contains("resolution"),
        "{err}"
    );
    // Usage errors are clap's: exit code 2.
    let out = mapmerge().arg("psi").arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = mapmerge().arg("--help").output().unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("psi"));
}

#[test]
fn bench_refuses_bad_objective_options_without_a_panic() {
    for args in [
        ["bench", "--free-weight", "-1"],
        ["bench", "--free-weight", "nan"],
        ["bench", "--unknown-cap", "x"],
    ] {
        let out = mapmerge().args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("expected"), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}
