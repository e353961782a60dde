//! The physics-simulated rescue arena: robots with noisy sensors explore a rapier2d world and
//! build partial belief grids whose true relative poses are known.
//!
//! Stages, one per module: [`world`] (geometry → colliders, ground-truth grid; walls from an
//! occupancy image in [`image_walls`]), [`robot`] (bodies, drive, controllers), [`sensors`]
//! (odometry, compass, laser), [`mapping`] (scans → belief grid), [`audit`] (maps against
//! their truth). [`simulate`] runs a [`SimSetup`] ([`setup`]; scenario files are read into
//! one):
//!
//! * physics at `physics_hz` (fixed step `1/physics_hz` s); per step every active robot's body
//!   gets its commanded velocity, the world steps, and each robot's odometry integrates the
//!   body's true motion through its noisy wheels;
//! * every `round(physics_hz / laser_hz)` steps (the *laser tick*) each active robot fuses a
//!   compass reading, scans, updates its map, reports to the observer and picks its next
//!   command; trajectories are recorded at this rate;
//! * every `snapshot_period_s` the observer gets each robot's current map.
//!
//! A robot stops (no motion, no scans) after its own `duration_s`; the run ends with the last
//! robot. Everything random comes from the scenario seed (see [`sensors::sensor_rng`]), the
//! physics uses rapier's `enhanced-determinism` and our own trigonometry is `libm`'s, so a
//! scenario and seed give bit-identical maps on every machine.

pub mod audit;
pub mod image_walls;
pub mod mapping;
pub mod robot;
pub mod sensors;
pub mod setup;
pub mod world;

use crate::geometry::{Pose2, wrap_angle};
use crate::grid::BeliefGrid;
use mapping::{MapFrame, Mapper};
use rapier2d::prelude::{
    ColliderBuilder, ColliderHandle, PhysicsWorld, QueryFilter, RigidBodyBuilder, RigidBodyHandle,
    Vector,
};
use robot::{ControlInput, Controller, DriveCommand, RobotKind};
use sensors::{Compass, Laser, Odometry, Stream, sensor_rng};
use thiserror::Error;

pub use setup::{RobotSpec, SimSetup};

/// Errors of a simulation run.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SimError {
    /// The scenario cannot be simulated (normally caught by scenario validation).
    #[error("cannot simulate: {0}")]
    Invalid(String),
}

/// One laser scan of one robot, as reported to a [`SimObserver`].
#[derive(Debug, Clone, Copy)]
pub struct ScanFrame<'a> {
    /// Robot index in the scenario.
    pub robot: usize,
    /// Robot name.
    pub name: &'a str,
    /// Simulated time, seconds.
    pub t: f64,
    /// True pose of the robot in the world.
    pub truth: Pose2,
    /// Estimated pose (odometry fused with the compass) in the robot's map frame.
    pub estimate: Pose2,
    /// True pose of the robot's map frame in the world (constant over a run).
    pub map_in_world: Pose2,
    /// Measured range of each beam, metres; `None` = no return.
    pub ranges: &'a [Option<f64>],
    /// Measured hit points placed by the true sensor pose, world frame, metres (empty unless
    /// [`SimObserver::wants_scans`]).
    pub hits_world: &'a [[f64; 2]],
    /// Measured hit points placed by the estimated sensor pose, map frame, metres (empty
    /// unless [`SimObserver::wants_scans`]).
    pub hits_map: &'a [[f64; 2]],
}

/// Receives what happens during a run; every method does nothing by default, so a run with
/// [`NoObserver`] costs nothing extra.
pub trait SimObserver {
    /// Whether [`ScanFrame::hits_world`] / [`ScanFrame::hits_map`] should be computed.
    fn wants_scans(&self) -> bool {
        false
    }
    /// Once per laser tick per active robot.
    fn on_scan(&mut self, _scan: &ScanFrame) {}
    /// Every `snapshot_period_s` (and at the end) per robot: its current map.
    fn on_map(&mut self, _robot: usize, _t: f64, _map: &BeliefGrid) {}
    /// After every physics step: the time (seconds) and every robot's true pose (world).
    fn on_physics_step(&mut self, _t: f64, _true_poses: &[Pose2]) {}
    /// At every laser tick: simulated time and total duration, seconds (for progress bars).
    fn on_progress(&mut self, _t: f64, _total: f64) {}
}

/// The observer that observes nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoObserver;

impl SimObserver for NoObserver {}

/// A pose with its time stamp (seconds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stamped {
    /// Simulated time, seconds.
    pub t: f64,
    /// The pose.
    pub pose: Pose2,
}

/// What one robot produced.
#[derive(Debug, Clone)]
pub struct RobotOutput {
    /// Its name.
    pub name: String,
    /// Its design.
    pub kind: RobotKind,
    /// Its final map in its map frame (cropped to the known cells if `[mapping] crop`).
    pub map: BeliefGrid,
    /// True poses in the world, at laser rate.
    pub true_trajectory: Vec<Stamped>,
    /// Estimated poses in the map frame, at laser rate.
    pub estimated_trajectory: Vec<Stamped>,
    /// The true pose of its map frame in the world.
    pub frame_in_world: Pose2,
}

/// The result of a run: every robot's map and the ground truth.
#[derive(Debug, Clone)]
pub struct SimOutput {
    /// One entry per robot, in scenario order.
    pub robots: Vec<RobotOutput>,
    /// The world's true occupancy grid at the map resolution (world frame).
    pub truth: BeliefGrid,
    /// The seed used.
    pub seed: u64,
    /// Map resolution, metres per cell.
    pub resolution: f64,
}

impl SimOutput {
    /// The pose of map `k`'s frame in map 0's frame, `T₀⁻¹ ∘ T_k`: `p_map0 = R(θ)·p_mapk + t`
    /// (the convention of `mapmerge merge --json`). Panics if `k` is out of range.
    pub fn relative_truth(&self, k: usize) -> Pose2 {
        let t0 = self.robots[0].frame_in_world;
        let tk = self.robots[k].frame_in_world;
        compose(&inverse(&t0), &tk)
    }
}

/// `a ∘ b` with `libm` trigonometry (portable bit for bit).
pub(crate) fn compose(a: &Pose2, b: &Pose2) -> Pose2 {
    let p = apply(a, [b.x, b.y]);
    Pose2::new(p[0], p[1], wrap_angle(a.theta + b.theta))
}

/// The inverse pose with `libm` trigonometry.
pub(crate) fn inverse(a: &Pose2) -> Pose2 {
    let (s, c) = libm::sincos(a.theta);
    Pose2::new(
        -(c * a.x + s * a.y),
        s * a.x - c * a.y,
        wrap_angle(-a.theta),
    )
}

/// `R(θ)·p + t` with `libm` trigonometry.
pub(crate) fn apply(a: &Pose2, p: [f64; 2]) -> [f64; 2] {
    let (s, c) = libm::sincos(a.theta);
    [c * p[0] - s * p[1] + a.x, s * p[0] + c * p[1] + a.y]
}

/// Euclidean norm of `(x, y)` (IEEE square root, portable).
pub(crate) fn norm(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

/// Compass readings a robot averages, standing still, for its initial heading estimate.
pub const START_COMPASS_READINGS: usize = 10;

struct SimRobot {
    name: String,
    kind: RobotKind,
    body: RigidBodyHandle,
    collider: ColliderHandle,
    odometry: Odometry,
    compass: Compass,
    laser: Laser,
    mapper: Mapper,
    controller: Controller,
    /// Pose of the map frame in the estimation frame (identity for the compass frame).
    map_in_est: Pose2,
    frame_in_world: Pose2,
    end_s: f64,
    last_true: Pose2,
    command: DriveCommand,
    in_contact: bool,
    true_traj: Vec<Stamped>,
    est_traj: Vec<Stamped>,
}

fn body_pose(world: &PhysicsWorld, h: RigidBodyHandle) -> Pose2 {
    let b = &world.bodies[h];
    let t = b.translation();
    Pose2::new(t.x as f64, t.y as f64, b.rotation().angle() as f64)
}

struct ScanBuffers {
    ranges: Vec<Option<f64>>,
    hits_world: Vec<[f64; 2]>,
    hits_map: Vec<[f64; 2]>,
}

/// One laser tick for every active robot: compass, scan, map, observer, next command.
fn laser_tick(
    world: &PhysicsWorld,
    robots: &mut [SimRobot],
    t: f64,
    observer: &mut dyn SimObserver,
    bufs: &mut ScanBuffers,
    wants_scans: bool,
) {
    let ScanBuffers {
        ranges,
        hits_world,
        hits_map,
    } = bufs;
    for (k, r) in robots.iter_mut().enumerate() {
        if t > r.end_s + 1e-9 {
            r.command = DriveCommand::default();
            continue;
        }
        let truth = body_pose(world, r.body);
        let c = r.compass.read(truth.theta);
        let w = r.compass.weight;
        r.odometry.fuse_heading(c, w);
        let estimate = compose(&inverse(&r.map_in_est), &r.odometry.estimate);
        let qp = world.query_pipeline_with_filter(
            QueryFilter::default()
                .exclude_rigid_body(r.body)
                .exclude_sensors(),
        );
        let sensor_true = compose(&truth, &Pose2::new(r.laser.params.mount_x_m, 0.0, 0.0));
        r.laser.scan(&qp, &sensor_true, ranges);
        let sensor_est = compose(&estimate, &Pose2::new(r.laser.params.mount_x_m, 0.0, 0.0));
        r.mapper.integrate(
            &sensor_est,
            r.laser.directions(),
            ranges,
            r.laser.params.max_range_m,
        );
        r.true_traj.push(Stamped { t, pose: truth });
        r.est_traj.push(Stamped { t, pose: estimate });
        hits_world.clear();
        hits_map.clear();
        if wants_scans {
            for (d, rg) in r.laser.directions().iter().zip(ranges.iter()) {
                if let Some(rg) = rg {
                    let local = [d[0] * rg, d[1] * rg];
                    hits_world.push(apply(&sensor_true, local));
                    hits_map.push(apply(&sensor_est, local));
                }
            }
        }
        observer.on_scan(&ScanFrame {
            robot: k,
            name: &r.name,
            t,
            truth,
            estimate,
            map_in_world: r.frame_in_world,
            ranges,
            hits_world,
            hits_map,
        });
        let input = ControlInput {
            t,
            estimate,
            truth,
            map: r.mapper.grid(),
            changes: r.mapper.changes(),
            map_in_world: r.frame_in_world,
            in_contact: r.in_contact,
        };
        r.command = r.controller.command(&input);
    }
}

/// Runs a setup to the end; see the module docs for the schedule.
///
/// # Example
///
/// The built-in scenario (two robots in the two halves of the 10 m arena, compasses
/// calibrated +12° and −20°), 5 simulated seconds instead of 240.
///
/// ```
/// use mapmerge::scenario::Scenario;
/// use mapmerge::sim::{NoObserver, simulate};
///
/// let mut setup = Scenario::builtin_default().sim;
/// for robot in &mut setup.robots {
///     robot.duration_s = 5.0;
/// }
/// let out = simulate(&setup, &mut NoObserver)?;
/// for robot in &out.robots {
///     // A map of what the laser saw: free space and walls …
///     let counts = robot.map.counts();
///     assert!(counts.free > 1000 && counts.occupied > 50, "{}: {counts:?}", robot.name);
///     // … in a frame whose pose in the world is known: there, the robot's last estimate
///     // is near its true pose.
///     let (estimate, truth) = (
///         robot.estimated_trajectory.last().unwrap().pose,
///         robot.true_trajectory.last().unwrap().pose,
///     );
///     let placed = robot.frame_in_world.compose(&estimate);
///     assert!(placed.translation_distance(&truth) < 0.05, "{}", robot.name);
/// }
/// // The true pose of map 1 in map 0: rotated by the compasses' difference, 12° + 20°.
/// let truth = out.relative_truth(1);
/// assert!((truth.theta.to_degrees() - 32.0).abs() < 1e-6, "{truth:?}");
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn simulate(setup: &SimSetup, observer: &mut dyn SimObserver) -> Result<SimOutput, SimError> {
    if setup.robots.is_empty() {
        return Err(SimError::Invalid("the scenario has no robots".into()));
    }
    if !(setup.physics_hz > 0.0 && setup.laser_hz > 0.0) {
        return Err(SimError::Invalid("rates must be positive".into()));
    }
    let dt = 1.0 / setup.physics_hz;
    let laser_every = ((setup.physics_hz / setup.laser_hz).round() as u64).max(1);
    let snapshot_every = ((setup.snapshot_period_s * setup.physics_hz).round() as u64).max(1);
    let end_s = setup.end_s();
    let steps = (end_s * setup.physics_hz).round() as u64;

    let mut world = PhysicsWorld::new();
    world.gravity = Vector::ZERO;
    world.integration_parameters.dt = dt as f32;
    setup.world.add_colliders(&mut world.colliders);

    let mapping = &setup.mapping;
    let (gw, gh) = mapping.grid_size(setup.world.extent);
    let mut robots = Vec::with_capacity(setup.robots.len());
    for (k, spec) in setup.robots.iter().enumerate() {
        let s = spec.start;
        let body = world.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(s.x as f32, s.y as f32))
                .rotation(s.theta as f32)
                .linear_damping(4.0)
                .angular_damping(4.0)
                .can_sleep(false)
                .ccd_enabled(true),
        );
        let [hx, hy] = spec.kind.half_extents_m();
        let area = 4.0 * hx * hy;
        let collider = world.insert_collider(
            ColliderBuilder::cuboid(hx as f32, hy as f32)
                .density((spec.kind.mass_kg() / area) as f32)
                .friction(0.3)
                .restitution(0.0),
            Some(body),
        );
        let mut compass = Compass::new(
            &spec.sensors.compass,
            sensor_rng(setup.seed, k, Stream::Compass),
        );
        // The estimation frame has the compass's axes and its origin at the start: a true
        // heading θ reads θ + offset there, which is what the fused heading converges to.
        // The robot, standing still at the start, takes the mean of its first
        // `START_COMPASS_READINGS` readings as its initial heading, so the start transient
        // (the initial error decaying under the compass fusion) is σ/√N, not σ.
        let c0 = compass.read_mean(s.theta, START_COMPASS_READINGS);
        let est_in_world = Pose2::new(s.x, s.y, wrap_angle(-compass.offset));
        let map_in_est = match mapping.frame {
            MapFrame::Compass => Pose2::IDENTITY,
            MapFrame::Start => Pose2::new(0.0, 0.0, c0),
        };
        let odometry = Odometry::new(
            spec.sensors.odometry.clone(),
            spec.kind.track_m(),
            Pose2::new(0.0, 0.0, c0),
            sensor_rng(setup.seed, k, Stream::Odometry),
        );
        robots.push(SimRobot {
            name: spec.name.clone(),
            kind: spec.kind,
            body,
            collider,
            odometry,
            compass,
            laser: Laser::new(
                spec.sensors.laser.clone(),
                sensor_rng(setup.seed, k, Stream::Laser),
            ),
            mapper: Mapper::new(mapping, gw, gh),
            controller: Controller::new(
                &spec.controller,
                spec.kind,
                spec.region,
                sensor_rng(setup.seed, k, Stream::Controller),
            ),
            map_in_est,
            frame_in_world: compose(&est_in_world, &map_in_est),
            end_s: spec.duration_s,
            last_true: s,
            command: DriveCommand::default(),
            in_contact: false,
            true_traj: Vec::new(),
            est_traj: Vec::new(),
        });
    }
    // Build the broad phase before the first ray cast.
    world.step();
    for r in robots.iter_mut() {
        r.last_true = body_pose(&world, r.body);
    }

    let wants_scans = observer.wants_scans();
    let mut bufs = ScanBuffers {
        ranges: Vec::new(),
        hits_world: Vec::new(),
        hits_map: Vec::new(),
    };
    let mut poses: Vec<Pose2> = robots.iter().map(|r| r.last_true).collect();

    laser_tick(&world, &mut robots, 0.0, observer, &mut bufs, wants_scans);
    for (k, r) in robots.iter().enumerate() {
        observer.on_map(k, 0.0, r.mapper.grid());
    }
    for step in 1..=steps {
        let t = step as f64 * dt;
        for r in robots.iter() {
            let b = &mut world.bodies[r.body];
            let th = b.rotation().angle() as f64;
            let (s, c) = libm::sincos(th);
            let v = r.command.v;
            b.set_linvel(Vector::new((v * c) as f32, (v * s) as f32), true);
            b.set_angvel(r.command.omega as f32, true);
        }
        world.step();
        for (k, r) in robots.iter_mut().enumerate() {
            let now = body_pose(&world, r.body);
            let delta = compose(&inverse(&r.last_true), &now);
            r.in_contact = world
                .narrow_phase
                .contact_pairs_with(r.collider)
                .any(|p| p.has_any_active_contact());
            if t <= r.end_s + 1e-9 {
                r.odometry.step(delta.x, delta.theta, r.in_contact);
            }
            r.last_true = now;
            poses[k] = now;
        }
        observer.on_physics_step(t, &poses);
        if step % laser_every == 0 {
            laser_tick(&world, &mut robots, t, observer, &mut bufs, wants_scans);
            observer.on_progress(t, end_s);
        }
        if step % snapshot_every == 0 {
            for (k, r) in robots.iter().enumerate() {
                observer.on_map(k, t, r.mapper.grid());
            }
        }
    }
    for (k, r) in robots.iter().enumerate() {
        observer.on_map(k, end_s, r.mapper.grid());
    }
    observer.on_progress(end_s, end_s);

    let out_robots = robots
        .into_iter()
        .map(|r| {
            let grid = r.mapper.into_grid();
            let map = if mapping.crop {
                grid.crop_to_known(mapping.crop_margin_cells)
                    .unwrap_or(grid)
            } else {
                grid
            };
            RobotOutput {
                name: r.name,
                kind: r.kind,
                map,
                true_trajectory: r.true_traj,
                estimated_trajectory: r.est_traj,
                frame_in_world: r.frame_in_world,
            }
        })
        .collect();
    Ok(SimOutput {
        robots: out_robots,
        truth: setup.world.truth_grid(mapping.resolution_m),
        seed: setup.seed,
        resolution: mapping.resolution_m,
    })
}

/// FNV-1a (64 bit) over the little-endian bytes of a grid's cells, then its width and
/// height: a portable fingerprint for golden tests.
pub fn grid_hash(grid: &BeliefGrid) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |b: u8| {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    };
    for v in grid.cells() {
        for b in v.to_le_bytes() {
            eat(b);
        }
    }
    for b in (grid.width() as u64)
        .to_le_bytes()
        .into_iter()
        .chain((grid.height() as u64).to_le_bytes())
    {
        eat(b);
    }
    h
}
