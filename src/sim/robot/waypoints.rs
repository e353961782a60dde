//! The waypoint follower: drives to world waypoints in turn, steering by the robot's true
//! pose.

use super::drive::{ControlInput, DriveCommand, StuckMonitor, steer};
use crate::sim::norm;
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

/// Parameters of the waypoint follower. It steers by the robot's *true* pose (a teleoperator
/// watching the arena), so scripted paths are followed exactly while odometry drifts.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WaypointParams {
    /// Waypoints, world metres.
    pub points: Vec<[f64; 2]>,
    /// Start over after the last waypoint.
    pub repeat: bool,
    /// A waypoint closer than this is reached, metres.
    pub tolerance_m: f64,
    /// Top speed, m/s.
    pub max_speed_mps: f64,
    /// Top turn rate, rad/s.
    pub max_turn_rps: f64,
    /// A waypoint not reached in this time is skipped, seconds.
    pub give_up_s: f64,
}

impl Default for WaypointParams {
    fn default() -> Self {
        WaypointParams {
            points: Vec::new(),
            repeat: false,
            tolerance_m: 0.15,
            max_speed_mps: 0.3,
            max_turn_rps: 1.0,
            give_up_s: 60.0,
        }
    }
}

/// The waypoint follower (see [`WaypointParams`]).
#[derive(Debug, Clone)]
pub struct WaypointFollower {
    params: WaypointParams,
    next: usize,
    since: f64,
    monitor: StuckMonitor,
    last: DriveCommand,
    rng: ChaCha8Rng,
}

impl WaypointFollower {
    pub(super) fn new(params: WaypointParams, rng: ChaCha8Rng) -> Self {
        WaypointFollower {
            params,
            next: 0,
            since: 0.0,
            monitor: StuckMonitor::default(),
            last: DriveCommand::default(),
            rng,
        }
    }

    /// Index of the waypoint being driven to (= number of waypoints when finished).
    pub fn next_waypoint(&self) -> usize {
        self.next
    }

    pub(super) fn command(&mut self, input: &ControlInput) -> DriveCommand {
        let cmd = self.decide(input);
        self.last = cmd;
        cmd
    }

    fn decide(&mut self, input: &ControlInput) -> DriveCommand {
        let t = input.t;
        let n = self.params.points.len();
        if let Some(c) = self.monitor.backing_off(t) {
            return c;
        }
        if self.next >= n {
            if self.params.repeat && n > 0 {
                self.next = 0;
            } else {
                return DriveCommand::default();
            }
        }
        // The follower "sees" the true pose; progress is judged on it too.
        let view = ControlInput {
            estimate: input.truth,
            ..*input
        };
        if self.monitor.stuck(&view, self.last, 3.0, 1.0) {
            self.monitor.start_backoff(t, 1.0, &mut self.rng);
            return self.monitor.backing_off(t).unwrap_or_default();
        }
        let q = self.params.points[self.next];
        let tp = input.truth;
        if norm(q[0] - tp.x, q[1] - tp.y) < self.params.tolerance_m
            || t - self.since > self.params.give_up_s
        {
            self.next += 1;
            self.since = t;
            // Drive to the next waypoint from the next tick on.
            return DriveCommand::default();
        }
        steer(
            &tp,
            q,
            self.params.max_speed_mps,
            self.params.max_turn_rps,
            0.4,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose2;
    use crate::grid::BeliefGrid;
    use crate::sim::mapping::MapChanges;
    use crate::sim::robot::{Controller, ControllerSpec, RobotKind};
    use crate::sim::sensors::{Stream, sensor_rng};

    #[test]
    fn stuck_robot_backs_off() {
        let g = BeliefGrid::new(10, 10, 0.05, [0.0, 0.0]).unwrap();
        let changes = MapChanges::everything(&g);
        let spec = ControllerSpec::Waypoints(WaypointParams {
            points: vec![[5.0, 0.0]],
            ..WaypointParams::default()
        });
        let mut c = Controller::new(
            &spec,
            RobotKind::Papa,
            None,
            sensor_rng(0, 0, Stream::Controller),
        );
        let mut backed = false;
        for k in 0..60 {
            let input = ControlInput {
                t: k as f64 * 0.1,
                estimate: Pose2::IDENTITY,
                truth: Pose2::IDENTITY,
                map: &g,
                changes: &changes,
                map_in_world: Pose2::IDENTITY,
                in_contact: false,
            };
            let cmd = c.command(&input);
            backed |= cmd.v < 0.0;
        }
        assert!(
            backed,
            "never moving while commanded forward must trigger a back-off"
        );
    }
}
