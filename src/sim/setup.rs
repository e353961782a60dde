//! What a run needs: the world, the robots with their sensors and controllers, the rates,
//! the mapping parameters and the seed. Scenario files are read into a [`SimSetup`];
//! [`simulate`](super::simulate) runs one.

use super::mapping::MappingParams;
use super::robot::{ControllerSpec, Region, RobotKind};
use super::sensors::SensorParams;
use super::world::World;
use crate::geometry::Pose2;

/// One robot of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSpec {
    /// Unique name.
    pub name: String,
    /// Design.
    pub kind: RobotKind,
    /// True start pose in the world.
    pub start: Pose2,
    /// Controller.
    pub controller: ControllerSpec,
    /// The operator's assignment for the explorer, world metres.
    pub region: Option<Region>,
    /// How long it runs, seconds.
    pub duration_s: f64,
    /// Its sensors.
    pub sensors: SensorParams,
}

/// Everything a run needs (see the [`sim`](super) docs for the schedule it follows).
#[derive(Debug, Clone, PartialEq)]
pub struct SimSetup {
    /// The world.
    pub world: World,
    /// Seed of every random stream.
    pub seed: u64,
    /// Physics rate, Hz.
    pub physics_hz: f64,
    /// Laser (and control) rate, Hz.
    pub laser_hz: f64,
    /// Period of map snapshots for observers, seconds.
    pub snapshot_period_s: f64,
    /// The robots (map 0 is the first).
    pub robots: Vec<RobotSpec>,
    /// Mapping parameters.
    pub mapping: MappingParams,
}

impl SimSetup {
    /// When the last robot stops, seconds.
    pub fn end_s(&self) -> f64 {
        self.robots.iter().map(|r| r.duration_s).fold(0.0, f64::max)
    }
}
