//! `mapmerge sweep` as a user calls it: a small sweep of generated arenas writes its rows,
//! summary and plot; at the strict operating point (`--min-confidence 0.95`) it accepts no map
//! at a wrong pose, at the default at most the one its rate predicts; a resumed sweep skips
//! finished runs;
//! two shards collected give the rows of the whole sweep; a run replayed with `mapmerge run`
//! finds the pose its row records; bad arguments fail naming the option.

use std::path::Path;
use std::process::Command;

fn mapmerge() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mapmerge"))
}

fn sweep(out: &Path, extra: &[&str]) -> String {
    let o = mapmerge()
        .args([
            "sweep",
            "--seed",
            "7100",
            "--duration",
            "240",
            "--quiet",
            "--out",
        ])
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The data rows of a sweep's rows.csv, without the wall times (which differ between runs).
fn rows_without_times(dir: &Path) -> Vec<String> {
    let csv = std::fs::read_to_string(dir.join("rows.csv")).unwrap();
    csv.lines()
        .skip(1)
        .map(|l| l.rsplitn(3, ',').nth(2).unwrap().to_string())
        .collect()
}

/// The small sweep's runs: 9 arenas, 3 of each style; 2, 3 and 2 robots.
const SMALL: [&str; 6] = [
    "--arenas",
    "3",
    "--style",
    "yellow,orange,red",
    "--robots",
    "2..3",
];

#[test]
fn a_small_sweep_at_confidence_095_accepts_no_wrong_match() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("strict");
    let printed = sweep(&out, &[&SMALL[..], &["--min-confidence", "0.95"]].concat());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let count = |key: &str| summary["all"][key]["count"].as_u64().unwrap();
    assert_eq!(summary["all"]["success"]["of"], 12, "{summary}");
    // Of the 1197 maps of docs/results.md's held-out sweep, 4 are wrongly accepted at 0.95
    // (0.3 %): none of these 12 is.
    assert_eq!(
        count("wrong_accept"),
        0,
        "wrong accepts: {}",
        summary["misses"]
    );
    assert!(
        count("success") >= 6,
        "few maps merged: {}",
        summary["misses"]
    );
    // Every accepted map's (chain) confidence reaches the threshold, and the runs' scenarios
    // carry it, so that a replay merges as the sweep did.
    let csv = std::fs::read_to_string(out.join("rows.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (accepted, confidence) = (col("accepted"), col("confidence"));
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        if f[accepted] == "true" {
            assert!(f[confidence].parse::<f64>().unwrap() >= 0.95, "{line}");
        }
    }
    let scenario_file = out.join("runs").join("yellow-7102").join("scenario.toml");
    let scenario = std::fs::read_to_string(&scenario_file).unwrap();
    assert!(
        scenario.contains("[merge.acceptance]\nmin_confidence = 0.95"),
        "{scenario}"
    );
    // Replayed alone, the map the default accepts at a wrong pose (confidence 0.76) is
    // declined, naming the threshold.
    let o = mapmerge()
        .arg("run")
        .arg(&scenario_file)
        .args(["--no-output", "--json", "--quiet"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let map = &report["maps"][1];
    assert_eq!(map["accepted"], false, "{map}");
    assert!(map["reason"].as_str().unwrap().contains("< 0.95"), "{map}");
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("min confidence 0.95"), "{md}");
    assert!(printed.contains("wrong accepts: 0/12"), "{printed}");
}

#[test]
fn a_small_sweep_merges_resumes_shards_and_replays() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full");
    let args = SMALL;
    let printed = sweep(&full, &args);
    for f in [
        "sweep.json",
        "rows.csv",
        "summary.md",
        "summary.json",
        "success-vs-overlap.png",
    ] {
        assert!(full.join(f).is_file(), "{f} missing");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(full.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["runs"], 9, "{summary}");
    assert_eq!(summary["failed_runs"], 0, "{}", summary["failures"]);
    let maps = summary["all"]["success"]["of"].as_u64().unwrap();
    // 2, 3, 2 robots per style: 1 + 2 + 1 maps.
    assert_eq!(maps, 12);
    let count = |key: &str| summary["all"][key]["count"].as_u64().unwrap();
    assert_eq!(
        count("success") + count("wrong_accept") + count("declined"),
        maps,
        "{summary}"
    );
    assert!(
        count("success") >= 6,
        "few maps merged: {}",
        summary["misses"]
    );
    // The default accepts a wrong pose for one map in twenty on generated arenas (5.0 %, the
    // 600-arena held-out sweep of docs/results.md); of these 12 maps it accepts one
    // (yellow-7102: the maps share a strip of corridor, 6 % of a map, and the merge slides
    // it along; confidence 0.76). More means the merge got worse.
    assert!(
        count("wrong_accept") <= 1,
        "wrong accepts: {}",
        summary["misses"]
    );
    assert!(
        printed.contains("9 runs (0 skipped as done, 9 run, 0 failed)"),
        "{printed}"
    );

    // Started again: every run is done, nothing runs, the same rows.
    let again = sweep(&full, &args);
    assert!(
        again.contains("9 runs (9 skipped as done, 0 run"),
        "{again}"
    );
    let rows = rows_without_times(&full);
    assert_eq!(rows.len(), 12);
    assert_eq!(rows_without_times(&full), rows);

    // Two shards in two folders, collected: the whole sweep's rows.
    let (a, b, joined) = (
        dir.path().join("a"),
        dir.path().join("b"),
        dir.path().join("j"),
    );
    let shard0 = sweep(&a, &[&args[..], &["--shard", "0/2"]].concat());
    assert!(shard0.starts_with("5 runs"), "{shard0}");
    sweep(&b, &[&args[..], &["--shard", "1/2"]].concat());
    let o = mapmerge()
        .args(["sweep", "--collect"])
        .args([&a, &b])
        .arg("--out")
        .arg(&joined)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(rows_without_times(&joined), rows);

    // A run replayed alone finds the pose its row records.
    let line = std::fs::read_to_string(full.join("rows.csv")).unwrap();
    let first: Vec<&str> = line.lines().nth(1).unwrap().split(',').collect();
    let replay = dir.path().join("replay");
    let o = mapmerge()
        .arg("run")
        .arg(full.join("runs").join(first[0]).join("scenario.toml"))
        .arg("--out")
        .arg(&replay)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(replay.join("run.rrd").is_file());
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(replay.join("report.json")).unwrap())
            .unwrap();
    let found = &report["maps"][1]["found"];
    let x: f64 = first[7].parse().unwrap();
    assert!(
        (found["x"].as_f64().unwrap() - x).abs() < 1e-3,
        "{found} vs {x}"
    );

    // A folder of another sweep is refused, not mixed.
    let o = mapmerge()
        .args(["sweep", "--arenas", "2", "--seed", "1", "--quiet", "--out"])
        .arg(&full)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("other settings"),
        "{err}"
    );
}

#[test]
fn bad_arguments_fail_naming_the_option_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    for (args, key) in [
        (&["--shard", "2/2"][..], "--shard"),
        (&["--shard", "x"][..], "--shard"),
        (&["--robots", "1..3"][..], "--robots"),
        (&["--style", "purple"][..], "--style"),
        (&["--arenas", "0"][..], "--arenas"),
        (&["--duration", "-5"][..], "--duration"),
        (&["--min-confidence", "1.5"][..], "--min-confidence"),
    ] {
        let out = dir.path().join("s");
        let o = mapmerge()
            .args(["sweep", "--quiet", "--out"])
            .arg(&out)
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(key), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
    let o = mapmerge()
        .args(["sweep", "--collect"])
        .arg(dir.path().join("missing"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("sweep.json"), "{err}");
}
