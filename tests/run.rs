//! `mapmerge run` end to end, as a user calls it: the built-in default scenario meets its
//! bounds with the default strategy, the scenario without overlap is declined, the command
//! writes what it says, and bad arguments fail cleanly.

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
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let rrd = dir.path().join("run.rrd");
    let r = mapmerge()
        .args(["run", "--json", "--quiet", "--check", "--out"])
        .arg(&out)
        .arg("--rrd")
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(v["algorithm"], "coarse-to-fine");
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
        "truth.json",
        "report.json",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    assert!(rrd.is_file());
    assert!(!dir.path().join("run.rrd.partial").exists());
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
    let r = mapmerge()
        .args(["run", "--json", "--quiet", "--check"])
        .arg(scenario("split_pair.toml"))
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
}

#[test]
fn bad_arguments_fail_cleanly() {
    let r = mapmerge()
        .args(["run", "--algo", "teleport"])
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(2));
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.toml");
    let r = mapmerge().arg("run").arg(&missing).output().unwrap();
    assert_eq!(r.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&r.stderr).contains("nope.toml"));
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "world = \"arena10\"\nsede = 3\n[[robots]]\nname = \"a\"\ntype = \"papa\"\nstart = \"left\"\n").unwrap();
    let r = mapmerge().arg("run").arg(&bad).output().unwrap();
    assert_eq!(r.status.code(), Some(1));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("bad.toml") && err.contains("sede"), "{err}");
}
