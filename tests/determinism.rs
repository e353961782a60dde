//! The same answer everywhere: the same inputs and seed give bit-identical merges (the
//! `--json` output apart from its timings, paths and memory estimate, and the merged map's
//! files) and simulated
//! maps on 1, 2 and 3 threads (`RAYON_NUM_THREADS`) and with the SIMD paths off
//! (`MAPMERGE_NO_SIMD`), and they match golden hashes: a change there means the answers
//! changed (update the constants deliberately, saying why in the commit).
//!
//! Recordings (`--rrd`) hold the same data on every setting too: `rerun rrd compare` of them,
//! written one row per chunk (`RERUN_FLUSH_NUM_ROWS=1`: how rerun's batcher otherwise groups
//! rows into chunks depends on timing, as do the row IDs and `log_time` that `compare`
//! ignores). These
//! checks skip with a message when the rerun CLI is not installed (`.ci/run` installs it).
//!
//! The real-map case uses `../shared/data/real/carpin` ([`mapmerge::real_data`]): it skips with
//! a message when the data is absent and fails under CI.

use mapmerge::geometry::Pose2;
use mapmerge::grid::ros;
use mapmerge::synthetic::{moved_copy, padded, rooms};
use serde_json::Value;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The settings each case runs under: threads, and whether the SIMD paths are off.
const SETTINGS: [(usize, bool); 4] = [(1, false), (2, false), (3, false), (2, true)];

/// The settings recordings are compared under (a simulation each: fewer, one of them changing
/// both the threads and the SIMD paths).
const RECORDING_SETTINGS: [(usize, bool); 2] = [(1, false), (3, true)];

/// Runs `mapmerge ARGS` with `threads` threads (SIMD off when `no_simd`); panics on failure.
fn mapmerge(args: &[&std::ffi::OsStr], setting: (usize, bool)) -> Vec<u8> {
    mapmerge_with(args, setting, &[])
}

/// [`mapmerge`] with more environment variables.
fn mapmerge_with(
    args: &[&std::ffi::OsStr],
    (threads, no_simd): (usize, bool),
    envs: &[(&str, &str)],
) -> Vec<u8> {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mapmerge"));
    c.args(args)
        .envs(envs.iter().copied())
        .env("RAYON_NUM_THREADS", threads.to_string());
    if no_simd {
        c.env("MAPMERGE_NO_SIMD", "1");
    } else {
        c.env_remove("MAPMERGE_NO_SIMD");
    }
    let o = c.output().unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o.stdout
}

/// SHA-256 of `bytes`, hex.
fn sha256(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The digest of a merge: its `--json` output without timings and paths (keys sorted), and
/// the merged map's YAML and image.
fn merge_digest(a: &Path, b: &Path, algo: &str, out: &Path, setting: (usize, bool)) -> String {
    let merged = out.join("merged.yaml");
    let stdout = mapmerge(
        &[
            "merge".as_ref(),
            a.as_os_str(),
            b.as_os_str(),
            "--algo".as_ref(),
            algo.as_ref(),
            "--json".as_ref(),
            "--out".as_ref(),
            merged.as_os_str(),
        ],
        setting,
    );
    let mut v: Value = serde_json::from_slice(&stdout).unwrap();
    let o = v.as_object_mut().unwrap();
    // Timings, paths and the memory estimate (it counts the threads) are not answers.
    for k in ["seconds", "stages", "maps", "written", "memory_estimate_mb"] {
        o.remove(k);
    }
    let mut all = serde_json::to_vec(&v).unwrap();
    all.extend(std::fs::read(&merged).unwrap());
    all.extend(std::fs::read(ros::image_path_for(&merged)).unwrap());
    sha256(&all)
}

/// Every setting gives `golden` for the merge of `a` and `b` by `algo`.
fn check_merge(a: &Path, b: &Path, algo: &str, golden: &str) {
    let dir = tempfile::tempdir().unwrap();
    for setting in SETTINGS {
        let got = merge_digest(a, b, algo, dir.path(), setting);
        assert_eq!(
            got,
            golden,
            "{algo} of {} and {} with {setting:?} (threads, SIMD off)",
            a.display(),
            b.display()
        );
    }
}

/// A pair with a known answer, written as ROS maps into `dir`.
fn synthetic_pair(dir: &Path) -> (PathBuf, PathBuf) {
    let world = padded(&rooms(160, 130, 0.05, 7), 40);
    let copy = moved_copy(&world, &Pose2::new(0.35, -0.2, 0.61));
    let a = dir.join("a.yaml");
    let b = dir.join("b.yaml");
    ros::save_map(&world, &a).unwrap();
    ros::save_map(&copy, &b).unwrap();
    (a, b)
}

#[test]
fn merges_are_the_same_on_any_number_of_threads_and_without_simd() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = synthetic_pair(dir.path());
    check_merge(&a, &b, "coarse-to-fine", GOLDEN_SYNTHETIC_DEFAULT);
    check_merge(&a, &b, "branch-and-bound", GOLDEN_SYNTHETIC_EXACT);
    check_merge(&a, &b, "adaptive-walk", GOLDEN_SYNTHETIC_WALK);
}

#[test]
fn the_shipped_real_maps_merge_the_same_everywhere() {
    let Some(dir) = mapmerge::real_data::carpin_dir() else {
        return;
    };
    let (a, b) = (dir.join("robot0.yaml"), dir.join("robot1.yaml"));
    check_merge(&a, &b, "coarse-to-fine", GOLDEN_CARPIN_DEFAULT);
}

#[test]
fn simulated_maps_are_the_same_on_any_number_of_threads() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scenario = root.join("scenarios/default.toml");
    let mut seen: Option<Vec<u8>> = None;
    for setting in SETTINGS {
        let dir = tempfile::tempdir().unwrap();
        mapmerge(
            &[
                "simulate".as_ref(),
                scenario.as_os_str(),
                "--out".as_ref(),
                dir.path().as_os_str(),
                "--quiet".as_ref(),
            ],
            setting,
        );
        let mut bytes = Vec::new();
        for name in ["robot0.pgm", "robot1.pgm", "robot0.yaml", "robot1.yaml"] {
            bytes.extend(std::fs::read(dir.path().join(name)).unwrap());
        }
        match &seen {
            None => seen = Some(bytes),
            Some(first) => assert!(first == &bytes, "{setting:?} (threads, SIMD off)"),
        }
    }
    assert_eq!(sha256(&seen.unwrap()), GOLDEN_SIMULATED);
}

/// Whether recordings `a` and `b` hold the same data, in the same order (`rerun rrd
/// compare`); `None` without the rerun CLI.
fn same_recording(a: &Path, b: &Path) -> Option<Result<(), String>> {
    let o = Command::new("rerun")
        .args([
            "rrd".as_ref(),
            "compare".as_ref(),
            a.as_os_str(),
            b.as_os_str(),
        ])
        .output()
        .ok()?;
    Some(if o.status.success() {
        Ok(())
    } else {
        let said = String::from_utf8_lossy(&o.stderr);
        Err(said.chars().take(3000).collect())
    })
}

/// Every setting's recording written by `mapmerge ARGS --rrd FILE` holds the same data, one
/// row per chunk (`RERUN_FLUSH_NUM_ROWS=1`, see the module docs).
fn check_recordings(args: &[&std::ffi::OsStr], what: &str) {
    let dir = tempfile::tempdir().unwrap();
    let mut first: Option<PathBuf> = None;
    for (n, setting) in RECORDING_SETTINGS.into_iter().enumerate() {
        let rrd = dir.path().join(format!("{n}.rrd"));
        let mut all = args.to_vec();
        all.extend(["--rrd".as_ref(), rrd.as_os_str()]);
        mapmerge_with(&all, setting, &[("RERUN_FLUSH_NUM_ROWS", "1")]);
        let Some(first) = &first else {
            first = Some(rrd);
            continue;
        };
        match same_recording(first, &rrd) {
            None => {
                eprintln!("skipping the recordings' comparison: the rerun CLI is not installed");
                return;
            }
            Some(Err(diff)) => panic!("{what} with {setting:?} (threads, SIMD off): {diff}"),
            Some(Ok(())) => {}
        }
    }
}

#[test]
fn recordings_hold_the_same_data_on_any_number_of_threads_and_without_simd() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = synthetic_pair(dir.path());
    check_recordings(
        &["merge".as_ref(), a.as_os_str(), b.as_os_str()],
        "merge recording",
    );
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml");
    let out = dir.path().join("run");
    check_recordings(
        &[
            "run".as_ref(),
            scenario.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
            "--quiet".as_ref(),
        ],
        "run recording",
    );
}

const GOLDEN_SYNTHETIC_DEFAULT: &str =
    "ddc6984f46c12e5dd479c188a26b43a098dc2e19a3b4f1a60b0c1801da60c74c";
const GOLDEN_SYNTHETIC_EXACT: &str =
    "b032334c9aa67cb549a5b691cc77de44cca86d33de08ff1a7423fb791546f94c";
const GOLDEN_SYNTHETIC_WALK: &str =
    "49895ac94378b73c1c549fca148fe004689262c8a76b192cfe4776fb42c6d297";
const GOLDEN_CARPIN_DEFAULT: &str =
    "064c154dea7aeb5293efef44f0a990d0d298bdc2a10fdfbf2550645ba6d95461";
const GOLDEN_SIMULATED: &str = "5e1e6bd22069fe94f5f51d340461fb99dc7cb126bdb2b877b615e3062f9dcb94";
