//! The reference ψ: the paper's definition (section 3 with eq. 2) taken literally, O(N·M)
//! per evaluation: m2 resampled into m1's domain, four distance maps, four means.

use super::{CLASSES, Evaluation, Objective, empty_class_penalty, ratio};
use crate::geometry::Pose2;
use crate::grid::{BeliefGrid, CellClass};
use crate::metric::MetricError;
use crate::metric::distance::{DistanceKind, DistanceMap};

/// The paper's ψ taken literally (section 3 with eq. 2), and ω, at `pose` of m2 in m1.
/// O(N·M) per call: the oracle for tests, and the ψ reported in Table 1 style.
pub fn psi_reference(
    m1: &BeliefGrid,
    m2: &BeliefGrid,
    pose: &Pose2,
    kind: DistanceKind,
) -> Result<Evaluation, MetricError> {
    psi_reference_truncated(m1, m2, pose, kind, f32::INFINITY)
}

/// [`psi_reference`] with every per-cell distance capped at `cap` cells (truncated ψ).
pub fn psi_reference_truncated(
    m1: &BeliefGrid,
    m2: &BeliefGrid,
    pose: &Pose2,
    kind: DistanceKind,
    cap: f32,
) -> Result<Evaluation, MetricError> {
    crate::metric::check_pair(m1, m2)?;
    let moved = move_into_domain(m1, m2, pose);
    let (w, h) = (m1.width(), m1.height());
    let penalty = empty_class_penalty(m1).min(cap as f64);
    let mut psi = 0.0;
    for class in CLASSES {
        let in1: Vec<bool> = m1
            .cells()
            .iter()
            .map(|&v| CellClass::of(v) == class)
            .collect();
        let in2: Vec<bool> = moved.iter().map(|&v| CellClass::of(v) == class).collect();
        let d1 = DistanceMap::of_targets(w, h, &in1, kind).truncated(cap);
        let d2 = DistanceMap::of_targets(w, h, &in2, kind).truncated(cap);
        psi += mean_distance(&in1, &d2, penalty) + mean_distance(&in2, &d1, penalty);
    }
    let (mut agree, mut overlap) = (0usize, 0usize);
    for (&a, &b) in m1.cells().iter().zip(&moved) {
        if a != 0 && b != 0 {
            overlap += 1;
            agree += usize::from((a > 0) == (b > 0));
        }
    }
    Ok(Evaluation {
        psi,
        omega: ratio(agree, overlap),
        overlap,
    })
}

/// `T_pose(m2)` on m1's domain (eq. 2): every cell of m1's grid takes the belief of the m2
/// cell its centre falls in under the inverse pose, or 0 where that is off m2.
pub fn move_into_domain(m1: &BeliefGrid, m2: &BeliefGrid, pose: &Pose2) -> Vec<i16> {
    let inv = pose.inverse();
    let mut out = Vec::with_capacity(m1.width() * m1.height());
    for j in 0..m1.height() {
        for i in 0..m1.width() {
            let q = inv.apply(m1.cell_center(i, j));
            out.push(m2.cell_at(q).map_or(0, |(a, b)| m2.get(a, b)));
        }
    }
    out
}

fn mean_distance(from: &[bool], to: &DistanceMap, penalty: f64) -> f64 {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for (&f, &d) in from.iter().zip(to.values()) {
        if f {
            sum += d as f64;
            n += 1;
        }
    }
    match n {
        0 => 0.0,
        _ if sum.is_infinite() => penalty,
        _ => sum / n as f64,
    }
}

/// The reference evaluator as an [`Objective`] (slow: for tests and Table 1 reports).
#[derive(Debug, Clone)]
pub struct ReferencePsi {
    m1: BeliefGrid,
    m2: BeliefGrid,
    kind: DistanceKind,
    cap: f32,
}

impl ReferencePsi {
    /// Checks the pair once so that evaluations cannot fail.
    pub fn new(m1: &BeliefGrid, m2: &BeliefGrid, kind: DistanceKind) -> Result<Self, MetricError> {
        Self::truncated(m1, m2, kind, f32::INFINITY)
    }

    /// The reference evaluator of truncated ψ (distances capped at `cap` cells).
    pub fn truncated(
        m1: &BeliefGrid,
        m2: &BeliefGrid,
        kind: DistanceKind,
        cap: f32,
    ) -> Result<Self, MetricError> {
        crate::metric::check_pair(m1, m2)?;
        Ok(ReferencePsi {
            m1: m1.clone(),
            m2: m2.clone(),
            kind,
            cap,
        })
    }
}

impl Objective for ReferencePsi {
    fn evaluate(&self, pose: &Pose2) -> Evaluation {
        psi_reference_truncated(&self.m1, &self.m2, pose, self.kind, self.cap)
            .expect("the pair was checked when the evaluator was built")
    }
}
