//! N maps: where each accepted match places a map in map 0's frame, and whether the
//! placements of one map agree with each other and with every merged map it overlaps.

use super::{AcceptanceOptions, MapOutcome, PairMatch};
use crate::geometry::Pose2;

/// The outcome of a declined map whose best match is `p`: at `transform`, because `reason`.
pub(super) fn declined(p: &PairMatch, transform: Pose2, reason: String) -> MapOutcome {
    MapOutcome {
        transform,
        accepted: false,
        omega: p.evaluation.omega,
        psi: p.evaluation.psi,
        overlap: p.overlap_fraction,
        matched_to: None,
        runner_up_margin: p.runner_up_margin,
        confidence: p.confidence,
        reason,
    }
}

/// The map `p` places and its pose in map 0's frame, if exactly one of `p`'s maps is
/// merged (`transforms`: the merged maps' poses in map 0's frame).
fn placement(p: &PairMatch, transforms: &[Option<Pose2>]) -> Option<(usize, Pose2)> {
    match (transforms[p.i], transforms[p.j]) {
        // Pose of j in 0 = (pose of i in 0) ∘ (pose of j in i).
        (Some(ti), None) => Some((p.j, ti.compose(&p.pose))),
        (None, Some(tj)) => Some((p.i, tj.compose(&p.pose.inverse()))),
        _ => None,
    }
}

/// Where the N-map merge puts each map: per map its pose in map 0's frame (if merged), the
/// match that placed it, the order maps joined, and the maps refused although a merged map
/// accepts them — ambiguous or contradicted (the placement, why, the match); `centres[k]` is map k's centre in its own frame, where the
/// placements two matches imply are compared (see the module docs).
type Placements = (
    Vec<Option<Pose2>>,
    Vec<Option<usize>>,
    Vec<usize>,
    Vec<Option<(Pose2, String, usize)>>,
);

/// ω, overlap fraction (of the smaller map) and overlap cells of maps `i < j` with `j` at
/// `pose` in `i`'s frame: what [`place`] checks a placement with.
type PairCheck<'a> = dyn Fn(usize, usize, &Pose2) -> (f64, f64, usize) + 'a;

/// The first merged map (`transforms`) other than `partner` (the map whose accepted match
/// puts it there: that match was judged on its own evidence) that map `new` at `t` (in map
/// 0's frame) contradicts, with ω and the overlap in cells: where the overlap meets the
/// acceptance's minimum, ω must reach [`AcceptanceOptions::min_consistency_omega`]; `None`
/// when `t` agrees with every other merged map.
fn disagreement(
    (new, partner): (usize, usize),
    t: &Pose2,
    transforms: &[Option<Pose2>],
    check: &PairCheck,
    acc: &AcceptanceOptions,
) -> Option<(usize, f64, usize)> {
    transforms.iter().enumerate().find_map(|(m, tm)| {
        if m == partner {
            return None;
        }
        let tm = tm.as_ref()?;
        let (omega, fraction, cells) = if m < new {
            check(m, new, &tm.inverse().compose(t))
        } else {
            check(new, m, &t.inverse().compose(tm))
        };
        let judged = fraction >= acc.min_overlap && cells >= acc.min_overlap_cells;
        (judged && omega < acc.min_consistency_omega).then_some((m, omega, cells))
    })
}

/// Places the maps by the accepted `pairs`, most confident first (see [`Placements`]).
///
/// A placement must agree with every merged map it overlaps, not only with the map whose
/// match placed it ([`disagreement`], measured by `check`): a map a wrong match would put
/// over another merged map's different rooms is declined. When two accepted matches place a
/// map more than the acceptance's disagreement apart, one of them is wrong: the map goes
/// where exactly one of them agrees with every merged map, and is declined as ambiguous when
/// both or neither do.
pub(super) fn place(
    pairs: &[PairMatch],
    centres: &[[f64; 2]],
    acceptance: &AcceptanceOptions,
    check: &PairCheck,
) -> Placements {
    let n = centres.len();
    let mut transforms: Vec<Option<Pose2>> = vec![None; n];
    let mut placed_by: Vec<Option<usize>> = vec![None; n];
    transforms[0] = Some(Pose2::IDENTITY);
    let mut order = vec![0];
    // Maps refused although a merged map accepts them (placed differently by two merged maps,
    // or contradicted by one): (the placement, why, the match), never merged.
    let mut refused: Vec<Option<(Pose2, String, usize)>> = vec![None; n];
    loop {
        // The most confident accepted match between a merged and an unmerged map.
        let open = |p: &&PairMatch| {
            let (a, b) = (transforms[p.i].is_some(), transforms[p.j].is_some());
            let unmerged = if a { p.j } else { p.i };
            p.accepted && a != b && refused[unmerged].is_none()
        };
        let next = pairs
            .iter()
            .enumerate()
            .filter(|(_, p)| open(p))
            .max_by(|(ka, a), (kb, b)| {
                a.agreeing_cells()
                    .total_cmp(&b.agreeing_cells())
                    .then(kb.cmp(ka))
            });
        let Some((k, p)) = next else { break };
        let (new, t) = placement(p, &transforms).expect("filtered above");
        // Every other merged map that accepts it must put it in the same place.
        let (acc, centre) = (acceptance, centres[new]);
        let apart = |t: &Pose2, u: &Pose2| {
            let (a, b) = (t.apply(centre), u.apply(centre));
            let d = (a[0] - b[0]).hypot(a[1] - b[1]);
            let angle = t.rotation_distance(u).to_degrees();
            (d > acc.max_disagreement_m || angle > acc.max_disagreement_deg).then_some((d, angle))
        };
        let conflicts: Vec<(usize, usize, Pose2, f64, f64)> = pairs
            .iter()
            .enumerate()
            .filter(|(_, q)| q.accepted && (q.i == new || q.j == new))
            .filter_map(|(kq, q)| {
                let (other_new, u) = placement(q, &transforms)?;
                assert_eq!(
                    other_new, new,
                    "a placement of map {new} placed map {other_new}"
                );
                let (d, angle) = apart(&t, &u)?;
                Some((kq, if q.i == new { q.j } else { q.i }, u, d, angle))
            })
            .collect();
        let mut chosen = (k, t);
        if conflicts.is_empty() {
            let partner = if p.i == new { p.j } else { p.i };
            if let Some((m, omega, cells)) =
                disagreement((new, partner), &t, &transforms, check, acc)
            {
                refused[new] = Some((
                    t,
                    format!(
                        "contradicted: map {partner} accepts it, but there it disagrees with merged map {m} (ω {omega:.3} over {cells} cells)"
                    ),
                    k,
                ));
                continue;
            }
        } else {
            let (other, d, angle) = (conflicts[0].1, conflicts[0].3, conflicts[0].4);
            // The placements that agree with every merged map, one per distinct place.
            let mut fitting: Vec<(usize, Pose2)> = Vec::new();
            let candidates = std::iter::once((k, t)).chain(conflicts.iter().map(|c| (c.0, c.2)));
            for (kc, u) in candidates {
                let q = &pairs[kc];
                let partner = if q.i == new { q.j } else { q.i };
                if fitting.iter().all(|(_, f)| apart(f, &u).is_some())
                    && disagreement((new, partner), &u, &transforms, check, acc).is_none()
                {
                    fitting.push((kc, u));
                }
            }
            if fitting.len() == 1 {
                chosen = fitting[0];
            } else {
                let partner = if p.i == new { p.j } else { p.i };
                let verdict = if fitting.is_empty() {
                    "neither agrees with every merged map"
                } else {
                    "both agree with every merged map"
                };
                refused[new] = Some((
                    t,
                    format!(
                        "ambiguous: maps {partner} and {other} both accept it but place it {d:.2} m and {angle:.1}° apart, and {verdict}"
                    ),
                    k,
                ));
                continue;
            }
        }
        transforms[new] = Some(chosen.1);
        placed_by[new] = Some(chosen.0);
        order.push(new);
    }
    (transforms, placed_by, order, refused)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::merge::evidence::Evidence;
    use crate::metric::Evaluation;

    fn pair(i: usize, j: usize, pose: Pose2, agreeing: usize) -> PairMatch {
        PairMatch {
            i,
            j,
            pose,
            evaluation: Evaluation {
                psi: 1.0,
                omega: 1.0,
                overlap: agreeing,
            },
            overlap_fraction: 0.5,
            runner_up_margin: None,
            evidence: Evidence::default(),
            confidence: 1.0,
            accepted: true,
            reason: "accepted".into(),
            evaluations: 1,
            times: Default::default(),
        }
    }

    /// The poses of maps 1, 2 and 3 in map 0's frame in the placement tests.
    const TRUE_POSES: [Pose2; 3] = [
        Pose2 {
            x: 2.0,
            y: 0.0,
            theta: 0.3,
        },
        Pose2 {
            x: 0.0,
            y: 3.0,
            theta: -0.2,
        },
        Pose2 {
            x: 1.0,
            y: 1.0,
            theta: 0.1,
        },
    ];

    /// `t` (in map 0's frame) in the frame of a map at `of`.
    fn in_frame(of: Pose2, t: Pose2) -> Pose2 {
        of.inverse().compose(&t)
    }

    /// Maps 1 and 2 placed by their most confident matches; map 3, which map 1 and map 2
    /// accept at places 2 m apart, is declined as ambiguous; consistent matches are fine.
    #[test]
    fn a_map_two_merged_maps_place_differently_is_declined() {
        let [t1, t2, t3] = TRUE_POSES;
        let (centres, acc) = ([[0.0, 0.0]; 4], AcceptanceOptions::default());
        // No check can tell the placements apart: both agree with every merged map.
        let no_overlap = |_: usize, _: usize, _: &Pose2| (1.0, 0.0, 0);
        let consistent = [
            pair(0, 1, t1, 900),
            pair(0, 2, t2, 800),
            pair(1, 3, in_frame(t1, t3), 700),
            pair(2, 3, in_frame(t2, t3), 600),
        ];
        let (transforms, _, order, ambiguous) = place(&consistent, &centres, &acc, &no_overlap);
        assert_eq!(order, vec![0, 1, 2, 3]);
        assert!(ambiguous.iter().all(Option::is_none));
        let t = transforms[3].unwrap();
        assert!((t.x - t3.x).abs() < 1e-9 && (t.y - t3.y).abs() < 1e-9);
        let mut conflicting = consistent.clone();
        conflicting[3].pose = in_frame(t2, Pose2::new(3.0, 1.0, 0.1));
        let (transforms, _, order, ambiguous) = place(&conflicting, &centres, &acc, &no_overlap);
        assert_eq!(order, vec![0, 1, 2]);
        assert!(transforms[3].is_none());
        let why = &ambiguous[3].as_ref().unwrap().1;
        assert!(
            why.contains("maps 1 and 2") && why.contains("2.00 m"),
            "{why}"
        );
        // Within the bounds (0.5 m, 5°) is agreement.
        conflicting[3].pose = in_frame(t2, Pose2::new(1.3, 1.0, 0.1 + 3f64.to_radians()));
        let (_, _, order, _) = place(&conflicting, &centres, &acc, &no_overlap);
        assert_eq!(order, vec![0, 1, 2, 3]);
    }

    /// A check that knows where map 3 truly is (`t3`): ω 0.95 there against every map, 0.85
    /// anywhere else (with overlap enough to judge); maps 0–2 agree wherever they are placed.
    fn knowing(
        t3: Pose2,
        transforms: [Pose2; 3],
    ) -> impl Fn(usize, usize, &Pose2) -> (f64, f64, usize) {
        move |i, j, pose| {
            if i != 3 && j != 3 {
                return (0.95, 0.5, 5000);
            }
            // The pose of map 3 in map 0's frame that this relative pose implies.
            let implied = if j == 3 {
                transforms[i].compose(pose)
            } else {
                transforms[j].compose(&pose.inverse())
            };
            let right = (implied.x - t3.x).hypot(implied.y - t3.y) < 0.1;
            (if right { 0.95 } else { 0.85 }, 0.5, 5000)
        }
    }

    /// Of two conflicting placements the one that agrees with every merged map wins, even
    /// when it comes from the less confident match; a placement contradicted by a merged map
    /// other than the one that placed it is declined.
    #[test]
    fn placements_are_checked_against_every_merged_map() {
        let [t1, t2, t3] = TRUE_POSES;
        let (centres, acc) = ([[0.0, 0.0]; 4], AcceptanceOptions::default());
        let check = knowing(t3, [Pose2::IDENTITY, t1, t2]);
        let wrong = Pose2::new(3.0, 1.0, 0.1);
        // Map 1's (more confident) match is wrong, map 2's right.
        let pairs = [
            pair(0, 1, t1, 900),
            pair(0, 2, t2, 800),
            pair(1, 3, in_frame(t1, wrong), 700),
            pair(2, 3, in_frame(t2, t3), 600),
        ];
        let (transforms, placed_by, order, ambiguous) = place(&pairs, &centres, &acc, &check);
        assert_eq!(order, vec![0, 1, 2, 3]);
        assert!(ambiguous[3].is_none());
        assert_eq!(placed_by[3], Some(3));
        let t = transforms[3].unwrap();
        assert!((t.x - t3.x).abs() < 1e-9 && (t.y - t3.y).abs() < 1e-9);
        // Only the wrong match accepted: map 0 contradicts the placement.
        let mut lone = pairs.clone();
        lone[3].accepted = false;
        let (transforms, _, order, ambiguous) = place(&lone, &centres, &acc, &check);
        assert_eq!(order, vec![0, 1, 2]);
        assert!(transforms[3].is_none());
        let why = &ambiguous[3].as_ref().unwrap().1;
        assert!(why.starts_with("contradicted: map 1 accepts it"), "{why}");
        assert!(why.contains("merged map 0 (ω 0.850"), "{why}");
        // Too little overlap to judge is no contradiction.
        let blind = |_: usize, _: usize, _: &Pose2| (0.5, 0.01, 50);
        let (_, _, order, _) = place(&lone, &centres, &acc, &blind);
        assert_eq!(order, vec![0, 1, 2, 3]);
    }
}
