//! ψ on the real 450 × 300 maps: the fast evaluator tracks the reference (same best pose on a
//! coarse lattice, bounded relative difference). Skips when ../shared is absent, fails so under CI
//! ([`mapmerge::real_data`]).

use mapmerge::geometry::Pose2;
use mapmerge::grid::ros;
use mapmerge::metric::{DistanceKind, FastPsi, Objective, ReferencePsi};
use mapmerge::synthetic::moved_copy;

#[test]
fn fast_tracks_the_reference_on_the_real_maps() {
    let Some(d) = mapmerge::real_data::carpin_dir() else {
        return;
    };
    let r0 = ros::load_map(&d.join("robot0.yaml")).unwrap();
    let r1 = ros::load_map(&d.join("robot1.yaml")).unwrap();
    let truth = Pose2::new(1.5, -0.8, 0.12);
    // robot0 against a moved copy of itself, and against a moved copy of robot1 (the runs are
    // stored roughly in one common frame).
    for (name, other) in [("robot0", &r0), ("robot1", &r1)] {
        let m2 = moved_copy(other, &truth).crop_to_known(0).unwrap();
        let kind = DistanceKind::Euclidean;
        let reference = ReferencePsi::new(&r0, &m2, kind).unwrap();
        let fast = FastPsi::new(&r0, &m2, kind).unwrap();
        let mut lattice = Vec::new();
        for a in -2..=2 {
            for dx in -2..=2 {
                for dy in -2..=2 {
                    lattice.push(Pose2::new(
                        truth.x + dx as f64 * 0.2,
                        truth.y + dy as f64 * 0.2,
                        truth.theta + a as f64 * 2f64.to_radians(),
                    ));
                }
            }
        }
        let best = |o: &dyn Objective| {
            lattice
                .iter()
                .map(|p| (*p, o.evaluate(p).psi))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap()
        };
        let (pr, _) = best(&reference);
        let (pf, _) = best(&fast);
        assert_eq!(
            pr, pf,
            "{name}: reference and fast disagree on the lattice optimum"
        );
        // The runs are only roughly in one frame, so only the self-copy has an exact truth.
        if name == "robot0" {
            assert!(pr.translation_distance(&truth) < 1e-9, "{pr:?}");
            assert!(pr.rotation_distance(&truth) < 1e-9, "{pr:?}");
        }
        for p in lattice.iter().step_by(5) {
            let (r, f) = (reference.evaluate(p).psi, fast.evaluate(p).psi);
            assert!(
                (r - f).abs() / r < 0.25,
                "{name} at {p:?}: reference {r}, fast {f}"
            );
        }
    }
}
