//! Driving: the velocity command, the steering law toward a point, and the monitor that
//! decides when a robot commanded forward is stuck (no progress, or touching something).

use crate::geometry::{Pose2, wrap_angle};
use crate::grid::BeliefGrid;
use crate::sim::mapping::MapChanges;
use crate::sim::norm;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// What a controller sees at a control tick.
#[derive(Debug, Clone, Copy)]
pub struct ControlInput<'a> {
    /// Simulated time, seconds.
    pub t: f64,
    /// The robot's estimated pose in its map frame.
    pub estimate: Pose2,
    /// The robot's true pose in the world.
    pub truth: Pose2,
    /// The robot's map.
    pub map: &'a BeliefGrid,
    /// Where `map` has changed: the record of the mapper writing it.
    pub changes: &'a MapChanges,
    /// The true pose of the map frame in the world (for region tests only).
    pub map_in_world: Pose2,
    /// Whether the body touches a wall or another robot.
    pub in_contact: bool,
}

/// A velocity command: forward speed (m/s) and turn rate (rad/s, counter-clockwise).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DriveCommand {
    /// Forward speed, m/s.
    pub v: f64,
    /// Turn rate, rad/s.
    pub omega: f64,
}

/// Watches progress and contact; decides when the robot is stuck.
#[derive(Debug, Clone, Default)]
pub(super) struct StuckMonitor {
    /// (time, estimated position) when forward motion was last commanded from rest/progress.
    anchor: Option<(f64, [f64; 2])>,
    contact_since: Option<f64>,
    backoff_until: f64,
    backoff_omega: f64,
}

impl StuckMonitor {
    pub(super) fn backing_off(&self, t: f64) -> Option<DriveCommand> {
        (t < self.backoff_until).then_some(DriveCommand {
            v: -0.15,
            omega: self.backoff_omega,
        })
    }

    /// Updates with the last command; true if the robot is stuck now.
    pub(super) fn stuck(
        &mut self,
        input: &ControlInput,
        last: DriveCommand,
        stuck_time: f64,
        contact_time: f64,
    ) -> bool {
        let t = input.t;
        let p = [input.estimate.x, input.estimate.y];
        if input.in_contact {
            let since = *self.contact_since.get_or_insert(t);
            if t - since >= contact_time {
                return true;
            }
        } else {
            self.contact_since = None;
        }
        if last.v > 0.02 {
            match self.anchor {
                None => self.anchor = Some((t, p)),
                Some((t0, p0)) => {
                    if norm(p[0] - p0[0], p[1] - p0[1]) > 0.05 {
                        self.anchor = Some((t, p));
                    } else if t - t0 >= stuck_time {
                        return true;
                    }
                }
            }
        } else {
            self.anchor = None;
        }
        false
    }

    pub(super) fn start_backoff(&mut self, t: f64, duration: f64, rng: &mut ChaCha8Rng) {
        self.backoff_until = t + duration;
        self.backoff_omega = if rng.random::<bool>() { 0.7 } else { -0.7 };
        self.anchor = None;
        self.contact_since = None;
    }
}

/// Steering toward a point: turn in place when far off, otherwise drive while turning.
pub(super) fn steer(
    from: &Pose2,
    to: [f64; 2],
    max_v: f64,
    max_w: f64,
    slow_within: f64,
) -> DriveCommand {
    let dx = to[0] - from.x;
    let dy = to[1] - from.y;
    let err = wrap_angle(libm::atan2(dy, dx) - from.theta);
    let omega = (2.0 * err).clamp(-max_w, max_w);
    let v = if err.abs() > 0.7 {
        0.0
    } else {
        let dist = norm(dx, dy);
        max_v * libm::cos(err) * (dist / slow_within).clamp(0.3, 1.0)
    };
    DriveCommand { v, omega }
}
