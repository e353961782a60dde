//! `mapmerge arena` as a user calls it: it writes a world file (and with `--image` a ROS map)
//! that loads, the same bytes for the same seed; a bad size fails and writes nothing.

use std::process::Command;

fn mapmerge() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mapmerge"))
}

#[test]
fn writes_a_world_file_and_its_map() {
    let dir = tempfile::tempdir().unwrap();
    let (world, yaml) = (dir.path().join("w.toml"), dir.path().join("map.yaml"));
    let o = mapmerge()
        .args([
            "arena", "--seed", "4", "--size", "10×8", "--style", "orange", "--out",
        ])
        .arg(&world)
        .arg("--image")
        .arg(&yaml)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        stdout.contains("orange arena 10 m × 8 m, seed 4") && stdout.contains("rooms"),
        "{stdout}"
    );
    assert!(
        stdout.contains("reachable:") && stdout.contains("wrote"),
        "{stdout}"
    );
    let text = std::fs::read_to_string(&world).unwrap();
    let w = mapmerge::sim::world::World::from_toml_str(&text, "w.toml").unwrap();
    assert_eq!(w.extent, [10.0, 8.0]);
    assert!(w.starts.contains_key("room0"));
    let map = mapmerge::load_map(&yaml).unwrap();
    assert_eq!((map.width(), map.height()), (200, 160));
    assert!(dir.path().join("map.pgm").is_file());
    // The same command again: the same bytes.
    let again = dir.path().join("again.toml");
    let o = mapmerge()
        .args([
            "arena", "--seed", "4", "--size", "10x8", "--style", "orange", "--out",
        ])
        .arg(&again)
        .output()
        .unwrap();
    assert!(o.status.success());
    assert_eq!(std::fs::read(&again).unwrap(), text.as_bytes());
}

#[test]
fn a_bad_size_fails_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("w.toml");
    for size in ["3x10", "12", "12x1000", "axb"] {
        let o = mapmerge()
            .args(["arena", "--seed", "1", "--size", size, "--out"])
            .arg(&world)
            .output()
            .unwrap();
        assert!(!o.status.success(), "{size}");
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(
            stderr.contains("--size") && stderr.contains(size),
            "{size}: {stderr}"
        );
    }
    // An output named twice, an unwritable folder: errors, nothing written.
    let o = mapmerge()
        .args(["arena", "--seed", "1", "--out"])
        .arg(&world)
        .arg("--image")
        .arg(&world)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("named twice"));
    let o = mapmerge()
        .args(["arena", "--seed", "1", "--out"])
        .arg(dir.path().join("missing/w.toml"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "something was written"
    );
}

/// The office floor image shipped in `worlds/` (the walls of `worlds/office_floor.toml`) is
/// what the command in that world file's header writes, byte for byte, and the world it
/// makes has the generated arena's walls as its truth.
#[test]
fn the_shipped_office_floor_image_is_generated() {
    let dir = tempfile::tempdir().unwrap();
    let (world, yaml) = (
        dir.path().join("office.toml"),
        dir.path().join("office-floor.yaml"),
    );
    let o = mapmerge()
        .args([
            "arena", "--seed", "2026", "--size", "36x24", "--style", "yellow", "--out",
        ])
        .arg(&world)
        .arg("--image")
        .arg(&yaml)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let shipped = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("worlds");
    let header = std::fs::read_to_string(shipped.join("office_floor.toml")).unwrap();
    assert!(header.contains("mapmerge arena --seed 2026 --size 36x24 --style yellow"));
    for f in ["office-floor.yaml", "office-floor.pgm"] {
        let made = std::fs::read(dir.path().join(f)).unwrap();
        assert!(
            made == std::fs::read(shipped.join(f)).unwrap(),
            "{f} differs"
        );
    }
    let generated = mapmerge::sim::world::World::load(&world).unwrap();
    let from_image = mapmerge::sim::world::World::load(&shipped.join("office_floor.toml")).unwrap();
    assert_eq!(generated.truth_grid(0.05), from_image.truth_grid(0.05));
}
