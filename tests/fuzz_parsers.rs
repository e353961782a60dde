//! Fuzzing every parser on stable Rust (property tests over mutated valid inputs): ROS map
//! YAML, PGM (P5 and P2) and PNG images, world and scenario TOML, and a case's `truth.json`.
//! Each target starts from valid files, applies random edits (bytes flipped, inserted,
//! deleted, the file cut short, numbers and keys replaced) and asserts that the parser returns
//! an error or a valid value, never panics, and never makes one allocation far beyond what the
//! input declares it needs (a header promising 100 000 × 100 000 cells with no data must not
//! allocate 10 GB): the largest single allocation of a parse is measured by this binary's
//! global allocator.
//!
//! CI runs each target for proptest's default number of cases (256); a longer run is
//! `PROPTEST_CASES=20000 cargo test --release --test fuzz_parsers`. A failing case is shrunk and
//! kept in `proptest-regressions/fuzz_parsers.txt`, which later runs replay first.

use mapmerge::grid::{BeliefGrid, ros};
use mapmerge::scenario::Scenario;
use mapmerge::sim::world::World;
use proptest::prelude::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;

/// The system allocator, noting per thread the largest single allocation.
struct Measured;

thread_local! {
    static LARGEST: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: every call is forwarded to the system allocator unchanged; the thread-local is
// const-initialised and holds a plain number (no allocation, no destructor).
unsafe impl GlobalAlloc for Measured {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.with(|l| l.set(l.get().max(layout.size())));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        LARGEST.with(|l| l.set(l.get().max(layout.size())));
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.with(|l| l.set(l.get().max(new_size)));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Measured = Measured;

/// Runs `f` and returns its value with the largest single allocation it made on this thread.
fn measured<T>(f: impl FnOnce() -> T) -> (T, usize) {
    LARGEST.with(|l| l.set(0));
    let out = f();
    (out, LARGEST.with(|l| l.get()))
}

/// The most one parse may allocate at once for `input` bytes: a fixed allowance (buffers,
/// the decoder's tables) plus a generous multiple of the input (a PGM's cells as beliefs and
/// distance-free grids, a PNG's inflated rows).
fn allowance(input: usize) -> usize {
    (64 << 20) + 64 * input
}

/// One edit of a file: where (a fraction of its length), what, and a byte or a token.
#[derive(Debug, Clone)]
enum Edit {
    Flip(f64, u8),
    Insert(f64, Vec<u8>),
    Delete(f64, usize),
    Cut(f64),
    /// Replace the `n`-th number in the text with this one (headers, sizes, values).
    Number(usize, String),
}

fn edit_strategy() -> impl Strategy<Value = Edit> {
    let fraction = 0.0..1.0f64;
    let token = prop_oneof![
        Just("0".to_string()),
        Just("-1".to_string()),
        Just("100000".to_string()),
        Just("4294967296".to_string()),
        Just("1e309".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("".to_string()),
        Just("[".to_string()),
        Just("\"".to_string()),
        "[ -~]{0,12}",
    ];
    prop_oneof![
        (fraction.clone(), any::<u8>()).prop_map(|(f, b)| Edit::Flip(f, b)),
        (
            fraction.clone(),
            proptest::collection::vec(any::<u8>(), 1..16)
        )
            .prop_map(|(f, v)| Edit::Insert(f, v)),
        (fraction.clone(), 1usize..64).prop_map(|(f, n)| Edit::Delete(f, n)),
        fraction.prop_map(Edit::Cut),
        (0usize..12, token).prop_map(|(n, t)| Edit::Number(n, t)),
    ]
}

/// `bytes` after `edits`, in order.
fn mutated(bytes: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    let at = |f: f64, len: usize| ((f * len as f64) as usize).min(len);
    for e in edits {
        match e {
            Edit::Flip(f, x) if !b.is_empty() => {
                let i = at(*f, b.len() - 1);
                b[i] ^= x | 1;
            }
            Edit::Flip(..) => {}
            Edit::Insert(f, v) => {
                let i = at(*f, b.len());
                b.splice(i..i, v.iter().copied());
            }
            Edit::Delete(f, n) => {
                let i = at(*f, b.len());
                let j = (i + n).min(b.len());
                b.drain(i..j);
            }
            Edit::Cut(f) => b.truncate(at(*f, b.len())),
            Edit::Number(n, t) => {
                // The n-th run of digits (with sign and point) in the text.
                let mut k = 0;
                let mut i = 0;
                while i < b.len() {
                    if b[i].is_ascii_digit() {
                        let start = i;
                        while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
                            i += 1;
                        }
                        if k == *n {
                            b.splice(start..i, t.bytes());
                            break;
                        }
                        k += 1;
                    } else {
                        i += 1;
                    }
                }
            }
        }
    }
    b
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    proptest::collection::vec(edit_strategy(), 1..6)
}

/// A loaded map is valid: its sizes match its cells, beliefs in [-255, 255], a positive
/// finite cell size and a finite origin.
fn check_grid(g: &BeliefGrid) {
    assert_eq!(g.cells().len(), g.width() * g.height());
    assert!(g.width() > 0 && g.height() > 0);
    assert!(g.cells().iter().all(|v| (-255..=255).contains(v)));
    assert!(g.resolution().is_finite() && g.resolution() > 0.0);
    assert!(g.origin().iter().all(|v| v.is_finite()));
}

/// A small valid map: rooms with doorways, every belief class present.
fn seed_grid() -> BeliefGrid {
    mapmerge::synthetic::rooms(23, 17, 0.05, 3)
}

/// The map's YAML and image files as `save_map` writes them (P5).
fn seed_files(dir: &Path) -> (Vec<u8>, Vec<u8>) {
    let yaml = dir.join("seed.yaml");
    ros::save_map(&seed_grid(), &yaml).unwrap();
    (
        std::fs::read(&yaml).unwrap(),
        std::fs::read(ros::image_path_for(&yaml)).unwrap(),
    )
}

/// The map's image as ASCII PGM (P2).
fn seed_p2(p5: &[u8]) -> Vec<u8> {
    // P5 header "P5\n<w> <h>\n255\n" then the samples.
    let text = String::from_utf8_lossy(&p5[..p5.len().min(64)]).into_owned();
    let fields: Vec<&str> = text.split_whitespace().take(4).collect();
    let (w, h): (usize, usize) = (fields[1].parse().unwrap(), fields[2].parse().unwrap());
    let data = &p5[p5.len() - w * h..];
    let mut s = format!("P2\n# fuzz seed\n{w} {h}\n255\n");
    for row in data.chunks(w) {
        let line: Vec<String> = row.iter().map(|v| v.to_string()).collect();
        s += &line.join(" ");
        s.push('\n');
    }
    s.into_bytes()
}

/// The map's image as an 8-bit grey PNG.
fn seed_png(p5: &[u8]) -> Vec<u8> {
    let img = image::load_from_memory(p5).unwrap().to_luma8();
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

/// Writes `yaml` and `image` (named `image_name`, which the YAML names) into `dir` and loads
/// the map: an error or a valid map, within the allocation allowance.
fn load_written(dir: &Path, yaml: &[u8], image_name: &str, image: &[u8]) {
    let yaml_path = dir.join("map.yaml");
    let text = String::from_utf8_lossy(yaml).replace("seed.pgm", image_name);
    std::fs::write(&yaml_path, text.as_bytes()).unwrap();
    std::fs::write(dir.join(image_name), image).unwrap();
    let (result, largest) = measured(|| ros::load_map(&yaml_path));
    let input = yaml.len() + image.len();
    assert!(
        largest <= allowance(input),
        "one allocation of {largest} bytes for {input} bytes of input"
    );
    if let Ok(g) = result {
        check_grid(&g);
    }
}

proptest! {
    #[test]
    fn map_yaml_and_pgm(yaml_edits in proptest::option::of(edits()), image_edits in proptest::option::of(edits())) {
        let dir = tempfile::tempdir().unwrap();
        let (yaml, pgm) = seed_files(dir.path());
        let yaml = yaml_edits.map_or(yaml.clone(), |e| mutated(&yaml, &e));
        let pgm = image_edits.map_or(pgm.clone(), |e| mutated(&pgm, &e));
        load_written(dir.path(), &yaml, "seed.pgm", &pgm);
    }

    #[test]
    fn ascii_pgm(image_edits in edits()) {
        let dir = tempfile::tempdir().unwrap();
        let (yaml, pgm) = seed_files(dir.path());
        let p2 = mutated(&seed_p2(&pgm), &image_edits);
        load_written(dir.path(), &yaml, "map.pgm", &p2);
    }

    #[test]
    fn png(image_edits in edits()) {
        let dir = tempfile::tempdir().unwrap();
        let (yaml, pgm) = seed_files(dir.path());
        let png = mutated(&seed_png(&pgm), &image_edits);
        load_written(dir.path(), &yaml, "map.png", &png);
    }

    #[test]
    fn world_toml(which in 0usize..4, e in edits()) {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("worlds");
        let name = ["yellow.toml", "orange.toml", "red.toml", "split.toml"][which];
        let text = std::fs::read(root.join(name)).unwrap();
        let text = String::from_utf8_lossy(&mutated(&text, &e)).into_owned();
        let (world, largest) = measured(|| World::from_toml_str_in(&text, name, &root));
        prop_assert!(largest <= allowance(text.len()), "{largest} bytes");
        drop(world);
    }

    #[test]
    fn scenario_toml(which in 0usize..4, e in edits()) {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
        let name = ["default.toml", "drift.toml", "three_robots.toml", "office_floor.toml"][which];
        let text = std::fs::read(root.join(name)).unwrap();
        let text = String::from_utf8_lossy(&mutated(&text, &e)).into_owned();
        let (scenario, largest) = measured(|| Scenario::from_toml_str(&text, name, &root));
        prop_assert!(largest <= allowance(text.len()), "{largest} bytes");
        drop(scenario);
    }

    #[test]
    fn truth_json(e in edits()) {
        let dir = tempfile::tempdir().unwrap();
        for name in ["a", "b"] {
            ros::save_map(&seed_grid(), &dir.path().join(format!("{name}.yaml"))).unwrap();
        }
        let text = mutated(TRUTH_SEED, &e);
        let file = dir.path().join("truth.json");
        std::fs::write(&file, &text).unwrap();
        let (case, largest) = measured(|| mapmerge::eval::load_truth_file(&file, "fuzz"));
        prop_assert!(largest <= allowance(text.len() + 4096), "{largest} bytes");
        drop(case);
    }
}

/// A case's `truth.json` naming maps `a.yaml` and `b.yaml`.
const TRUTH_SEED: &[u8] = br#"{"case": "fuzz/a-b", "expect": "merge", "family": "fuzz", "maps": [{"file": "a.yaml", "name": "a"}, {"file": "b.yaml", "name": "b"}], "note": "a seed", "relative": [{"theta": 0.0, "x": 0.0, "y": 0.0}, {"theta": 0.5, "x": 1.25, "y": -0.5}], "resolution": 0.05, "source": "synthetic"}"#;

/// Headers that promise far more cells than the file holds are refused without allocating
/// for them: P5 and P2 of 100 000 × 100 000 and 1 × 4 294 967 295 cells, a PNG of 100 000 ×
/// 100 000 whose data is missing.
#[test]
fn huge_declared_sizes_are_refused_without_allocating_them() {
    let dir = tempfile::tempdir().unwrap();
    let (yaml, pgm) = seed_files(dir.path());
    for header in [
        &b"P5\n100000 100000\n255\n"[..],
        b"P2\n100000 100000\n255\n0 0 0\n",
        b"P5\n1 4294967295\n255\n\0\0",
    ] {
        let yaml_path = dir.path().join("map.yaml");
        let text = String::from_utf8_lossy(&yaml).replace("seed.pgm", "huge.pgm");
        std::fs::write(&yaml_path, text).unwrap();
        std::fs::write(dir.path().join("huge.pgm"), header).unwrap();
        let (result, largest) = measured(|| ros::load_map(&yaml_path));
        assert!(result.is_err(), "{:?}", String::from_utf8_lossy(header));
        assert!(
            largest <= allowance(yaml.len() + header.len()),
            "{largest} bytes"
        );
    }
    // A PNG header (IHDR) of 100 000 × 100 000 grey cells and no image data.
    let png = seed_png(&pgm);
    let mut huge = png[..33].to_vec();
    huge[16..20].copy_from_slice(&100_000u32.to_be_bytes());
    huge[20..24].copy_from_slice(&100_000u32.to_be_bytes());
    let crc = crc32fast::hash(&huge[12..29]);
    huge[29..33].copy_from_slice(&crc.to_be_bytes());
    huge.extend_from_slice(&png[png.len() - 12..]); // IEND
    let yaml_path = dir.path().join("map.yaml");
    let text = String::from_utf8_lossy(&yaml).replace("seed.pgm", "huge.png");
    std::fs::write(&yaml_path, text).unwrap();
    std::fs::write(dir.path().join("huge.png"), &huge).unwrap();
    let (result, largest) = measured(|| ros::load_map(&yaml_path));
    assert!(result.is_err());
    assert!(largest <= allowance(huge.len()), "{largest} bytes");
}

/// The targets start from valid inputs: every seed parses (so the edits, not the seeds, make
/// the errors the targets see).
#[test]
fn the_seeds_parse() {
    let dir = tempfile::tempdir().unwrap();
    let (yaml, pgm) = seed_files(dir.path());
    for (name, image) in [
        ("seed.pgm", pgm.clone()),
        ("map.pgm", seed_p2(&pgm)),
        ("map.png", seed_png(&pgm)),
    ] {
        let yaml_path = dir.path().join("map.yaml");
        let text = String::from_utf8_lossy(&yaml).replace("seed.pgm", name);
        std::fs::write(&yaml_path, text).unwrap();
        std::fs::write(dir.path().join(name), &image).unwrap();
        assert_eq!(ros::load_map(&yaml_path).unwrap(), seed_grid(), "{name}");
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for name in ["yellow.toml", "orange.toml", "red.toml", "split.toml"] {
        let dir = root.join("worlds");
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        World::from_toml_str_in(&text, name, &dir).unwrap();
    }
    for name in [
        "default.toml",
        "drift.toml",
        "three_robots.toml",
        "office_floor.toml",
    ] {
        let dir = root.join("scenarios");
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        Scenario::from_toml_str(&text, name, &dir).unwrap();
    }
    for name in ["a", "b"] {
        ros::save_map(&seed_grid(), &dir.path().join(format!("{name}.yaml"))).unwrap();
    }
    let file = dir.path().join("truth.json");
    std::fs::write(&file, TRUTH_SEED).unwrap();
    mapmerge::eval::load_truth_file(&file, "fuzz").unwrap();
}
