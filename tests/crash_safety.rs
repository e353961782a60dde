//! Crash-safe outputs: `mapmerge merge --out` and `mapmerge run --out` killed (SIGKILL) at
//! random moments leave each output file either as it was before or as the complete new one,
//! never a partial file, and never touch an input. Files are written to a temporary file in the same folder and
//! renamed over the output ([`mapmerge::io::write_atomically`]); a kill can leave that hidden
//! temporary file (`.mapmerge-*.tmp`) behind, never a partial output.

use mapmerge::grid::ros;
use mapmerge::synthetic::{keep_window, rooms};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// Kills of the merge tried.
const KILLS: usize = 40;

fn merge_command(a: &Path, b: &Path, out: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mapmerge"));
    c.arg("merge")
        .arg(a)
        .arg(b)
        .arg("--out")
        .arg(out)
        .arg("--png")
        .arg(out.with_extension("png"));
    c.stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
    c
}

/// The bytes of each output file (`merged.yaml`, `.pgm`, `.png`), `None` where missing.
fn outputs(dir: &Path) -> Vec<Option<Vec<u8>>> {
    ["merged.yaml", "merged.pgm", "merged.png"]
        .iter()
        .map(|n| std::fs::read(dir.join(n)).ok())
        .collect()
}

#[test]
fn a_merge_killed_at_any_moment_leaves_old_or_complete_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let world = rooms(260, 200, 0.05, 9);
    let (a, b) = (d.join("a.yaml"), d.join("b.yaml"));
    ros::save_map(&keep_window(&world, 0, 0, 180, 200), &a).unwrap();
    ros::save_map(&keep_window(&world, 70, 0, 190, 200), &b).unwrap();
    let inputs: Vec<Vec<u8>> = [&a, &ros::image_path_for(&a), &b, &ros::image_path_for(&b)]
        .iter()
        .map(|p| std::fs::read(p).unwrap())
        .collect();
    // The complete new outputs, and the old ones (a merge of `a` with itself), each in a
    // folder of its own.
    let make = |name: &str, second: &Path| -> (PathBuf, Vec<Option<Vec<u8>>>, f64) {
        let folder = d.join(name);
        std::fs::create_dir(&folder).unwrap();
        let t0 = Instant::now();
        let status = merge_command(&a, second, &folder.join("merged.yaml"))
            .status()
            .unwrap();
        assert!(status.success());
        (folder.clone(), outputs(&folder), t0.elapsed().as_secs_f64())
    };
    let (_, new, took) = make("new", &b);
    let (_, old, _) = make("old", &a);
    assert!(new.iter().chain(&old).all(Option::is_some));
    assert_ne!(new, old);
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let (mut kept_old, mut got_new, mut mixed, mut split_map) = (0, 0, 0, 0);
    for k in 0..KILLS {
        let out = d.join(format!("run{k}"));
        std::fs::create_dir(&out).unwrap();
        for (name, bytes) in ["merged.yaml", "merged.pgm", "merged.png"].iter().zip(&old) {
            std::fs::write(out.join(name), bytes.as_ref().unwrap()).unwrap();
        }
        let mut child = merge_command(&a, &b, &out.join("merged.yaml"))
            .spawn()
            .unwrap();
        // Over the whole run and a little past it, the later moments (writing) more often.
        let at = took * 1.1 * rng.random::<f64>().sqrt();
        std::thread::sleep(Duration::from_secs_f64(at));
        let _ = child.kill();
        child.wait().unwrap();
        let now = outputs(&out);
        for (i, file) in now.iter().enumerate() {
            assert!(
                file == &old[i] || file == &new[i],
                "kill {k} at {at:.3} s: output {i} is neither the old nor the new file"
            );
        }
        match (now == old, now == new) {
            (true, _) => kept_old += 1,
            (_, true) => got_new += 1,
            _ => mixed += 1,
        }
        // The map's YAML and image are renamed one right after the other: a pair of one old
        // and one new file is possible only between the two renames.
        if (now[0] == old[0]) != (now[1] == old[1]) {
            split_map += 1;
        }
        // Nothing but the outputs, hidden temporary files and the outputs' lock files.
        for entry in std::fs::read_dir(&out).unwrap() {
            let name = entry.unwrap().file_name().to_string_lossy().into_owned();
            assert!(
                name.starts_with("merged.")
                    || (name.starts_with(".mapmerge-") && name.ends_with(".tmp"))
                    || (name.starts_with(".merged.") && name.ends_with(".mapmerge.lock")),
                "kill {k}: unexpected file {name}"
            );
        }
    }
    // The inputs are untouched.
    for (p, bytes) in [&a, &ros::image_path_for(&a), &b, &ros::image_path_for(&b)]
        .iter()
        .zip(&inputs)
    {
        assert_eq!(&std::fs::read(p).unwrap(), bytes, "{}", p.display());
    }
    eprintln!(
        "{KILLS} kills: {kept_old} left the old outputs, {got_new} the new ones, {mixed} some of \
         each ({split_map} the map's YAML and image of different runs)"
    );
    assert!(
        kept_old > 0,
        "no kill landed before the outputs were written"
    );
}

/// Kills of the end-to-end run tried.
const RUN_KILLS: usize = 16;

/// `mapmerge run SCENARIO --out DIR --quiet`, its output discarded.
fn run_command(scenario: &Path, out: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mapmerge"));
    c.arg("run")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
    c
}

/// `mapmerge run --out DIR` killed at random moments over its run, into a folder holding an
/// older version of every file it writes: each file is the older one or the complete new one
/// (the bytes of a complete run's; `report.json` apart from its wall times and the folder it
/// names; `run.rrd` renamed
/// into place only when finished, checked by `rerun rrd verify` where the CLI is installed),
/// and the lock a killed run leaves does not refuse the next run.
#[test]
fn a_run_killed_at_any_moment_leaves_old_or_complete_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml");
    let reference = d.join("reference");
    let t0 = Instant::now();
    assert!(
        run_command(&scenario, &reference)
            .status()
            .unwrap()
            .success()
    );
    let took = t0.elapsed().as_secs_f64();
    let mut names: Vec<String> = std::fs::read_dir(&reference)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !n.starts_with('.'))
        .collect();
    names.sort();
    assert!(names.len() > 10, "{names:?}");
    let untimed = |bytes: &[u8]| -> serde_json::Value {
        let mut v: serde_json::Value = serde_json::from_slice(bytes).unwrap();
        let o = v.as_object_mut().unwrap();
        for key in ["times", "out", "recording"] {
            o.remove(key);
        }
        v
    };
    let complete = |name: &str, bytes: &[u8]| -> bool {
        let want = std::fs::read(reference.join(name)).unwrap();
        match name {
            "report.json" => untimed(bytes) == untimed(&want),
            // Row IDs and log times differ from run to run: a recording is checked whole.
            "run.rrd" => bytes.len() > 1000,
            _ => bytes == want,
        }
    };
    let old = |name: &str| format!("an older {name}").into_bytes();
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let (mut all_old, mut all_new, mut some_of_each) = (0, 0, 0);
    let mut last = PathBuf::new();
    for k in 0..RUN_KILLS {
        let out = d.join(format!("run{k}"));
        std::fs::create_dir(&out).unwrap();
        for name in &names {
            std::fs::write(out.join(name), old(name)).unwrap();
        }
        let mut child = run_command(&scenario, &out).spawn().unwrap();
        let at = took * 1.1 * rng.random::<f64>().sqrt();
        std::thread::sleep(Duration::from_secs_f64(at));
        let _ = child.kill();
        child.wait().unwrap();
        let mut olds = 0;
        for name in &names {
            let bytes = std::fs::read(out.join(name)).unwrap();
            if bytes == old(name) {
                olds += 1;
                continue;
            }
            assert!(
                complete(name, &bytes),
                "kill {k} at {at:.3} s: {name} is neither the older nor a complete file: {}",
                String::from_utf8_lossy(&bytes[..bytes.len().min(2000)])
            );
            if name == "run.rrd" {
                verify_with_rerun_cli(&out.join(name));
            }
        }
        match olds {
            0 => all_new += 1,
            n if n == names.len() => all_old += 1,
            _ => some_of_each += 1,
        }
        for entry in std::fs::read_dir(&out).unwrap() {
            let name = entry.unwrap().file_name().to_string_lossy().into_owned();
            assert!(
                names.contains(&name)
                    || name == ".mapmerge.lock"
                    || name == "run.rrd.partial"
                    || (name.starts_with(".mapmerge-") && name.ends_with(".tmp")),
                "kill {k}: unexpected file {name}"
            );
        }
        last = out;
    }
    eprintln!(
        "{RUN_KILLS} kills of a run: {all_old} left every older file, {all_new} every new one, \
         {some_of_each} some of each"
    );
    assert!(
        all_old > 0,
        "no kill landed before the outputs were written"
    );
    // The killed run's lock died with it: a run into that folder goes ahead.
    assert!(run_command(&scenario, &last).status().unwrap().success());
    for name in &names {
        let bytes = std::fs::read(last.join(name)).unwrap();
        assert!(complete(name, &bytes), "{name} after a complete run");
    }
}

/// `rerun rrd verify FILE` where the rerun CLI is installed.
fn verify_with_rerun_cli(rrd: &Path) {
    if let Ok(o) = Command::new("rerun")
        .args(["rrd", "verify"])
        .arg(rrd)
        .output()
    {
        assert!(
            o.status.success(),
            "{}: {}",
            rrd.display(),
            String::from_utf8_lossy(&o.stderr)
        );
    }
}

/// Two runs writing one output folder at once: while one holds the folder's lock, `mapmerge
/// simulate` and `mapmerge run` into it are refused with a message naming the folder and
/// write nothing there; once it is released (as when its process ends), they run.
#[test]
fn a_second_run_into_a_busy_folder_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml");
    let command = |verb: &str| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_mapmerge"));
        c.arg(verb)
            .arg(&scenario)
            .arg("--out")
            .arg(&out)
            .arg("--quiet");
        c
    };
    let listing = || {
        let mut v: Vec<String> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    let lock = mapmerge::io::lock_folder(&out).unwrap();
    for verb in ["simulate", "run"] {
        let o = command(verb).output().unwrap();
        assert!(!o.status.success(), "{verb} ran into a locked folder");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains("being written by another mapmerge process") && err.contains("out"),
            "{verb}: {err}"
        );
        assert_eq!(
            listing(),
            [mapmerge::io::LOCK_FILE],
            "{verb} wrote into the folder"
        );
    }
    // `mapmerge merge` locks its output files, not the folder: another output name is free,
    // the same one is refused.
    let held = mapmerge::io::lock_output(&out.join("merged.yaml")).unwrap();
    let (a, b) = (out.join("a.yaml"), out.join("b.yaml"));
    let world = rooms(80, 60, 0.05, 5);
    ros::save_map(&world, &a).unwrap();
    ros::save_map(&world, &b).unwrap();
    let merge = |name: &str| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_mapmerge"));
        c.arg("merge")
            .arg(&a)
            .arg(&b)
            .arg("--out")
            .arg(out.join(name));
        c.output().unwrap()
    };
    let o = merge("merged.yaml");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("being written by another mapmerge process"),
        "{err}"
    );
    assert!(!out.join("merged.yaml").exists());
    assert!(merge("other.yaml").status.success());
    drop(held);
    assert!(merge("merged.yaml").status.success());
    for f in [
        "a.yaml",
        "a.pgm",
        "b.yaml",
        "b.pgm",
        "merged.yaml",
        "merged.pgm",
        "other.yaml",
    ] {
        std::fs::remove_file(out.join(f)).unwrap();
    }
    let _ = std::fs::remove_file(out.join("other.pgm"));
    drop(lock);
    for verb in ["simulate", "run"] {
        let o = command(verb).output().unwrap();
        assert!(
            o.status.success(),
            "{verb}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    assert!(listing().contains(&"robot0.yaml".to_string()));
}
