//! `mapmerge scale` as a user calls it: a small run writes its table, CSV and plot, every
//! synthetic pair merged right and accepted on each thread count, the padded pair included;
//! bad arguments fail with a message and write nothing.

use std::process::Command;

fn mapmerge() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mapmerge"))
}

#[test]
fn a_small_scale_run_writes_its_table_csv_and_plot() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("scale");
    let o = mapmerge()
        .args([
            "scale",
            "--sides",
            "100,200",
            "--threads",
            "1,2",
            "--runs",
            "1",
        ])
        .args(["--exact-max-side", "100", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let table = String::from_utf8_lossy(&o.stdout);
    for f in ["scale.md", "scale.csv", "scale.png"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let csv = std::fs::read_to_string(out.join("scale.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    // 2 sides × 2 thread counts with the default merge, the exact search on side 100 on both,
    // the padded largest side on both.
    assert_eq!(rows.len(), 2 * 2 + 2 + 2, "{csv}");
    for r in &rows {
        let (cells, degrees): (f64, f64) = (r[8].parse().unwrap(), r[9].parse().unwrap());
        assert!(cells < 1.0 && degrees < 0.5 && r[10] == "true", "{r:?}");
        assert!(r[6].parse::<f64>().unwrap() > 0.0, "{r:?}");
    }
    let padded: Vec<_> = rows.iter().filter(|r| r[0] == "padded").collect();
    let plain: Vec<_> = rows
        .iter()
        .filter(|r| r[0] == "synthetic" && r[1] == "200")
        .collect();
    assert_eq!(padded[0][2], plain[0][2], "the same known cells");
    assert!(padded[0][3].parse::<usize>().unwrap() > 2 * plain[0][3].parse::<usize>().unwrap());
    assert!(table.contains("time ∝ known cells^"), "{table}");
}

#[test]
fn bad_scale_arguments_fail_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("scale");
    for args in [
        vec!["--sides", "10"],
        vec!["--threads", "0"],
        vec!["--runs", "0"],
        vec!["--sides", "abc"],
    ] {
        let o = mapmerge()
            .arg("scale")
            .args(&args)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(!o.status.success(), "{args:?}");
        assert!(!String::from_utf8_lossy(&o.stderr).is_empty(), "{args:?}");
        assert!(!out.exists(), "{args:?}");
    }
    let missing = dir.path().join("no-such-case");
    let o = mapmerge()
        .args(["scale", "--sides", "100", "--threads", "1", "--runs", "1"])
        .arg(&missing)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && stderr.contains("no-such-case"),
        "{stderr}"
    );
}
