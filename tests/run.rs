//! `mapmerge run` end to end, as a user calls it: the built-in default scenario meets its
//! bounds with the default strategy and leaves its maps, pictures and recording in
//! `mapmerge-out/default/`, the scenario without overlap is declined, `--no-output` writes
//! nothing, and bad arguments fail cleanly.

use std::path::Path;
use std::process::Command;

fn mapmerge() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mapmerge"))
}

fn scenario(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name)
}

#[test]
fn default_run_meets_the_papers_case_bounds_and_writes_everything() {
    // `mapmerge run` with no flags, as a user first calls it, in an empty folder.
    let dir = tempfile::tempdir().unwrap();
    let r = mapmerge()
        .args(["run", "--quiet", "--check"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = String::from_utf8_lossy(&r.stdout);
    let out = dir.path().join("mapmerge-out").join("default");
    let rrd = out.join("run.rrd");
    assert!(text.contains("| map | accepted |"), "{text}");
    assert!(text.contains("in mapmerge-out/default/"), "{text}");
    assert!(
        text.contains("`rerun mapmerge-out/default/run.rrd`"),
        "{text}"
    );
    // report.json holds what `--json` prints.
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(v["algorithm"], "coarse-to-fine");
    assert_eq!(v["recording"], "mapmerge-out/default/run.rrd");
    let maps = v["maps"].as_array().unwrap();
    assert_eq!(maps.len(), 2);
    let m = &maps[1];
    assert_eq!(m["accepted"], true);
    assert!(m["error"]["translation_m"].as_f64().unwrap() < 0.15, "{m}");
    assert!(m["error"]["rotation_deg"].as_f64().unwrap() < 2.0, "{m}");
    // The maps agree at the truth (what the scoring reports beside ψ at the truth), and the
    // merge found a pose at least as good as the truth for ψ.
    let omega_true = m["omega_true"].as_f64().unwrap();
    assert!((0.9..=1.0).contains(&omega_true), "{m}");
    assert!(
        m["psi_found"].as_f64().unwrap() <= m["psi_true"].as_f64().unwrap(),
        "{m}"
    );
    assert_eq!(v["expectation"]["met"], true);
    for f in [
        "robot0.png",
        "robot1.png",
        "robot0.yaml",
        "merged.yaml",
        "merged.png",
        "overlay.png",
        "merged_over_truth.png",
        "arena.png",
        "truth.json",
        "report.json",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // The pictures are large enough to read; the ROS map images stay one pixel per cell.
    for f in ["arena.png", "overlay.png", "merged.png"] {
        let (w, h) = image::image_dimensions(out.join(f)).unwrap();
        assert!(w.max(h) >= 800, "{f}: {w} × {h}");
    }
    let map0: serde_yaml_ng::Value =
        serde_yaml_ng::from_str(&std::fs::read_to_string(out.join("robot0.yaml")).unwrap())
            .unwrap();
    let pgm = out.join(map0["image"].as_str().unwrap());
    let grid = mapmerge::grid::ros::load_map(&out.join("robot0.yaml")).unwrap();
    assert_eq!(
        image::image_dimensions(&pgm).unwrap(),
        (grid.width() as u32, grid.height() as u32)
    );
    assert!(rrd.is_file());
    assert!(!out.join("run.rrd.partial").exists());
    match Command::new("rerun")
        .args(["rrd", "verify"])
        .arg(&rrd)
        .output()
    {
        Ok(o) => {
            let said = format!(
                "{}{}",
                String::from_utf8_lossy(&o.stdout),
                String::from_utf8_lossy(&o.stderr)
            );
            assert!(
                o.status.success() && said.contains("1 file verified without error"),
                "{said}"
            );
        }
        Err(_) => eprintln!("skipping `rerun rrd verify`: the rerun CLI is not installed"),
    }
}

#[test]
fn maps_that_share_nothing_are_declined() {
    let dir = tempfile::tempdir().unwrap();
    let r = mapmerge()
        .args(["run", "--json", "--quiet", "--check", "--no-output"])
        .arg(scenario("split_pair.toml"))
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(v["maps"][1]["accepted"], false);
    assert!(
        v["maps"][1]["reason"]
            .as_str()
            .unwrap()
            .contains("declined")
    );
    assert_eq!(v["expectation"]["declined"], true);
    assert_eq!(v["expectation"]["met"], true);
    // `--no-output` writes nothing.
    assert_eq!(v["out"], serde_json::Value::Null);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn bad_arguments_fail_cleanly() {
    let r = mapmerge()
        .args(["run", "--algo", "teleport"])
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(2));
    let r = mapmerge()
        .args(["run", "--no-output", "--out", "x"])
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(2));
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.toml");
    let r = mapmerge()
        .arg("run")
        .arg(&missing)
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&r.stderr).contains("nope.toml"));
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "a file was left"
    );
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "world = \"arena10\"\nsede = 3\n[[robots]]\nname = \"a\"\ntype = \"papa\"\nstart = \"left\"\n").unwrap();
    let r = mapmerge()
        .args(["run", "--no-output"])
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(1));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("bad.toml") && err.contains("sede"), "{err}");
}
