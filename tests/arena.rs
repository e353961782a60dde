//! Generated arenas: the same seed gives the same file (golden hashes catch a change on
//! another machine), the file loads and round-trips, the free configuration space is one
//! region reaching every start over many seeds, styles and sizes, and the styles differ.

use mapmerge::arena::{Arena, ArenaError, ArenaOptions, Style, check_reachable, generate, to_toml};
use mapmerge::sim::robot::RobotKind;
use mapmerge::sim::world::{WallSpec, World, WorldSpec};

fn arena(seed: u64, size: [f64; 2], style: Style) -> Arena {
    generate(&ArenaOptions { seed, size, style })
        .unwrap_or_else(|e| panic!("{style} {size:?} seed {seed}: {e}"))
}

/// FNV-1a, 64 bits: a hash that is the same in every Rust release and on every machine.
fn fnv(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Seed 2026, 12 m × 10 m: the hash of each style's text. A change here on another machine
/// means the generator is not portable; a change of the generator changes them on purpose.
const GOLDEN: [(Style, u64); 3] = [
    (Style::Yellow, 0x879b_21c9_49f2_d387),
    (Style::Orange, 0x80d2_2422_f3d8_d967),
    (Style::Red, 0xde71_f1b2_c113_0b4d),
];

#[test]
fn the_same_seed_gives_the_same_text_everywhere() {
    for (style, want) in GOLDEN {
        let a = to_toml(&arena(2026, [12.0, 10.0], style));
        let b = to_toml(&arena(2026, [12.0, 10.0], style));
        assert_eq!(a, b, "{style}: two runs differ");
        assert_eq!(
            fnv(&a),
            want,
            "{style}: the text's hash is {:#018x}",
            fnv(&a)
        );
    }
}

#[test]
fn different_seeds_and_styles_differ() {
    let a = to_toml(&arena(1, [12.0, 10.0], Style::Yellow));
    let b = to_toml(&arena(2, [12.0, 10.0], Style::Yellow));
    let c = to_toml(&arena(1, [12.0, 10.0], Style::Red));
    assert_ne!(a, b);
    assert_ne!(a, c);
}

#[test]
fn the_file_loads_and_round_trips() {
    for style in Style::ALL {
        for size in [[12.0, 10.0], [7.5, 13.25]] {
            let a = arena(5, size, style);
            let text = to_toml(&a);
            assert!(
                text.starts_with("# A generated RoboCup-Rescue-like arena"),
                "{text}"
            );
            assert!(
                text.contains(&format!(
                    "mapmerge arena --seed 5 --size {}x{} --style {style}",
                    size[0], size[1]
                )),
                "{text}"
            );
            let spec: WorldSpec = toml::from_str(&text).unwrap();
            assert_eq!(
                spec, a.spec,
                "{style} {size:?}: the text does not give the spec back"
            );
            let again = Arena { spec, ..a.clone() };
            assert_eq!(to_toml(&again), text);
            let w = World::from_toml_str(&text, "generated.toml").unwrap();
            assert_eq!(w.extent, size);
            assert_eq!(w.starts.len(), a.rooms.len());
        }
    }
}

#[test]
fn every_free_region_is_reachable_and_the_starts_fit() {
    let sizes = [[8.0, 6.0], [12.0, 10.0], [6.0, 14.0], [30.0, 20.0]];
    for style in Style::ALL {
        for size in sizes {
            let seeds = if size[0] * size[1] > 300.0 {
                0..10
            } else {
                0..30
            };
            for seed in seeds {
                let a = arena(seed, size, style);
                let w = World::from_toml_str(&to_toml(&a), "g.toml").unwrap();
                let what = format!("{style} {size:?} seed {seed}");
                let r = check_reachable(&w).unwrap_or_else(|e| panic!("{what}: {e}"));
                assert!(r.free_m2 > 0.3 * size[0] * size[1], "{what}: {}", r.free_m2);
                for (k, room) in a.rooms.iter().enumerate() {
                    assert_eq!(room.name, format!("room{k}"));
                    let start = w.starts[&room.name];
                    assert_eq!([start.x, start.y], room.start);
                    for kind in [RobotKind::Papa, RobotKind::Mama] {
                        let h = kind.half_extents_m();
                        assert_eq!(
                            w.penetration(&start, [h[0] + 0.05, h[1] + 0.05]),
                            0.0,
                            "{what}: {} does not fit the {} goose",
                            room.name,
                            kind.name()
                        );
                    }
                    let share = r.reached_share(room.min, room.max);
                    assert!(share > 0.4, "{what}: {} only {share:.2} reached", room.name);
                }
            }
        }
    }
}

/// The check can fail: a room walled in (its start kept) is a region of its own.
#[test]
fn a_walled_in_room_fails_the_check() {
    let a = arena(3, [12.0, 10.0], Style::Yellow);
    let room = a.rooms.iter().find(|r| !r.corridor).unwrap();
    let (lo, hi) = (room.min, room.max);
    let mut spec = a.spec.clone();
    spec.walls.push(WallSpec {
        points: vec![
            [lo[0] + 0.05, lo[1] + 0.05],
            [hi[0] - 0.05, lo[1] + 0.05],
            [hi[0] - 0.05, hi[1] - 0.05],
            [lo[0] + 0.05, hi[1] - 0.05],
            [lo[0] + 0.05, lo[1] + 0.05],
        ],
        thickness: 0.1,
    });
    let w = World::from_spec(&spec, "sealed").unwrap();
    match check_reachable(&w) {
        Err(ArenaError::StartsApart { .. }) => {}
        other => panic!("{other:?}"),
    }
    spec.starts.remove(&room.name);
    let w = World::from_spec(&spec, "sealed").unwrap();
    match check_reachable(&w) {
        Err(ArenaError::Unreachable { area_m2, .. }) => assert!(area_m2 > 1.0, "{area_m2}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_styles_differ_in_clutter() {
    let density = |style: Style| {
        let (mut pieces, mut floor) = (0usize, 0.0);
        for seed in 0..10 {
            let a = arena(seed, [12.0, 10.0], style);
            pieces += a.spec.boxes.len() + a.spec.polygons.len();
            floor += a
                .rooms
                .iter()
                .filter(|r| !r.corridor)
                .map(|r| (r.max[0] - r.min[0]) * (r.max[1] - r.min[1]))
                .sum::<f64>();
        }
        pieces as f64 / floor
    };
    let [y, o, r] = Style::ALL.map(density);
    assert!(
        y < o && 3.0 * o < r,
        "pieces per m²: yellow {y:.3}, orange {o:.3}, red {r:.3}"
    );
    let polygons = |style| arena(1, [12.0, 10.0], style).spec.polygons.len();
    assert_eq!(polygons(Style::Yellow), 0);
    let zigzags = (0..10)
        .filter(|&s| {
            arena(s, [12.0, 10.0], Style::Orange)
                .spec
                .walls
                .iter()
                .any(|w| w.points.len() > 2)
        })
        .count();
    assert!(zigzags > 0, "no orange arena of ten has a zig-zag wall");
}

#[test]
fn bad_sizes_are_errors() {
    for size in [
        [3.9, 10.0],
        [12.0, 60.5],
        [f64::INFINITY, 10.0],
        [12.0, f64::NAN],
    ] {
        let e = generate(&ArenaOptions {
            size,
            ..ArenaOptions::default()
        })
        .unwrap_err();
        assert!(matches!(e, ArenaError::Size { .. }), "{size:?}: {e}");
    }
}

/// The shipped example is what its header's command writes.
#[test]
fn the_shipped_example_is_generated() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/worlds/generated-yellow.toml");
    let shipped = std::fs::read_to_string(path).unwrap();
    assert!(shipped.contains("mapmerge arena --seed 1 --size 12x10 --style yellow"));
    assert_eq!(shipped, to_toml(&arena(1, [12.0, 10.0], Style::Yellow)));
}
