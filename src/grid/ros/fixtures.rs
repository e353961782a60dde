//! Map files for the tests: YAML texts, PGM images, and the directories holding them.

use super::{RosMapError, load_map};
use crate::grid::BeliefGrid;
use std::path::{Path, PathBuf};
use tempfile::TempDir;

/// The keys of a valid YAML and their values, in the order `yaml_text` writes them.
pub(super) const DEFAULT_KEYS: [(&str, &str); 6] = [
    ("image", "m.pgm"),
    ("resolution", "0.05"),
    ("origin", "[1.5, -2.0, 0.0]"),
    ("negate", "0"),
    ("occupied_thresh", "0.65"),
    ("free_thresh", "0.196"),
];

/// The default YAML with some keys replaced (`Some`) or removed (`None`); keys not among
/// the defaults are appended.
pub(super) fn yaml_text(changes: &[(&str, Option<&str>)]) -> String {
    let mut out = String::new();
    for (k, v) in DEFAULT_KEYS {
        match changes.iter().find(|c| c.0 == k) {
            Some((_, None)) => {}
            Some((_, Some(v))) => out += &format!("{k}: {v}\n"),
            None => out += &format!("{k}: {v}\n"),
        }
    }
    for (k, v) in changes {
        if let (false, Some(v)) = (DEFAULT_KEYS.iter().any(|d| d.0 == *k), v) {
            out += &format!("{k}: {v}\n");
        }
    }
    out
}

/// A binary PGM (P5, maxval 255) of `w` × `h` pixels.
pub(super) fn p5(w: usize, h: usize, data: &[u8]) -> Vec<u8> {
    let mut v = format!("P5\n{w} {h}\n255\n").into_bytes();
    v.extend_from_slice(data);
    v
}

/// A 3 × 2 image, top row first: occupied, free, unknown / unknown, occupied, free.
pub(super) fn small_pgm() -> Vec<u8> {
    p5(3, 2, &[0, 254, 205, 205, 0, 254])
}

/// Writes `m.yaml` and `m.pgm` into a fresh directory.
pub(super) fn write_map(yaml: &str, image: &[u8]) -> (TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("m.pgm"), image).unwrap();
    let y = dir.path().join("m.yaml");
    std::fs::write(&y, yaml).unwrap();
    (dir, y)
}

/// Loads the map of `yaml` and `image` (written as `m.yaml` and `m.pgm`).
pub(super) fn load(yaml: &str, image: &[u8]) -> BeliefGrid {
    let (_dir, y) = write_map(yaml, image);
    load_map(&y).unwrap()
}

/// The error loading `yaml` and `image`, and its message.
pub(super) fn err(yaml: &str, image: &[u8]) -> (RosMapError, String) {
    let (_dir, y) = write_map(yaml, image);
    let e = load_map(&y).unwrap_err();
    let msg = e.to_string();
    (e, msg)
}

/// The error loading the default YAML changed by `changes`, over [`small_pgm`].
pub(super) fn err_with(changes: &[(&str, Option<&str>)]) -> (RosMapError, String) {
    err(&yaml_text(changes), &small_pgm())
}

/// Asserts that `msg` names `what`.
#[track_caller]
pub(super) fn assert_names(msg: &str, what: &str) {
    assert!(msg.contains(what), "message {msg:?} does not name {what:?}");
}

/// Cells bottom row first.
pub(super) fn cells(g: &BeliefGrid) -> Vec<i16> {
    g.cells().to_vec()
}

/// `../shared/data/real/carpin` beside the crate (or beside the worktree's parent, for
/// git worktrees one level down), if present.
pub(super) fn carpin_dir() -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    [
        "../shared/data/real/carpin",
        "../../shared/data/real/carpin",
    ]
    .iter()
    .map(|d| root.join(d))
    .find(|d| d.is_dir())
}

/// The pixel bytes of a binary PGM, counted independently of the `image` crate.
pub(super) fn pgm_pixels(bytes: &[u8]) -> (usize, usize, &[u8]) {
    let mut pos = 0;
    let mut fields = Vec::new();
    while fields.len() < 4 {
        while bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        let start = pos;
        while !bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        fields.push(std::str::from_utf8(&bytes[start..pos]).unwrap());
    }
    assert_eq!((fields[0], fields[3]), ("P5", "255"));
    let w = fields[1].parse().unwrap();
    let h = fields[2].parse().unwrap();
    (w, h, &bytes[pos + 1..])
}
