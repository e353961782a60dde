//! Robots: the paper's two designs as rapier2d dynamic bodies with differential drive, and
//! their controllers — a waypoint follower and a frontier explorer working on the robot's own
//! map.
//!
//! Footprints (paper, section 4.1): papa goose 0.45 m long × 0.40 m wide, six wheels; mama
//! goose 0.40 m × 0.30 m, tracked. A body is driven by setting its linear velocity (along its
//! true heading) and angular velocity every physics step from the commanded `(v, ω)`; walls
//! and the other robot stop it through contacts, so it never passes through them.
//!
//! One file per part: [`kind`] holds the two designs' footprints and masses, [`drive`] the
//! velocity command with the steering law and stuck detection both controllers use,
//! [`controller`] the controller as a scenario names it and as it runs, [`explorer`] the
//! frontier explorer and [`waypoints`] the waypoint follower.

pub mod controller;
pub mod drive;
pub mod explorer;
pub mod kind;
pub mod waypoints;

pub use controller::{ControlInput, Controller, ControllerSpec};
pub use drive::DriveCommand;
pub use explorer::{ExploreParams, Explorer, Region};
pub use kind::RobotKind;
pub use waypoints::{WaypointFollower, WaypointParams};
