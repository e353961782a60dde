//! Scenarios: `scenarios/*.toml` files that tie a world, robots, sensors, mapping and (for
//! later stages) merging and expectations together. The schema is documented in
//! `scenarios/README.md`; every table denies unknown keys, and every value is validated with
//! an error naming the file and the key, e.g.
//! `scenarios/x.toml: robots[1].start: (0.2, 0.1) is inside a wall`.
//!
//! `[sensors]` holds the defaults for every robot; a robot's own `[robots.sensors]` table
//! overrides them key by key (e.g. only `compass.offset_deg`).

use crate::search::Algorithm;
use crate::sim::mapping::MappingParams;
use crate::sim::robot::{ControllerSpec, Region, RobotKind};
use crate::sim::sensors::SensorParams;
use crate::sim::setup::SimSetup;
use crate::sim::world::{StartSpec, World, WorldError};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The built-in default scenario (the paper's Fig. 6 case), `scenarios/default.toml`.
pub const DEFAULT_SCENARIO: &str = include_str!("../scenarios/default.toml");

/// Worlds compiled into the binary, by name: used when no `worlds/NAME.toml` file is found.
pub const BUILTIN_WORLDS: &[(&str, &str)] = &[
    ("arena10", include_str!("../worlds/arena10.toml")),
    ("yellow", include_str!("../worlds/yellow.toml")),
    ("orange", include_str!("../worlds/orange.toml")),
    ("red", include_str!("../worlds/red.toml")),
    ("split", include_str!("../worlds/split.toml")),
];

/// Errors loading or validating a scenario.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The scenario file.
        file: String,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The TOML does not parse or does not match the schema (unknown key, wrong type…).
    #[error("{file}: {message}")]
    Parse {
        /// The scenario file.
        file: String,
        /// The parser's message, which names the key.
        message: String,
    },
    /// A value is invalid.
    #[error("{file}: {key}: {message}")]
    Invalid {
        /// The scenario file.
        file: String,
        /// The offending key, e.g. `robots[1].start`.
        key: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The world file is bad.
    #[error("{file}: world: {source}")]
    World {
        /// The scenario file.
        file: String,
        /// The world's error.
        source: WorldError,
    },
}

/// `[merge]`: how the end-to-end run merges the maps (used by a later stage).
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct MergeSpec {
    /// The search strategy (`algo = "coarse-to-fine"`, a name of [`Algorithm::name`]).
    pub algo: Option<Algorithm>,
    /// Search budget (evaluations).
    pub budget: Option<u64>,
    /// Seed of the search.
    pub seed: Option<u64>,
    /// Acceptance thresholds (`[merge.acceptance]`, any of
    /// [`crate::merge::AcceptanceOptions`]'s keys; the rest keep their defaults).
    pub acceptance: Option<crate::merge::AcceptanceOptions>,
    /// Stop each pairwise search after this many seconds
    /// ([`crate::merge::MergeOptions::time_limit`]).
    pub time_limit_s: Option<f64>,
    /// The exact strategy proves the optimum only where the default search's best pose
    /// reaches this confidence ([`crate::merge::MergeOptions::exact_min_confidence`]).
    pub exact_min_confidence: Option<f64>,
}

/// `[expect]`: what the end-to-end run must achieve (used by a later stage).
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ExpectSpec {
    /// Largest acceptable translation error, metres.
    pub max_translation_error_m: Option<f64>,
    /// Largest acceptable rotation error, degrees.
    pub max_rotation_error_deg: Option<f64>,
    /// Whether the merge is expected to be declined (no overlap).
    pub declined: Option<bool>,
}

/// A start as written: a named start of the world, or a pose.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
enum StartRef {
    Named(String),
    Pose(StartSpec),
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotFile {
    name: String,
    #[serde(rename = "type")]
    kind: RobotKind,
    start: StartRef,
    #[serde(default)]
    controller: ControllerSpec,
    region: Option<Region>,
    duration_s: Option<f64>,
    #[serde(default)]
    sensors: toml::Table,
}

fn d_duration() -> f64 {
    600.0
}
fn d_physics() -> f64 {
    60.0
}
fn d_laser() -> f64 {
    10.0
}
fn d_snapshot() -> f64 {
    1.0
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    #[serde(default)]
    description: String,
    world: String,
    #[serde(default)]
    seed: u64,
    #[serde(default = "d_duration")]
    duration_s: f64,
    #[serde(default = "d_physics")]
    physics_hz: f64,
    #[serde(default = "d_laser")]
    laser_hz: f64,
    #[serde(default = "d_snapshot")]
    snapshot_period_s: f64,
    #[serde(default)]
    sensors: toml::Table,
    #[serde(default)]
    mapping: MappingParams,
    robots: Vec<RobotFile>,
    merge: Option<MergeSpec>,
    expect: Option<ExpectSpec>,
}

/// One robot of a scenario, resolved and validated: its `duration_s` defaults to the
/// scenario's, its sensors are the `[sensors]` defaults merged with its overrides.
pub use crate::sim::setup::RobotSpec;

/// A loaded, validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// How it is named in errors and `truth.json` (its path, or `builtin:default`).
    pub name: String,
    /// Free text.
    pub description: String,
    /// The world as referenced in the file.
    pub world_ref: String,
    /// Default run time per robot, seconds.
    pub duration_s: f64,
    /// What the simulator runs: the world, the robots in file order, rates, mapping, seed.
    pub sim: SimSetup,
    /// `[merge]` (unused by the simulator).
    pub merge: Option<MergeSpec>,
    /// `[expect]` (unused by the simulator).
    pub expect: Option<ExpectSpec>,
}

fn deep_merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => deep_merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

impl Scenario {
    /// Reads and validates a scenario file; a world name resolves to `worlds/NAME.toml` next
    /// to the scenario's directory (or in it, or in `./worlds`), else to a built-in world.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            file: file.clone(),
            source,
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        Scenario::from_toml_str(&text, &file, base)
    }

    /// The built-in default: the paper's Fig. 6 case — a papa and a mama goose exploring the
    /// two halves of the 10 m arena with differently calibrated compasses (+12° and −20°).
    pub fn builtin_default() -> Scenario {
        Scenario::from_toml_str(
            DEFAULT_SCENARIO,
            "builtin:default",
            Path::new("/nonexistent"),
        )
        .unwrap_or_else(|e| unreachable!("the built-in scenario is valid: {e}"))
    }

    /// Parses and validates a scenario; `file` names it in errors, `base_dir` is where
    /// relative world paths start.
    pub fn from_toml_str(
        text: &str,
        file: &str,
        base_dir: &Path,
    ) -> Result<Scenario, ScenarioError> {
        let parse = |message: String| ScenarioError::Parse {
            file: file.to_string(),
            message,
        };
        let bad = |key: &str, message: String| ScenarioError::Invalid {
            file: file.to_string(),
            key: key.to_string(),
            message,
        };
        let raw: ScenarioFile = toml::from_str(text).map_err(|e| parse(e.to_string()))?;
        let world = resolve_world(&raw.world, base_dir).map_err(|e| match e {
            Resolve::Unknown(m) => bad("world", m),
            Resolve::World(source) => ScenarioError::World {
                file: file.to_string(),
                source,
            },
        })?;
        positive(&bad, "duration_s", raw.duration_s)?;
        positive(&bad, "physics_hz", raw.physics_hz)?;
        positive(&bad, "laser_hz", raw.laser_hz)?;
        if raw.laser_hz > raw.physics_hz {
            return Err(bad(
                "laser_hz",
                format!(
                    "must not exceed physics_hz ({}), got {}",
                    raw.physics_hz, raw.laser_hz
                ),
            ));
        }
        positive(&bad, "snapshot_period_s", raw.snapshot_period_s)?;
        validate_mapping(&bad, &raw.mapping)?;
        if let Some(a) = raw.merge.as_ref().and_then(|m| m.acceptance.as_ref()) {
            validate_acceptance(&bad, a)?;
        }
        if let Some(t) = raw.merge.as_ref().and_then(|m| m.time_limit_s) {
            positive(&bad, "merge.time_limit_s", t)?;
        }
        if let Some(c) = raw.merge.as_ref().and_then(|m| m.exact_min_confidence) {
            probability(&bad, "merge.exact_min_confidence", c)?;
        }
        let defaults: SensorParams = toml::Value::Table(raw.sensors.clone())
            .try_into()
            .map_err(|e: toml::de::Error| bad("sensors", e.message().to_string()))?;
        validate_sensors(&bad, "sensors", &defaults)?;
        if raw.robots.is_empty() {
            return Err(bad("robots", "needs at least one [[robots]] entry".into()));
        }
        let mut robots: Vec<RobotSpec> = Vec::new();
        for (k, r) in raw.robots.iter().enumerate() {
            let key = |s: &str| format!("robots[{k}].{s}");
            if r.name.trim().is_empty() {
                return Err(bad(&key("name"), "must not be empty".into()));
            }
            if robots.iter().any(|o| o.name == r.name) {
                return Err(bad(&key("name"), format!("`{}` is used twice", r.name)));
            }
            let start = match &r.start {
                StartRef::Named(n) => *world.starts.get(n).ok_or_else(|| {
                    let known: Vec<&str> = world.starts.keys().map(String::as_str).collect();
                    bad(
                        &key("start"),
                        format!(
                            "unknown start `{n}` in world `{}` (known: {})",
                            world.name,
                            known.join(", ")
                        ),
                    )
                })?,
                StartRef::Pose(s) => {
                    if ![s.x, s.y, s.theta_deg].iter().all(|v| v.is_finite()) {
                        return Err(bad(&key("start"), "must be finite".into()));
                    }
                    s.pose()
                }
            };
            if !world.inside_arena([start.x, start.y]) {
                return Err(bad(
                    &key("start"),
                    format!(
                        "({}, {}) is outside the arena [0, {}] × [0, {}]",
                        start.x, start.y, world.extent[0], world.extent[1]
                    ),
                ));
            }
            let half = r.kind.half_extents_m();
            if world.penetration(&start, half) > 0.0 {
                return Err(bad(
                    &key("start"),
                    format!(
                        "({}, {}) is inside a wall or obstacle (the {} goose's footprint overlaps it)",
                        start.x,
                        start.y,
                        r.kind.name()
                    ),
                ));
            }
            for o in &robots {
                let d = crate::sim::norm(o.start.x - start.x, o.start.y - start.y);
                let reach = |h: [f64; 2]| crate::sim::norm(h[0], h[1]);
                if d < reach(half) + reach(o.kind.half_extents_m()) {
                    return Err(bad(
                        &key("start"),
                        format!(
                            "too close to robot `{}`: the footprints may overlap",
                            o.name
                        ),
                    ));
                }
            }
            let duration_s = r.duration_s.unwrap_or(raw.duration_s);
            positive(&bad, &key("duration_s"), duration_s)?;
            if let Some(reg) = &r.region
                && !(reg.min.iter().chain(&reg.max).all(|v| v.is_finite())
                    && reg.min[0] < reg.max[0]
                    && reg.min[1] < reg.max[1])
            {
                return Err(bad(
                    &key("region"),
                    format!("needs min < max, got min {:?} max {:?}", reg.min, reg.max),
                ));
            }
            validate_controller(&bad, &key("controller"), &r.controller, &world)?;
            let mut table = raw.sensors.clone();
            deep_merge(&mut table, &r.sensors);
            let sensors: SensorParams = toml::Value::Table(table)
                .try_into()
                .map_err(|e: toml::de::Error| bad(&key("sensors"), e.message().to_string()))?;
            validate_sensors(&bad, &key("sensors"), &sensors)?;
            robots.push(RobotSpec {
                name: r.name.clone(),
                kind: r.kind,
                start,
                controller: r.controller.clone(),
                region: r.region,
                duration_s,
                sensors,
            });
        }
        if let Some(e) = &raw.expect {
            for (k, v) in [
                ("expect.max_translation_error_m", e.max_translation_error_m),
                ("expect.max_rotation_error_deg", e.max_rotation_error_deg),
            ] {
                if let Some(v) = v
                    && !(v.is_finite() && v >= 0.0)
                {
                    return Err(bad(k, format!("must be ≥ 0, got {v}")));
                }
            }
        }
        Ok(Scenario {
            name: file.to_string(),
            description: raw.description,
            world_ref: raw.world,
            duration_s: raw.duration_s,
            sim: SimSetup {
                world,
                seed: raw.seed,
                physics_hz: raw.physics_hz,
                laser_hz: raw.laser_hz,
                snapshot_period_s: raw.snapshot_period_s,
                robots,
                mapping: raw.mapping,
            },
            merge: raw.merge,
            expect: raw.expect,
        })
    }

    /// When the last robot stops, seconds.
    pub fn end_s(&self) -> f64 {
        self.sim.end_s()
    }
}

enum Resolve {
    Unknown(String),
    World(WorldError),
}

fn resolve_world(reference: &str, base: &Path) -> Result<World, Resolve> {
    let is_path = reference.ends_with(".toml") || reference.contains('/');
    if is_path {
        let p = base.join(reference);
        if !p.exists() {
            return Err(Resolve::Unknown(format!(
                "unknown world `{reference}`: {} does not exist",
                p.display()
            )));
        }
        return World::load(&p).map_err(Resolve::World);
    }
    let candidates: Vec<PathBuf> = [
        base.join("../worlds"),
        base.join("worlds"),
        PathBuf::from("worlds"),
    ]
    .into_iter()
    .map(|d| d.join(format!("{reference}.toml")))
    .collect();
    if let Some(p) = candidates.iter().find(|p| p.is_file()) {
        return World::load(p).map_err(Resolve::World);
    }
    if let Some((_, text)) = BUILTIN_WORLDS.iter().find(|(n, _)| *n == reference) {
        return World::from_toml_str(text, &format!("builtin:worlds/{reference}.toml"))
            .map_err(Resolve::World);
    }
    let names: Vec<&str> = BUILTIN_WORLDS.iter().map(|(n, _)| *n).collect();
    Err(Resolve::Unknown(format!(
        "unknown world `{reference}`: no worlds/{reference}.toml and no built-in world of that name (built-in: {})",
        names.join(", ")
    )))
}

type Bad<'a> = dyn Fn(&str, String) -> ScenarioError + 'a;

fn positive(bad: &Bad, key: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(key, format!("must be a positive number, got {v}")))
    }
}

fn non_negative(bad: &Bad, key: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(bad(
            key,
            format!("must be ≥ 0 (a noise or size cannot be negative), got {v}"),
        ))
    }
}

fn probability(bad: &Bad, key: &str, v: f64) -> Result<(), ScenarioError> {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(bad(
            key,
            format!("must be a probability in [0, 1], got {v}"),
        ))
    }
}

fn validate_sensors(bad: &Bad, key: &str, s: &SensorParams) -> Result<(), ScenarioError> {
    let k = |x: &str| format!("{key}.{x}");
    let o = &s.odometry;
    non_negative(bad, &k("odometry.trans_noise"), o.trans_noise)?;
    non_negative(bad, &k("odometry.rot_noise_per_rot"), o.rot_noise_per_rot)?;
    non_negative(bad, &k("odometry.rot_noise_per_dist"), o.rot_noise_per_dist)?;
    if !(o.wheel_radius_bias.is_finite() && o.wheel_radius_bias.abs() < 0.5) {
        return Err(bad(
            &k("odometry.wheel_radius_bias"),
            format!("must be in (−0.5, 0.5), got {}", o.wheel_radius_bias),
        ));
    }
    non_negative(
        bad,
        &k("odometry.contact_slip_factor"),
        o.contact_slip_factor,
    )?;
    let c = &s.compass;
    if !c.offset_deg.is_finite() {
        return Err(bad(&k("compass.offset_deg"), "must be finite".into()));
    }
    non_negative(bad, &k("compass.noise_deg"), c.noise_deg)?;
    probability(bad, &k("compass.weight"), c.weight)?;
    let l = &s.laser;
    if l.beams == 0 {
        return Err(bad(&k("laser.beams"), "must be at least 1, got 0".into()));
    }
    if !(l.fov_deg.is_finite() && l.fov_deg > 0.0 && l.fov_deg <= 360.0) {
        return Err(bad(
            &k("laser.fov_deg"),
            format!("must be in (0, 360], got {}", l.fov_deg),
        ));
    }
    positive(bad, &k("laser.max_range_m"), l.max_range_m)?;
    non_negative(bad, &k("laser.quantisation_m"), l.quantisation_m)?;
    non_negative(bad, &k("laser.range_noise_m"), l.range_noise_m)?;
    probability(bad, &k("laser.spurious_prob"), l.spurious_prob)?;
    probability(bad, &k("laser.dropout_prob"), l.dropout_prob)?;
    if l.spurious_prob + l.dropout_prob > 1.0 {
        return Err(bad(
            &k("laser.spurious_prob"),
            "spurious_prob + dropout_prob must not exceed 1".into(),
        ));
    }
    non_negative(bad, &k("laser.mount_x_m"), l.mount_x_m)?;
    Ok(())
}

fn validate_acceptance(
    bad: &Bad,
    a: &crate::merge::AcceptanceOptions,
) -> Result<(), ScenarioError> {
    for (k, v) in [
        ("merge.acceptance.min_confidence", a.min_confidence),
        ("merge.acceptance.min_overlap", a.min_overlap),
        (
            "merge.acceptance.min_consistency_omega",
            a.min_consistency_omega,
        ),
    ] {
        probability(bad, k, v)?;
    }
    for (k, v) in [
        ("merge.acceptance.max_disagreement_m", a.max_disagreement_m),
        (
            "merge.acceptance.max_disagreement_deg",
            a.max_disagreement_deg,
        ),
    ] {
        non_negative(bad, k, v)?;
    }
    Ok(())
}

fn validate_mapping(bad: &Bad, m: &MappingParams) -> Result<(), ScenarioError> {
    positive(bad, "mapping.resolution_m", m.resolution_m)?;
    for (k, v) in [
        ("mapping.width_cells", m.width_cells),
        ("mapping.height_cells", m.height_cells),
    ] {
        if v == Some(0) {
            return Err(bad(k, "must be at least 1".into()));
        }
        if v.is_some_and(|v| v > 20_000) {
            return Err(bad(k, "must be at most 20000".into()));
        }
    }
    for (k, v) in [
        ("mapping.free_delta", m.free_delta),
        ("mapping.occupied_delta", m.occupied_delta),
    ] {
        if !(1..=255).contains(&v) {
            return Err(bad(k, format!("must be in 1..=255, got {v}")));
        }
    }
    Ok(())
}

fn validate_controller(
    bad: &Bad,
    key: &str,
    c: &ControllerSpec,
    world: &World,
) -> Result<(), ScenarioError> {
    let k = |x: &str| format!("{key}.{x}");
    match c {
        ControllerSpec::Explore(p) => {
            positive(bad, &k("max_speed_mps"), p.max_speed_mps)?;
            positive(bad, &k("max_turn_rps"), p.max_turn_rps)?;
            positive(bad, &k("replan_period_s"), p.replan_period_s)?;
            non_negative(bad, &k("clearance_m"), p.clearance_m)?;
            non_negative(
                bad,
                &k("min_frontier_distance_m"),
                p.min_frontier_distance_m,
            )?;
            positive(bad, &k("lookahead_m"), p.lookahead_m)?;
            positive(bad, &k("stuck_time_s"), p.stuck_time_s)?;
            positive(bad, &k("contact_time_s"), p.contact_time_s)?;
            non_negative(bad, &k("backoff_time_s"), p.backoff_time_s)?;
            positive(bad, &k("give_up_s"), p.give_up_s)?;
        }
        ControllerSpec::Waypoints(p) => {
            if p.points.is_empty() {
                return Err(bad(&k("points"), "needs at least one waypoint".into()));
            }
            for (i, q) in p.points.iter().enumerate() {
                if !world.inside_arena(*q) {
                    return Err(bad(
                        &format!("{key}.points[{i}]"),
                        format!("({}, {}) is outside the arena", q[0], q[1]),
                    ));
                }
            }
            positive(bad, &k("tolerance_m"), p.tolerance_m)?;
            positive(bad, &k("max_speed_mps"), p.max_speed_mps)?;
            positive(bad, &k("max_turn_rps"), p.max_turn_rps)?;
            positive(bad, &k("give_up_s"), p.give_up_s)?;
        }
        ControllerSpec::Idle => {}
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_default_is_the_papers_case() {
        let s = Scenario::builtin_default();
        let s = s.sim;
        assert_eq!(s.world.name, "arena10");
        assert_eq!(s.robots.len(), 2);
        assert_eq!(s.robots[0].kind, RobotKind::Papa);
        assert_eq!(s.robots[1].kind, RobotKind::Mama);
        let off: Vec<f64> = s
            .robots
            .iter()
            .map(|r| r.sensors.compass.offset_deg)
            .collect();
        assert_eq!(off, vec![12.0, -20.0]);
        assert!(s.robots.iter().all(|r| r.region.is_some()));
        // Overrides merge key by key: the laser keeps the paper's defaults.
        assert_eq!(s.robots[1].sensors.laser.beams, 91);
    }

    /// `[merge.acceptance]` sets any acceptance key, the rest keep their defaults; a
    /// threshold out of range is an error naming the file and the key.
    #[test]
    fn merge_acceptance_is_read_and_checked() {
        let with = |extra: &str| {
            let text = format!("{DEFAULT_SCENARIO}\n[merge.acceptance]\n{extra}\n");
            Scenario::from_toml_str(&text, "x.toml", Path::new("/nonexistent"))
        };
        let s = with("min_confidence = 0.9").expect("valid");
        let a = s.merge.and_then(|m| m.acceptance).expect("read");
        assert_eq!(a.min_confidence, 0.9);
        assert_eq!(
            a.min_overlap,
            crate::merge::AcceptanceOptions::default().min_overlap
        );
        let e = with("min_confidence = 1.5").unwrap_err().to_string();
        assert!(
            e.contains("x.toml") && e.contains("merge.acceptance.min_confidence"),
            "{e}"
        );
        let e = with("max_disagreement_m = -1.0").unwrap_err().to_string();
        assert!(e.contains("merge.acceptance.max_disagreement_m"), "{e}");
        // The keys of the absolute-ω rule are gone, not silently ignored.
        assert!(with("min_omega = 0.9").is_err());
        assert!(with("no_such_key = 1").is_err());
    }

    #[test]
    fn builtin_worlds_are_valid() {
        for (name, text) in BUILTIN_WORLDS {
            let w = World::from_toml_str(text, name).unwrap();
            assert_eq!(&w.name, name);
            assert!(!w.starts.is_empty(), "{name} has starts");
            for (s, p) in &w.starts {
                for kind in [RobotKind::Papa, RobotKind::Mama] {
                    assert_eq!(
                        w.penetration(p, kind.half_extents_m()),
                        0.0,
                        "{name}: start {s} is inside an obstacle"
                    );
                }
            }
        }
    }
}
