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

/// Where the N-map merge puts each map (see [`place`]).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Placements {
    /// Per map its pose in map 0's frame, if merged.
    pub transforms: Vec<Option<Pose2>>,
    /// Per merged map the index (in the pairs) of the match that placed it.
    pub placed_by: Vec<Option<usize>>,
    /// Per merged map the confidence of its placement: the product of the confidences of
    /// the matches that chain it to map 0 (1 for map 0). Each link must be right for the
    /// map to be, and the matches are judged on separate evidence.
    pub chain_confidence: Vec<f64>,
    /// Per merged map that other merged maps accept elsewhere: which, and how sure the
    /// placement is against them.
    pub notes: Vec<Option<String>>,
    /// The order the maps joined, map 0 first.
    pub order: Vec<usize>,
    /// The maps refused although a merged map accepts them — ambiguous or contradicted:
    /// the placement, why, and the match.
    pub refused: Vec<Option<(Pose2, String, usize)>>,
}

/// ω, overlap fraction (of the smaller map) and overlap cells of maps `i < j` with `j` at
/// `pose` in `i`'s frame: what [`place`] checks a placement with.
type PairCheck<'a> = dyn Fn(usize, usize, &Pose2) -> (f64, f64, usize) + 'a;

/// The first merged map (`transforms`) not in `judged` (the maps whose accepted matches
/// with `new` are weighed by the placement: each was judged on its own evidence) that map
/// `new` at `t` (in map 0's frame) contradicts, with ω and the overlap in cells: where the overlap meets the
/// acceptance's minimum, ω must reach [`AcceptanceOptions::min_consistency_omega`]; `None`
/// when `t` agrees with every other merged map.
fn disagreement(
    new: usize,
    judged: &[usize],
    t: &Pose2,
    transforms: &[Option<Pose2>],
    check: &PairCheck,
    acc: &AcceptanceOptions,
) -> Option<(usize, f64, usize)> {
    transforms.iter().enumerate().find_map(|(m, tm)| {
        if judged.contains(&m) {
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

/// Places the maps by the accepted `pairs`, the most confident placement first: the open
/// match (between a merged and an unmerged map) whose chain confidence — the merged map's
/// [`Placements::chain_confidence`] times the match's confidence — is highest, while it is at
/// least the acceptance's `min_confidence` (a map reached only through weaker chains is not
/// merged). `centres[k]` is map k's centre in its own frame, where the placements two
/// matches imply are compared.
///
/// When merged maps accept the map at places more than the acceptance's disagreement bounds
/// apart, at most one place is right: the most confident chain's place is taken with the
/// probability that it is the right one given that they disagree (each place's chain
/// confidence `c`, `P = c₁ Π(1 − cₖ) / (Σᵢ cᵢ Πₖ≠ᵢ(1 − cₖ) + Π(1 − cₖ))`), and the map is
/// declined as ambiguous when that is below `min_confidence`. A placement must then agree
/// with every other merged map it overlaps ([`disagreement`], measured by `check`): a map a
/// wrong match would put over another merged map's different rooms is declined as
/// contradicted.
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
    let mut chain = vec![0.0; n];
    chain[0] = 1.0;
    let mut notes: Vec<Option<String>> = vec![None; n];
    let mut order = vec![0];
    // Maps refused although a merged map accepts them (placed differently by two merged maps,
    // or contradicted by one): (the placement, why, the match), never merged.
    let mut refused: Vec<Option<(Pose2, String, usize)>> = vec![None; n];
    loop {
        // The accepted match between a merged and an unmerged map with the most confident
        // chain (ties: the most agreeing cells, then the first).
        let chained = |q: &PairMatch| {
            let merged = if transforms[q.i].is_some() { q.i } else { q.j };
            chain[merged] * q.confidence
        };
        let open = |p: &&PairMatch| {
            let (a, b) = (transforms[p.i].is_some(), transforms[p.j].is_some());
            let unmerged = if a { p.j } else { p.i };
            p.accepted
                && a != b
                && refused[unmerged].is_none()
                && chained(p) >= acceptance.min_confidence
        };
        let next = pairs
            .iter()
            .enumerate()
            .filter(|(_, p)| open(p))
            .max_by(|(ka, a), (kb, b)| {
                chained(a)
                    .total_cmp(&chained(b))
                    .then(a.agreeing_cells().total_cmp(&b.agreeing_cells()))
                    .then(kb.cmp(ka))
            });
        let Some((k, p)) = next else { break };
        let (new, t) = placement(p, &transforms).expect("filtered above");
        // Every other merged map that accepts it must put it in the same place.
        let (acc, centre) = (acceptance, centres[new]);
        let apart = |t: &Pose2, u: &Pose2| {
            let (d, angle) = (
                t.distance_at(u, centre),
                t.rotation_distance(u).to_degrees(),
            );
            (d > acc.max_disagreement_m || angle > acc.max_disagreement_deg).then_some((d, angle))
        };
        // Every merged map that accepts it, by place: the best match (index, placement,
        // chain confidence) of each group of placements within the disagreement bounds of
        // each other. `p` has the most confident chain of all, so it leads the first group.
        let partner_of = |q: &PairMatch| if q.i == new { q.j } else { q.i };
        let accepting: Vec<(usize, Pose2, f64)> = pairs
            .iter()
            .enumerate()
            .filter(|(_, q)| q.accepted && (q.i == new || q.j == new))
            .filter_map(|(kq, q)| {
                let (other_new, u) = placement(q, &transforms)?;
                assert_eq!(
                    other_new, new,
                    "a placement of map {new} placed map {other_new}"
                );
                Some((kq, u, chain[partner_of(q)] * q.confidence))
            })
            .collect();
        let mut groups: Vec<(usize, Pose2, f64)> = vec![(k, t, chained(p))];
        for &(kq, u, c) in &accepting {
            match groups.iter_mut().find(|g| apart(&g.1, &u).is_none()) {
                Some(g) if c > g.2 => *g = (kq, u, c),
                Some(_) => {}
                None => groups.push((kq, u, c)),
            }
        }
        let mut confidence = chained(p);
        let mut note = None;
        if groups.len() > 1 {
            // At most one place is right: the first's probability given that they disagree.
            let only = |g: usize| {
                groups.iter().enumerate().fold(1.0, |acc, (h, x)| {
                    acc * if h == g { x.2 } else { 1.0 - x.2 }
                })
            };
            let none: f64 = groups.iter().map(|x| 1.0 - x.2).product();
            let total = (0..groups.len()).map(only).sum::<f64>() + none;
            confidence = if total > 0.0 { only(0) / total } else { 0.0 };
            let other = partner_of(&pairs[groups[1].0]);
            let (d, angle) = apart(&t, &groups[1].1).expect("groups are apart");
            let why = format!(
                "map {other} accepts it {d:.2} m and {angle:.1}° elsewhere (chain confidence {:.2} against {:.2})",
                groups[1].2, groups[0].2
            );
            if confidence < acc.min_confidence {
                let partner = partner_of(p);
                refused[new] = Some((
                    t,
                    format!(
                        "ambiguous: map {partner} accepts it, but {why}: {confidence:.2} < {:.2} that the first is right",
                        acc.min_confidence
                    ),
                    k,
                ));
                continue;
            }
            note = Some(format!(
                "{why}: confidence {confidence:.2} that this one is right"
            ));
        }
        // The merged maps whose own accepted matches are weighed above are not asked again.
        let judged: Vec<usize> = accepting.iter().map(|a| partner_of(&pairs[a.0])).collect();
        if let Some((m, omega, cells)) = disagreement(new, &judged, &t, &transforms, check, acc) {
            let partner = partner_of(p);
            refused[new] = Some((
                t,
                format!(
                    "contradicted: map {partner} accepts it, but there it disagrees with merged map {m} (ω {omega:.3} over {cells} cells)"
                ),
                k,
            ));
            continue;
        }
        transforms[new] = Some(t);
        placed_by[new] = Some(k);
        chain[new] = confidence;
        notes[new] = note;
        order.push(new);
    }
    Placements {
        transforms,
        placed_by,
        chain_confidence: chain,
        notes,
        order,
        refused,
    }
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
            unfinished: None,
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
        let Placements {
            transforms,
            order,
            refused: ambiguous,
            ..
        } = place(&consistent, &centres, &acc, &no_overlap);
        assert_eq!(order, vec![0, 1, 2, 3]);
        assert!(ambiguous.iter().all(Option::is_none));
        let t = transforms[3].unwrap();
        assert!((t.x - t3.x).abs() < 1e-9 && (t.y - t3.y).abs() < 1e-9);
        let mut conflicting = consistent.clone();
        conflicting[3].pose = in_frame(t2, Pose2::new(3.0, 1.0, 0.1));
        let Placements {
            transforms,
            order,
            refused: ambiguous,
            ..
        } = place(&conflicting, &centres, &acc, &no_overlap);
        assert_eq!(order, vec![0, 1, 2]);
        assert!(transforms[3].is_none());
        let why = &ambiguous[3].as_ref().unwrap().1;
        assert!(
            why.starts_with("ambiguous: map 1 accepts it, but map 2 accepts it 2.00 m"),
            "{why}"
        );
        // Equally sure of both places, neither is taken; much surer of one, it is, at the
        // probability that it is the right one of the two: 0.95 · 0.7 / (0.95 · 0.7 + 0.3 ·
        // 0.05 + 0.05 · 0.7) = 0.9301.
        conflicting[2].confidence = 0.95;
        conflicting[3].confidence = 0.3;
        let placed = place(&conflicting, &centres, &acc, &no_overlap);
        assert_eq!(placed.order, vec![0, 1, 2, 3]);
        assert_eq!(placed.placed_by[3], Some(2));
        assert!((placed.chain_confidence[3] - 0.665 / 0.715).abs() < 1e-9);
        let note = placed.notes[3].as_deref().unwrap();
        assert!(note.starts_with("map 2 accepts it 2.00 m"), "{note}");
        conflicting[2].confidence = 1.0;
        conflicting[3].confidence = 1.0;
        // Within the bounds (0.5 m, 5°) is agreement.
        conflicting[3].pose = in_frame(t2, Pose2::new(1.3, 1.0, 0.1 + 3f64.to_radians()));
        let order = place(&conflicting, &centres, &acc, &no_overlap).order;
        assert_eq!(order, vec![0, 1, 2, 3]);
    }

    /// Maps join by the confidence of their chain to map 0, not by their match's size, and
    /// a map whose only chain is weaker than `min_confidence` is not merged.
    #[test]
    fn maps_join_by_chain_confidence() {
        let [t1, t2, t3] = TRUE_POSES;
        let (centres, acc) = ([[0.0, 0.0]; 4], AcceptanceOptions::default());
        let no_overlap = |_: usize, _: usize, _: &Pose2| (1.0, 0.0, 0);
        let with = |mut p: PairMatch, confidence: f64| {
            p.confidence = confidence;
            p
        };
        let pairs = [
            with(pair(0, 1, t1, 900), 0.6),
            with(pair(0, 2, t2, 100), 0.95),
            with(pair(1, 3, in_frame(t1, t3), 5000), 0.7),
        ];
        let placed = place(&pairs, &centres, &acc, &no_overlap);
        // Map 2 first (0.95 beats 0.6 despite fewer agreeing cells); map 3 only through map
        // 1, at 0.6 × 0.7 = 0.42 < 0.5.
        assert_eq!(placed.order, vec![0, 2, 1]);
        assert!(placed.transforms[3].is_none());
        assert!((placed.chain_confidence[1] - 0.6).abs() < 1e-12);
        assert!((placed.chain_confidence[2] - 0.95).abs() < 1e-12);
        // A stronger link to map 1 makes the chain: 0.9 × 0.7 = 0.63.
        let mut stronger = pairs.clone();
        stronger[0].confidence = 0.9;
        let placed = place(&stronger, &centres, &acc, &no_overlap);
        assert_eq!(placed.order, vec![0, 2, 1, 3]);
        assert!((placed.chain_confidence[3] - 0.63).abs() < 1e-12);
        assert_eq!(placed.placed_by[3], Some(2));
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

    /// Of two conflicting placements the more confident one is weighed, and it must agree
    /// with every merged map that has no accepted match with the map: a wrong one that map 0
    /// contradicts is declined, a right one is taken.
    #[test]
    fn placements_are_checked_against_every_merged_map() {
        let [t1, t2, t3] = TRUE_POSES;
        let (centres, acc) = ([[0.0, 0.0]; 4], AcceptanceOptions::default());
        let check = knowing(t3, [Pose2::IDENTITY, t1, t2]);
        let wrong = Pose2::new(3.0, 1.0, 0.1);
        let with = |mut p: PairMatch, confidence: f64| {
            p.confidence = confidence;
            p
        };
        // Map 1's match is wrong and the surer one; map 0 contradicts it.
        let pairs = [
            pair(0, 1, t1, 900),
            pair(0, 2, t2, 800),
            with(pair(1, 3, in_frame(t1, wrong), 700), 0.9),
            with(pair(2, 3, in_frame(t2, t3), 600), 0.6),
        ];
        let placed = place(&pairs, &centres, &acc, &check);
        assert_eq!(placed.order, vec![0, 1, 2]);
        let why = &placed.refused[3].as_ref().unwrap().1;
        assert!(why.starts_with("contradicted: map 1 accepts it"), "{why}");
        // Map 2's right match the surer one: taken, at 0.9 · 0.4 / (0.36 + 0.06 + 0.04).
        let mut surer = pairs.clone();
        surer[2].confidence = 0.6;
        surer[3].confidence = 0.9;
        let Placements {
            transforms,
            placed_by,
            chain_confidence,
            order,
            refused: ambiguous,
            ..
        } = place(&surer, &centres, &acc, &check);
        assert_eq!(order, vec![0, 1, 2, 3]);
        assert!(ambiguous[3].is_none());
        assert_eq!(placed_by[3], Some(3));
        assert!((chain_confidence[3] - 0.36 / 0.46).abs() < 1e-9);
        let t = transforms[3].unwrap();
        assert!((t.x - t3.x).abs() < 1e-9 && (t.y - t3.y).abs() < 1e-9);
        // Only the wrong match accepted: map 0 contradicts the placement.
        let mut lone = pairs.clone();
        lone[3].accepted = false;
        let Placements {
            transforms,
            order,
            refused: ambiguous,
            ..
        } = place(&lone, &centres, &acc, &check);
        assert_eq!(order, vec![0, 1, 2]);
        assert!(transforms[3].is_none());
        let why = &ambiguous[3].as_ref().unwrap().1;
        assert!(why.starts_with("contradicted: map 1 accepts it"), "{why}");
        assert!(why.contains("merged map 0 (ω 0.850"), "{why}");
        // Too little overlap to judge is no contradiction.
        let blind = |_: usize, _: usize, _: &Pose2| (0.5, 0.01, 50);
        let order = place(&lone, &centres, &acc, &blind).order;
        assert_eq!(order, vec![0, 1, 2, 3]);
    }
}
