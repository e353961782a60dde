//! The acceptance on pairs built to fool it: floors that look alike moved by a room or turned,
//! odd pairs (a free-space blob, two copies, a nearly empty map, two resolutions), and how
//! `min_confidence` moves the decision.

use mapmerge::geometry::Pose2;
use mapmerge::grid::BeliefGrid;
use mapmerge::merge::{AcceptanceOptions, MergeOptions, merge_maps};
use mapmerge::search::cases::moved_view;
use mapmerge::synthetic::{keep_window, rooms, turnable_floor};

/// Where map 1's known centre lands under `found` and `truth`, metres apart, and degrees.
fn error(m: &BeliefGrid, found: &Pose2, truth: &Pose2) -> (f64, f64) {
    let c = mapmerge::search::cases::known_centre(m);
    let (a, b) = (found.apply(c), truth.apply(c));
    (
        (a[0] - b[0]).hypot(a[1] - b[1]),
        found.rotation_distance(truth).to_degrees(),
    )
}

/// A floor of equal rooms along a corridor, symmetric but for its doors and desks: the
/// overlap-aware ψ prefers a pose one room off (more overlap), the walls tell the right one.
/// The merge must find the truth or decline, never accept another pose.
#[test]
fn a_floor_of_alike_rooms_is_merged_right_or_declined() {
    let mut right = 0;
    for seed in 0..6 {
        let floor = turnable_floor(400, 160, 8, 0.05, seed);
        let a = keep_window(&floor, 0, 0, 260, 160)
            .crop_to_known(0)
            .unwrap();
        let truth = Pose2::new(3.0, 1.0, 1.1);
        let b = moved_view(&keep_window(&floor, 130, 0, 400, 160), &truth);
        let out = merge_maps(&[a, b.clone()], &MergeOptions::default(), None).unwrap();
        let m = &out.maps[1];
        let (d, deg) = error(&b, &m.transform, &truth);
        let is_right = d < 0.1 && deg < 0.5;
        assert!(
            is_right || !m.accepted,
            "seed {seed}: accepted {d:.2} m / {deg:.1}° off: {}",
            m.reason
        );
        right += usize::from(is_right && m.accepted);
    }
    assert!(right >= 5, "{right} of 6 merged");
}

/// The floor turned by 180° about its centre against itself, cropped so that the corridor
/// repeats: the merge must not accept the turned fit.
#[test]
fn a_turned_floor_is_not_accepted_turned() {
    for seed in [1, 2] {
        let floor = turnable_floor(400, 160, 8, 0.05, seed);
        let a = keep_window(&floor, 0, 0, 300, 160)
            .crop_to_known(0)
            .unwrap();
        let truth = Pose2::new(-2.0, 0.5, 2.5);
        let b = moved_view(&keep_window(&floor, 100, 0, 400, 160), &truth);
        let out = merge_maps(&[a, b.clone()], &MergeOptions::default(), None).unwrap();
        let m = &out.maps[1];
        let (d, deg) = error(&b, &m.transform, &truth);
        assert!(
            (d < 0.1 && deg < 0.5) || !m.accepted,
            "seed {seed}: accepted {d:.2} m / {deg:.1}° off: {}",
            m.reason
        );
    }
}

/// Two copies of one map: accepted at the identity with full confidence.
#[test]
fn two_copies_are_accepted_at_the_identity() {
    let m = rooms(150, 120, 0.05, 4);
    let out = merge_maps(&[m.clone(), m], &MergeOptions::default(), None).unwrap();
    let o = &out.maps[1];
    assert!(o.accepted, "{}", o.reason);
    assert!(o.transform.x.abs() < 0.03 && o.transform.y.abs() < 0.03);
    assert!(o.transform.theta.abs() < 0.01);
    assert!(o.confidence > 0.9, "{}", o.confidence);
}

/// A free-space blob (no walls) against a map: a clear decline that says why.
#[test]
fn a_map_without_walls_is_declined_with_a_reason() {
    let m = rooms(150, 120, 0.05, 4);
    let blob = BeliefGrid::from_cells(60, 50, 0.05, [0.0, 0.0], vec![255; 3000]).unwrap();
    for pair in [[m.clone(), blob.clone()], [blob, m]] {
        let out = merge_maps(&pair, &MergeOptions::default(), None).unwrap();
        let o = &out.maps[1];
        assert!(!o.accepted, "{}", o.reason);
        assert!(o.reason.contains("declined"), "{}", o.reason);
    }
}

/// A nearly empty map (a few known cells) against a map: declined for its overlap; an empty
/// one is an error naming the map, not a panic.
#[test]
fn a_nearly_empty_map_is_declined_and_an_empty_one_refused() {
    let m = rooms(150, 120, 0.05, 4);
    let mut cells = vec![0i16; 40 * 40];
    for c in cells.iter_mut().take(30) {
        *c = 255;
    }
    cells[35] = -255;
    let few = BeliefGrid::from_cells(40, 40, 0.05, [0.0, 0.0], cells).unwrap();
    let out = merge_maps(&[m.clone(), few], &MergeOptions::default(), None).unwrap();
    assert!(!out.maps[1].accepted, "{}", out.maps[1].reason);
    assert!(
        out.maps[1].reason.contains("overlap"),
        "{}",
        out.maps[1].reason
    );
    let empty = BeliefGrid::new(40, 40, 0.05, [0.0, 0.0]).unwrap();
    let e = merge_maps(&[m, empty], &MergeOptions::default(), None).unwrap_err();
    assert!(e.to_string().contains("map 1"), "{e}");
}

/// `min_confidence` is one knob: the confidence does not depend on it, 0 accepts what has
/// enough overlap and walls, a threshold above a match's confidence declines it.
#[test]
fn min_confidence_makes_the_merge_stricter_or_looser() {
    let world = rooms(200, 160, 0.05, 9);
    let a = keep_window(&world, 0, 0, 130, 160)
        .crop_to_known(0)
        .unwrap();
    let truth = Pose2::new(1.0, -0.5, 0.7);
    let b = moved_view(&keep_window(&world, 60, 0, 200, 160), &truth);
    let with = |min_confidence: f64| {
        let options = MergeOptions {
            acceptance: AcceptanceOptions {
                min_confidence,
                ..AcceptanceOptions::default()
            },
            ..MergeOptions::default()
        };
        merge_maps(&[a.clone(), b.clone()], &options, None)
            .unwrap()
            .maps[1]
            .clone()
    };
    let default = with(0.5);
    let (loose, strict) = (with(0.0), with((default.confidence + 1.0) / 2.0));
    assert_eq!(loose.confidence, default.confidence);
    assert_eq!(strict.confidence, default.confidence);
    assert!(loose.accepted, "{}", loose.reason);
    assert!(!strict.accepted, "{}", strict.reason);
    assert!(strict.reason.contains("confidence"), "{}", strict.reason);
    let (d, deg) = error(&b, &default.transform, &truth);
    assert!(d < 0.1 && deg < 0.5, "{d} m {deg}°");
    assert!(default.accepted, "{}", default.reason);
}

/// Real Tango maps of one office floor (Halmstad E5) at 0.2 m: pairs whose annotated pose the
/// two criteria of `mapmerge::devset` agree on, b moved anywhere on the circle. The merge
/// finds and accepts most and accepts no wrong pose. Skips without `../shared` (fails under CI).
#[test]
fn e5_floor_pairs_are_merged_and_no_wrong_pose_is_accepted() {
    use mapmerge::devset::{real_data_dir, refine};
    let Some(data) = real_data_dir() else { return };
    let e5 = data.join("halmstad-e5");
    let load = |name: &str| {
        mapmerge::grid::ros::load_map(&e5.join(format!("{name}.yaml")))
            .unwrap()
            .resampled(0.2)
    };
    // (a, b, annotated pose of b in a from pairs_annotated.json, the move of b).
    let pairs = [
        ("E5_01", "E5_02", Pose2::new(4.1907, -3.4348, 0.0678), 2.4),
        ("E5_06", "E5_10", Pose2::new(-6.1786, -3.5952, 0.0128), -1.9),
        ("E5_02", "E5_14", Pose2::new(6.5881, 5.6479, -0.0367), 3.1),
    ];
    let mut accepted = 0;
    for (na, nb, annotated, theta) in pairs {
        let (a, b) = (load(na), load(nb));
        let refined = refine(&a, &b, annotated).unwrap();
        if !refined.kept {
            eprintln!("{na}-{nb} not used: {}", refined.reason);
            continue;
        }
        let truth_b = refined.psi_pose.unwrap();
        let centre = mapmerge::search::cases::known_centre(&b);
        let mv = mapmerge::search::cases::rotation_about(centre, theta, [1.0, -2.0]);
        let moved = moved_view(&b, &mv);
        let truth = truth_b.compose(&mv);
        let out = merge_maps(&[a, moved.clone()], &MergeOptions::default(), None).unwrap();
        let m = &out.maps[1];
        let (d, deg) = error(&moved, &m.transform, &truth);
        let right = d < 0.5 && deg < 2.0;
        assert!(
            right || !m.accepted,
            "{na}-{nb}: accepted {d:.2} m / {deg:.1}° off: {}",
            m.reason
        );
        accepted += usize::from(right && m.accepted);
    }
    assert!(accepted >= 2, "{accepted} of 3 accepted");
}
