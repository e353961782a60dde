//! Worlds: the static geometry of a simulated rescue arena, read from `worlds/*.toml`.
//!
//! A world is a rectangular arena `[0, width] × [0, height]` metres (world frame: x to the
//! right, y up, angles counter-clockwise) with an optional perimeter wall, walls (segments or
//! polylines with a thickness), boxes and convex polygons, plus named start poses; its walls
//! may also come from an occupancy image (`[image]`: a ROS map whose wall cells become
//! rectangles of whole cells, [`crate::sim::image_walls`]). The schema is
//! documented in `worlds/README.md`. Every obstacle becomes one or more convex polygons
//! ([`Obstacle`]); they are inserted into rapier2d as fixed colliders, rasterised into the
//! ground-truth occupancy grid ([`World::truth_grid`]) and used to check robot footprints
//! ([`World::penetration`]) — the last two in exact `f64` geometry, independent of rapier.

use crate::geometry::Pose2;
use crate::grid::{BeliefGrid, MAX_BELIEF};
use crate::sim::image_walls::{UnknownCells, WallImage};
use crate::sim::norm;
use rapier2d::prelude::{ColliderBuilder, ColliderSet, Vector};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Errors reading or validating a world file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum WorldError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The world file.
        file: String,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The TOML does not parse or does not match the schema (unknown key, wrong type…).
    #[error("{file}: {message}")]
    Parse {
        /// The world file.
        file: String,
        /// The parser's message, which names the key.
        message: String,
    },
    /// A value is out of range or the geometry is degenerate.
    #[error("{file}: {key}: {message}")]
    Invalid {
        /// The world file.
        file: String,
        /// The offending key, e.g. `walls[3].thickness`.
        key: String,
        /// What is wrong and what was expected.
        message: String,
    },
}

/// The arena's extent, metres.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ArenaSpec {
    /// Extent along x, metres (the arena is `[0, width]`).
    pub width: f64,
    /// Extent along y, metres (the arena is `[0, height]`).
    pub height: f64,
    /// Thickness of the perimeter wall laid just inside the extent, metres; 0 for none.
    #[serde(default = "default_boundary")]
    pub boundary_thickness: f64,
}

fn default_boundary() -> f64 {
    0.1
}

/// A wall: a segment (two points) or a polyline (more), with a thickness.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    /// Centre-line vertices, metres, at least two.
    pub points: Vec<[f64; 2]>,
    /// Wall thickness, metres.
    #[serde(default = "default_wall_thickness")]
    pub thickness: f64,
}

fn default_wall_thickness() -> f64 {
    0.1
}

/// A rectangular obstacle (a box, a table, a slab of rubble).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    /// Centre, metres.
    pub center: [f64; 2],
    /// Side lengths along the box's own x and y axes, metres.
    pub size: [f64; 2],
    /// Rotation, degrees counter-clockwise.
    #[serde(default)]
    pub angle_deg: f64,
}

/// A convex polygon obstacle; vertices in either winding order.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PolygonSpec {
    /// Vertices, metres, at least three, forming a convex polygon.
    pub points: Vec<[f64; 2]>,
}

/// A named start pose in the world file.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StartSpec {
    /// Position x, metres.
    pub x: f64,
    /// Position y, metres.
    pub y: f64,
    /// Heading, degrees counter-clockwise from the world x-axis.
    #[serde(default)]
    pub theta_deg: f64,
}

impl StartSpec {
    /// The start as a pose (radians).
    pub fn pose(&self) -> Pose2 {
        Pose2::new(self.x, self.y, self.theta_deg.to_radians())
    }
}

/// `[image]`: walls from an occupancy image (a ROS `map.yaml` and its PGM/PNG).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ImageSpec {
    /// The map's YAML file; a relative path starts at the world file's directory.
    pub map: PathBuf,
    /// Where the image's lower-left corner lies in the world, metres (the YAML's `origin`
    /// is not used).
    #[serde(default)]
    pub offset: [f64; 2],
    /// What the image's unknown cells become (default: free).
    #[serde(default)]
    pub unknown: UnknownCells,
}

/// The world file as written (schema in `worlds/README.md`).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WorldSpec {
    /// A short name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// The extent.
    pub arena: ArenaSpec,
    /// Walls from an occupancy image, beside the hand-written obstacles.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image: Option<ImageSpec>,
    /// Walls.
    #[serde(default)]
    pub walls: Vec<WallSpec>,
    /// Boxes.
    #[serde(default)]
    pub boxes: Vec<BoxSpec>,
    /// Convex polygons.
    #[serde(default)]
    pub polygons: Vec<PolygonSpec>,
    /// Named start poses.
    #[serde(default)]
    pub starts: BTreeMap<String, StartSpec>,
}

/// One convex obstacle in world coordinates.
#[derive(Debug, Clone, PartialEq)]
pub enum Obstacle {
    /// An oriented rectangle.
    Rect {
        /// Centre, metres.
        center: [f64; 2],
        /// Half side lengths, metres.
        half: [f64; 2],
        /// Rotation, radians.
        angle: f64,
    },
    /// A convex polygon, vertices counter-clockwise.
    Convex {
        /// Vertices, metres, counter-clockwise.
        points: Vec<[f64; 2]>,
    },
}

impl Obstacle {
    /// The vertices, counter-clockwise, metres.
    pub fn vertices(&self) -> Vec<[f64; 2]> {
        match self {
            Obstacle::Rect {
                center,
                half,
                angle,
            } => rect_vertices(*center, *half, *angle).to_vec(),
            Obstacle::Convex { points } => points.clone(),
        }
    }

    /// A circle containing the obstacle: centre and radius, metres.
    fn bounding_circle(&self) -> ([f64; 2], f64) {
        match self {
            Obstacle::Rect { center, half, .. } => (*center, norm(half[0], half[1])),
            Obstacle::Convex { points } => bounding_circle(points),
        }
    }
}

/// The rectangles of an `[image]`, checked to lie inside the arena `extent`.
fn image_obstacles(
    image: &ImageSpec,
    extent: [f64; 2],
    dir: Option<&Path>,
    bad: &dyn Fn(String, String) -> WorldError,
) -> Result<Vec<Obstacle>, WorldError> {
    let yaml = match dir {
        _ if image.map.is_absolute() => image.map.clone(),
        Some(d) => d.join(&image.map),
        None => {
            return Err(bad(
                "image.map".into(),
                format!(
                    "`{}` is a relative path, but this world was not read from a file that \
                     it could be relative to (give an absolute path, or load the world from \
                     its file)",
                    image.map.display()
                ),
            ));
        }
    };
    let [ox, oy] = image.offset;
    if !(ox.is_finite() && oy.is_finite()) {
        return Err(bad(
            "image.offset".into(),
            format!("must be finite metres, got {:?}", image.offset),
        ));
    }
    let walls = WallImage::load(&yaml, image.unknown).map_err(|e| {
        bad(
            "image.map".into(),
            format!("cannot load the occupancy image {}: {e}", yaml.display()),
        )
    })?;
    let res = walls.resolution();
    let size = [walls.width() as f64 * res, walls.height() as f64 * res];
    let tol = 1e-9 * extent[0].max(extent[1]);
    if ox < -tol || oy < -tol || ox + size[0] > extent[0] + tol || oy + size[1] > extent[1] + tol {
        return Err(bad(
            "image".into(),
            format!(
                "the image ({} × {} cells of {res} m: {} m × {} m, lower-left corner at \
                 ({ox}, {oy})) does not fit in the arena [0, {}] × [0, {}]",
                walls.width(),
                walls.height(),
                size[0],
                size[1],
                extent[0],
                extent[1]
            ),
        ));
    }
    Ok(walls
        .rectangles()
        .iter()
        .map(|r| Obstacle::Rect {
            center: [
                ox + (r.i as f64 + r.w as f64 / 2.0) * res,
                oy + (r.j as f64 + r.h as f64 / 2.0) * res,
            ],
            half: [r.w as f64 * res / 2.0, r.h as f64 * res / 2.0],
            angle: 0.0,
        })
        .collect())
}

/// The vertices (counter-clockwise) of an oriented rectangle.
pub fn rect_vertices(center: [f64; 2], half: [f64; 2], angle: f64) -> [[f64; 2]; 4] {
    let p = Pose2::new(center[0], center[1], angle);
    [
        crate::sim::apply(&p, [-half[0], -half[1]]),
        crate::sim::apply(&p, [half[0], -half[1]]),
        crate::sim::apply(&p, [half[0], half[1]]),
        crate::sim::apply(&p, [-half[0], half[1]]),
    ]
}

/// A loaded, validated world.
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    /// Its name.
    pub name: String,
    /// Extent `[width, height]`, metres.
    pub extent: [f64; 2],
    /// Every obstacle as convex pieces: perimeter, walls, boxes, polygons in file order, then
    /// the image's rectangles.
    pub obstacles: Vec<Obstacle>,
    /// Named start poses (sorted by name).
    pub starts: BTreeMap<String, Pose2>,
    /// Where it was read from, if from a file.
    pub source: Option<PathBuf>,
}

impl World {
    /// Reads and validates a world file.
    pub fn load(path: &Path) -> Result<World, WorldError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| WorldError::Io {
            file: file.clone(),
            source,
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let mut w = World::from_toml_str_in(&text, &file, dir)?;
        w.source = Some(path.to_path_buf());
        Ok(w)
    }

    /// Parses and validates a world from TOML text; `file` names it in errors. An `[image]`
    /// needs an absolute `map` path here (see [`World::from_toml_str_in`]).
    pub fn from_toml_str(text: &str, file: &str) -> Result<World, WorldError> {
        World::parse(text, file, None)
    }

    /// Parses and validates a world from TOML text; `file` names it in errors and a relative
    /// `image.map` starts at `dir` (the world file's directory).
    pub fn from_toml_str_in(text: &str, file: &str, dir: &Path) -> Result<World, WorldError> {
        World::parse(text, file, Some(dir))
    }

    fn parse(text: &str, file: &str, dir: Option<&Path>) -> Result<World, WorldError> {
        let spec: WorldSpec = toml::from_str(text).map_err(|e| WorldError::Parse {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        World::build(&spec, file, dir)
    }

    /// Validates a parsed world file and turns it into convex obstacles. An `[image]` needs
    /// an absolute `map` path here (see [`World::from_spec_in`]).
    pub fn from_spec(spec: &WorldSpec, file: &str) -> Result<World, WorldError> {
        World::build(spec, file, None)
    }

    /// [`World::from_spec`] with a relative `image.map` starting at `dir`.
    pub fn from_spec_in(spec: &WorldSpec, file: &str, dir: &Path) -> Result<World, WorldError> {
        World::build(spec, file, Some(dir))
    }

    fn build(spec: &WorldSpec, file: &str, dir: Option<&Path>) -> Result<World, WorldError> {
        let bad = |key: String, message: String| WorldError::Invalid {
            file: file.to_string(),
            key,
            message,
        };
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let a = &spec.arena;
        if !(a.width.is_finite() && a.width > 0.0) {
            return Err(bad(
                "arena.width".into(),
                format!("must be a positive number of metres, got {}", a.width),
            ));
        }
        if !(a.height.is_finite() && a.height > 0.0) {
            return Err(bad(
                "arena.height".into(),
                format!("must be a positive number of metres, got {}", a.height),
            ));
        }
        let t = a.boundary_thickness;
        if !(t.is_finite() && t >= 0.0 && 2.0 * t < a.width.min(a.height)) {
            return Err(bad(
                "arena.boundary_thickness".into(),
                format!("must be ≥ 0 and less than half the arena, got {t}"),
            ));
        }
        let mut obstacles = Vec::new();
        if t > 0.0 {
            let (w, h) = (a.width, a.height);
            for (c, hs) in [
                ([w / 2.0, t / 2.0], [w / 2.0, t / 2.0]),
                ([w / 2.0, h - t / 2.0], [w / 2.0, t / 2.0]),
                ([t / 2.0, h / 2.0], [t / 2.0, h / 2.0]),
                ([w - t / 2.0, h / 2.0], [t / 2.0, h / 2.0]),
            ] {
                obstacles.push(Obstacle::Rect {
                    center: c,
                    half: hs,
                    angle: 0.0,
                });
            }
        }
        for (k, wall) in spec.walls.iter().enumerate() {
            if wall.points.len() < 2 {
                return Err(bad(
                    format!("walls[{k}].points"),
                    format!("needs at least 2 points, got {}", wall.points.len()),
                ));
            }
            if !(wall.thickness.is_finite() && wall.thickness > 0.0) {
                return Err(bad(
                    format!("walls[{k}].thickness"),
                    format!(
                        "must be a positive number of metres, got {}",
                        wall.thickness
                    ),
                ));
            }
            for (s, pair) in wall.points.windows(2).enumerate() {
                let (p, q) = (pair[0], pair[1]);
                if !finite(&[p[0], p[1], q[0], q[1]]) {
                    return Err(bad(
                        format!("walls[{k}].points"),
                        "coordinates must be finite".into(),
                    ));
                }
                let d = [q[0] - p[0], q[1] - p[1]];
                let len = norm(d[0], d[1]);
                if len < 1e-6 {
                    return Err(bad(
                        format!("walls[{k}].points[{}]", s + 1),
                        "repeats the previous point (zero-length segment)".into(),
                    ));
                }
                // Extended by half the thickness at both ends so polyline corners close.
                obstacles.push(Obstacle::Rect {
                    center: [(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0],
                    half: [len / 2.0 + wall.thickness / 2.0, wall.thickness / 2.0],
                    angle: libm::atan2(d[1], d[0]),
                });
            }
        }
        for (k, b) in spec.boxes.iter().enumerate() {
            if !finite(&[b.center[0], b.center[1], b.angle_deg]) {
                return Err(bad(
                    format!("boxes[{k}]"),
                    "centre and angle must be finite".into(),
                ));
            }
            if !(b.size.iter().all(|s| s.is_finite() && *s > 0.0)) {
                return Err(bad(
                    format!("boxes[{k}].size"),
                    format!("sides must be positive metres, got {:?}", b.size),
                ));
            }
            obstacles.push(Obstacle::Rect {
                center: b.center,
                half: [b.size[0] / 2.0, b.size[1] / 2.0],
                angle: b.angle_deg.to_radians(),
            });
        }
        for (k, poly) in spec.polygons.iter().enumerate() {
            let key = format!("polygons[{k}].points");
            if poly.points.len() < 3 {
                return Err(bad(key, "needs at least 3 points".into()));
            }
            if !poly.points.iter().all(|p| finite(p)) {
                return Err(bad(key, "coordinates must be finite".into()));
            }
            let pts = convex_ccw(&poly.points).ok_or_else(|| {
                bad(
                    key,
                    "must be a convex polygon with non-zero area (vertices in order)".into(),
                )
            })?;
            obstacles.push(Obstacle::Convex { points: pts });
        }
        if let Some(image) = &spec.image {
            obstacles.extend(image_obstacles(image, [a.width, a.height], dir, &bad)?);
        }
        let mut starts = BTreeMap::new();
        for (name, s) in &spec.starts {
            if !finite(&[s.x, s.y, s.theta_deg]) {
                return Err(bad(format!("starts.{name}"), "must be finite".into()));
            }
            starts.insert(name.clone(), s.pose());
        }
        Ok(World {
            name: spec.name.clone(),
            extent: [a.width, a.height],
            obstacles,
            starts,
            source: None,
        })
    }

    /// Whether point `p` (metres) lies inside the arena's extent.
    pub fn inside_arena(&self, p: [f64; 2]) -> bool {
        p[0] >= 0.0 && p[1] >= 0.0 && p[0] <= self.extent[0] && p[1] <= self.extent[1]
    }

    /// How deep (metres) a rectangle of half sizes `half` at `pose` penetrates the deepest
    /// obstacle it overlaps; 0 if it overlaps none. Exact separating-axis test in `f64`.
    pub fn penetration(&self, pose: &Pose2, half: [f64; 2]) -> f64 {
        let rect = rect_vertices([pose.x, pose.y], half, pose.theta);
        let r = norm(half[0], half[1]);
        let mut worst = 0.0f64;
        for o in &self.obstacles {
            // Cheap rejection by bounding circles.
            let (c, rad) = o.bounding_circle();
            if norm(c[0] - pose.x, c[1] - pose.y) > rad + r {
                continue;
            }
            worst = worst.max(sat_penetration(&rect, &o.vertices()));
        }
        worst
    }

    /// Inserts every obstacle as a fixed collider (no parent body), in order.
    pub fn add_colliders(&self, colliders: &mut ColliderSet) {
        for o in &self.obstacles {
            let builder = match o {
                Obstacle::Rect {
                    center,
                    half,
                    angle,
                } => Some(
                    ColliderBuilder::cuboid(half[0] as f32, half[1] as f32)
                        .translation(Vector::new(center[0] as f32, center[1] as f32))
                        .rotation(*angle as f32),
                ),
                Obstacle::Convex { points } => {
                    let pts: Vec<Vector> = points
                        .iter()
                        .map(|p| Vector::new(p[0] as f32, p[1] as f32))
                        .collect();
                    ColliderBuilder::convex_hull(&pts)
                }
            };
            if let Some(b) = builder {
                colliders.insert(b.friction(0.3).restitution(0.0));
            }
        }
    }

    /// The ground-truth occupancy grid at `resolution` metres per cell, covering the arena
    /// (origin at the world origin): −255 for every cell that overlaps an obstacle (with
    /// non-zero area), +255 elsewhere.
    pub fn truth_grid(&self, resolution: f64) -> BeliefGrid {
        let w = ((self.extent[0] / resolution).ceil() as usize).max(1);
        let h = ((self.extent[1] / resolution).ceil() as usize).max(1);
        let mut cells = vec![MAX_BELIEF; w * h];
        for o in &self.obstacles {
            if let Obstacle::Rect {
                center,
                half,
                angle,
            } = o
                && *angle == 0.0
            {
                // Axis-aligned: the cells whose overlap with it exceeds the separating-axis
                // test's 1e-9 m along both axes, directly.
                let span = |c: f64, hs: f64, n: usize| {
                    let lo = ((c - hs + 1e-9) / resolution).floor().max(0.0) as usize;
                    let hi = (((c + hs - 1e-9) / resolution).ceil().max(0.0) as usize).min(n);
                    lo..hi
                };
                let (is, js) = (span(center[0], half[0], w), span(center[1], half[1], h));
                if !is.is_empty() {
                    for j in js {
                        cells[j * w + is.start..j * w + is.end].fill(-MAX_BELIEF);
                    }
                }
                continue;
            }
            let verts = o.vertices();
            let (lo, hi) = bbox(&verts);
            let i0 = ((lo[0] / resolution).floor().max(0.0)) as usize;
            let j0 = ((lo[1] / resolution).floor().max(0.0)) as usize;
            let i1 = ((hi[0] / resolution).floor().max(0.0) as usize).min(w - 1);
            let j1 = ((hi[1] / resolution).floor().max(0.0) as usize).min(h - 1);
            for j in j0..=j1 {
                for i in i0..=i1 {
                    let x0 = i as f64 * resolution;
                    let y0 = j as f64 * resolution;
                    let sq = [
                        [x0, y0],
                        [x0 + resolution, y0],
                        [x0 + resolution, y0 + resolution],
                        [x0, y0 + resolution],
                    ];
                    if sat_penetration(&sq, &verts) > 1e-9 {
                        cells[j * w + i] = -MAX_BELIEF;
                    }
                }
            }
        }
        // The extent is positive and finite (validated), so this cannot fail.
        BeliefGrid::from_cells(w, h, resolution, [0.0, 0.0], cells)
            .unwrap_or_else(|e| unreachable!("truth grid: {e}"))
    }

    /// Outlines of every obstacle and of the arena, as closed polylines (first point
    /// repeated at the end), metres — for drawing.
    pub fn outlines(&self) -> Vec<Vec<[f64; 2]>> {
        let [w, h] = self.extent;
        let mut out = vec![vec![[0.0, 0.0], [w, 0.0], [w, h], [0.0, h], [0.0, 0.0]]];
        for o in &self.obstacles {
            let mut v = o.vertices();
            v.push(v[0]);
            out.push(v);
        }
        out
    }
}

fn bbox(v: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in v {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

fn bounding_circle(v: &[[f64; 2]]) -> ([f64; 2], f64) {
    let (lo, hi) = bbox(v);
    let c = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let r = v
        .iter()
        .map(|p| norm(p[0] - c[0], p[1] - c[1]))
        .fold(0.0, f64::max);
    (c, r)
}

/// Penetration depth of two convex polygons by the separating-axis theorem: the smallest
/// overlap of their projections over all edge normals, or 0 if some axis separates them.
pub fn sat_penetration(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    let mut best = f64::INFINITY;
    for poly in [a, b] {
        let n = poly.len();
        for k in 0..n {
            let p = poly[k];
            let q = poly[(k + 1) % n];
            let (ex, ey) = (q[0] - p[0], q[1] - p[1]);
            let len = norm(ex, ey);
            if len < 1e-12 {
                continue;
            }
            let axis = [-ey / len, ex / len];
            let proj = |v: &[[f64; 2]]| {
                v.iter()
                    .map(|p| p[0] * axis[0] + p[1] * axis[1])
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                        (lo.min(x), hi.max(x))
                    })
            };
            let (alo, ahi) = proj(a);
            let (blo, bhi) = proj(b);
            let overlap = (ahi - blo).min(bhi - alo);
            if overlap <= 0.0 {
                return 0.0;
            }
            best = best.min(overlap);
        }
    }
    if best.is_finite() { best } else { 0.0 }
}

/// The vertices counter-clockwise if they form a convex polygon of non-zero area, in order.
fn convex_ccw(points: &[[f64; 2]]) -> Option<Vec<[f64; 2]>> {
    let n = points.len();
    let area2: f64 = (0..n)
        .map(|k| {
            let p = points[k];
            let q = points[(k + 1) % n];
            p[0] * q[1] - q[0] * p[1]
        })
        .sum();
    if area2.abs() < 1e-9 {
        return None;
    }
    let mut pts = points.to_vec();
    if area2 < 0.0 {
        pts.reverse();
    }
    for k in 0..n {
        let a = pts[k];
        let b = pts[(k + 1) % n];
        let c = pts[(k + 2) % n];
        let cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]);
        if cross < -1e-12 {
            return None;
        }
    }
    Some(pts)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ROOM: &str = r#"
name = "room"
[arena]
width = 4.0
height = 3.0
boundary_thickness = 0.1
[[walls]]
points = [[2.0, 0.0], [2.0, 1.5], [3.0, 1.5]]
thickness = 0.1
[[boxes]]
center = [1.0, 2.0]
size = [0.4, 0.2]
angle_deg = 30
[[polygons]]
points = [[3.0, 2.0], [3.5, 2.0], [3.2, 2.6]]
[starts.a]
x = 1.0
y = 1.0
"#;

    #[test]
    fn loads_and_rasterises() {
        let w = World::from_toml_str(ROOM, "room.toml").unwrap();
        assert_eq!(w.extent, [4.0, 3.0]);
        assert_eq!(w.obstacles.len(), 4 + 2 + 1 + 1);
        let g = w.truth_grid(0.05);
        assert_eq!((g.width(), g.height()), (80, 60));
        let occ = |x: f64, y: f64| {
            let (i, j) = g.cell_at([x, y]).unwrap();
            g.get(i, j) < 0
        };
        assert!(occ(0.02, 1.0), "perimeter");
        assert!(occ(2.0, 0.7), "wall");
        assert!(occ(2.9, 1.5), "polyline second segment");
        assert!(occ(1.0, 2.0), "box centre");
        assert!(occ(3.25, 2.2), "triangle");
        assert!(!occ(1.0, 1.0), "free start");
        assert!(!occ(3.5, 0.7), "free room");
        // A wall exactly on cell boundaries covers exactly its cells: 0.1 m = 2 cells.
        let row = (0..80).filter(|&i| g.get(i, 10) < 0).count();
        assert_eq!(row, 2 + 2 + 2, "perimeter both sides + interior wall");
        // Coarse resolution still shows thin walls.
        let c = w.truth_grid(0.5);
        assert!(c.get(4, 0) < 0 && c.get(1, 1) > 0);
    }

    #[test]
    fn penetration_is_exact() {
        let w = World::from_toml_str(ROOM, "room.toml").unwrap();
        // Robot 0.4 × 0.2 centred 0.25 m from the interior wall's centre line at x=2.
        assert_eq!(w.penetration(&Pose2::new(1.7, 0.7, 0.0), [0.2, 0.1]), 0.0);
        let d = w.penetration(&Pose2::new(1.8, 0.7, 0.0), [0.2, 0.1]);
        assert!((d - 0.05).abs() < 1e-9, "{d}");
    }

    #[test]
    fn errors_name_the_key() {
        let e = World::from_toml_str(
            &ROOM.replace("thickness = 0.1\n[[boxes]]", "thickness = -1\n[[boxes]]"),
            "r.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("r.toml") && e.contains("walls[0].thickness"),
            "{e}"
        );
        let e = World::from_toml_str(&ROOM.replace("angle_deg", "angel_deg"), "r.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("angel_deg"), "{e}");
        let e = World::from_toml_str(
            &ROOM.replace("[3.2, 2.6]]", "[3.6, 2.2], [3.2, 2.6]]"),
            "r.toml",
        );
        assert!(e.is_ok(), "a convex quad is fine");
        let e = World::from_toml_str(
            &ROOM.replace("[3.2, 2.6]]", "[3.25, 2.5], [3.3, 2.05], [3.2, 2.6]]"),
            "r.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("polygons[0].points") && e.contains("convex"),
            "{e}"
        );
    }

    #[test]
    fn specs_serialise_and_parse_back_with_and_without_an_image() {
        let mut spec: WorldSpec = toml::from_str(ROOM).unwrap();
        let text = toml::to_string(&spec).unwrap();
        assert!(!text.contains("image"), "{text}");
        assert_eq!(toml::from_str::<WorldSpec>(&text).unwrap(), spec);
        spec.image = Some(ImageSpec {
            map: PathBuf::from("floor.yaml"),
            offset: [0.5, 0.25],
            unknown: UnknownCells::Wall,
        });
        let text = toml::to_string(&spec).unwrap();
        assert!(text.contains("unknown = \"wall\""), "{text}");
        assert_eq!(toml::from_str::<WorldSpec>(&text).unwrap(), spec);
        let parsed: WorldSpec =
            toml::from_str(&format!("{ROOM}[image]\nmap = \"f.yaml\"\n")).unwrap();
        let image = parsed.image.unwrap();
        assert_eq!(
            (image.offset, image.unknown),
            ([0.0, 0.0], UnknownCells::Free)
        );
    }

    #[test]
    fn outlines_are_closed() {
        let w = World::from_toml_str(ROOM, "room.toml").unwrap();
        let o = w.outlines();
        assert_eq!(o.len(), 1 + w.obstacles.len());
        assert!(o.iter().all(|l| l.first() == l.last() && l.len() >= 4));
    }
}
