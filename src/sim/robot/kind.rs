//! The paper's two robot designs (section 4.1): footprint, wheel track and mass.

use serde::Deserialize;

/// The two robot designs of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RobotKind {
    /// Papa goose: six wheels, 0.45 × 0.40 m.
    Papa,
    /// Mama goose: tracked, 0.40 × 0.30 m.
    Mama,
}

impl RobotKind {
    /// Its name as in scenario files: `papa` or `mama`.
    pub fn name(self) -> &'static str {
        match self {
            RobotKind::Papa => "papa",
            RobotKind::Mama => "mama",
        }
    }

    /// Footprint `[length along the heading, width]`, metres.
    pub fn footprint_m(self) -> [f64; 2] {
        match self {
            RobotKind::Papa => [0.45, 0.40],
            RobotKind::Mama => [0.40, 0.30],
        }
    }

    /// Half the footprint, metres.
    pub fn half_extents_m(self) -> [f64; 2] {
        let f = self.footprint_m();
        [f[0] / 2.0, f[1] / 2.0]
    }

    /// Distance between the left and right wheels (tracks), metres.
    pub fn track_m(self) -> f64 {
        match self {
            RobotKind::Papa => 0.36,
            RobotKind::Mama => 0.26,
        }
    }

    /// Mass, kilograms.
    pub fn mass_kg(self) -> f64 {
        match self {
            RobotKind::Papa => 25.0,
            RobotKind::Mama => 15.0,
        }
    }
}
