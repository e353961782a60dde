//! Controllers: as a scenario names them (`[robots.controller]`), what they see at a control
//! tick, and the running controller that turns it into a velocity command.

pub use super::drive::ControlInput;
use super::drive::DriveCommand;
use super::explorer::{ExploreParams, Explorer, Region};
use super::kind::RobotKind;
use super::waypoints::{WaypointFollower, WaypointParams};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

/// A controller as written in a scenario (`[robots.controller]`, `kind = "explore"` …).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum ControllerSpec {
    /// Frontier exploration on the robot's own map.
    Explore(ExploreParams),
    /// Follow world waypoints.
    Waypoints(WaypointParams),
    /// Stand still (the robot still scans and maps).
    Idle,
}

impl Default for ControllerSpec {
    fn default() -> Self {
        ControllerSpec::Explore(ExploreParams::default())
    }
}

/// A running controller.
#[derive(Debug, Clone)]
pub enum Controller {
    /// Frontier explorer.
    Explore(Box<Explorer>),
    /// Waypoint follower.
    Waypoints(Box<WaypointFollower>),
    /// Stands still.
    Idle,
}

impl Controller {
    /// A controller for a robot of `kind`, from its spec.
    pub fn new(
        spec: &ControllerSpec,
        kind: RobotKind,
        region: Option<Region>,
        rng: ChaCha8Rng,
    ) -> Self {
        match spec {
            ControllerSpec::Explore(p) => {
                Controller::Explore(Box::new(Explorer::new(p.clone(), kind, region, rng)))
            }
            ControllerSpec::Waypoints(p) => {
                Controller::Waypoints(Box::new(WaypointFollower::new(p.clone(), rng)))
            }
            ControllerSpec::Idle => Controller::Idle,
        }
    }

    /// The command for this tick.
    pub fn command(&mut self, input: &ControlInput) -> DriveCommand {
        match self {
            Controller::Explore(e) => e.command(input),
            Controller::Waypoints(w) => w.command(input),
            Controller::Idle => DriveCommand::default(),
        }
    }
}
