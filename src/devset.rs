//! `mapmerge devset`: a development set of real map pairs with known truth, built from the
//! real maps in `../shared/data/real` (the carpin runs and the Halmstad E5 maps) by one
//! documented, seeded command:
//!
//! ```text
//! mapmerge devset --data ../shared/data/real --out /work/devset [--seed 0] [--families a,b]
//! ```
//!
//! The maps' licences forbid committing them (the E5 maps are GPL-3.0): the set is built into a
//! directory outside the repository, never checked in.
//!
//! # Layout
//!
//! `OUT/<family>/<case>/` holds `a.yaml` + `a.pgm` and `b.yaml` + `b.pgm` (ROS map_server,
//! written by [`ros::save_map`]) and `truth.json`:
//!
//! ```json
//! { "case": "e5-0.05/E5_01-E5_02", "family": "e5-0.05", "source": "e5",
//!   "expect": "merge", "resolution": 0.05,
//!   "maps": [{"name": "a", "file": "a.yaml"}, {"name": "b", "file": "b.yaml"}],
//!   "relative": [{"x": 0, "y": 0, "theta": 0}, {"x": .., "y": .., "theta": ..}],
//!   "note": "how the case was made" }
//! ```
//!
//! `relative[1]` is the pose of b's frame in a's (`p_a = R(θ)·p_b + (x, y)`, metres, radians);
//! for `"expect": "decline"` it is `null`. `source` is `carpin`, `e5` or `mixed`. `OUT/index.json`
//! lists the case directories of the build with family, source, expect and, for the merge
//! cases, ψ and ω of the merge's objective at the truth and at the truth turned by 90°
//! ([`IndexEntry`]); `OUT/e5-pairs.json` and `OUT/e5-pairs.md` record how every annotated E5
//! pair was refined and why it was kept or rejected ([`E5Pair`]). Every file goes through the
//! atomic writers ([`ros::save_map`], [`write_bytes`]).
//!
//! # Families
//!
//! Every move is a rotation drawn uniformly over the full circle about the centre of the moved
//! map's known cells and a shift of up to ±3 m in x and y, from a ChaCha8 generator seeded by
//! `--seed` and the family's name (so a family does not change when others are left out);
//! [`moved_view`] pads, moves and crops, so no known cell is lost.
//!
//! - `carpin-0.1`: the runs `robot0` … `robot3` (0.1 m), every pair a < b and every run against
//!   itself (10 cases), b moved; truth = alignment(a)⁻¹ ∘ alignment(b) ∘ move, the runs'
//!   measured alignment being [`crate::search::cases::real_alignment`] ([`real_case`] builds them).
//! - `carpin-0.2`: the same from the runs downsampled to 0.2 m ([`BeliefGrid::resampled`]),
//!   then moved.
//! - `e5-0.05`, `e5-0.1`, `e5-0.2`: the E5 pairs of `pairs_annotated.json` that survive the
//!   refinement below (`refine_e5_pairs`); both maps cropped to their known cells (the
//!   frames are unchanged), b moved by one move per pair shared by the three resolutions, so
//!   the three families have the same truth; the coarser ones are the maps downsampled.
//! - `decline-crops`: two crops of one map cut with a gap of [`CROP_GAP_M`] between them
//!   across the longer side of its known cells, the second moved: the carpin runs and
//!   [`E5_DECLINE_MAPS`] at 0.1 m.
//! - `decline-buildings`: a carpin run against an E5 map downsampled to 0.1 m, moved.
//! - `decline-corridor`: a corridor-only window of E5_01 ([`E5_CORRIDOR`]) against a corridor
//!   window of a carpin run ([`CARPIN_CORRIDOR`]), at 0.1 m.
//! - `decline-mirror`: a map against its own mirror image (columns reversed), mirrored then
//!   moved: the carpin runs and [`E5_DECLINE_MAPS`], each at 0.1 and 0.2 m. A near-symmetric
//!   map may genuinely fit its mirror; the evaluator decides.
//!
//! # Refining the E5 annotations
//!
//! The annotated poses come from hand-clicked keypoints and are rough (up to ~1 m and ~1°).
//! Candidates are the pairs with at least [`MIN_ASSOCIATIONS`] associations and a keypoint RMS
//! of at most [`MAX_KEYPOINT_RMS_M`]. Each candidate's pose is refined within ±[`REFINE_M`] of
//! where the annotation puts b's known centre and ±[`REFINE_DEGREES`] about it, by two
//! independent criteria:
//!
//! 1. **ψ**: minimising the merge's own objective ([`MergeOptions::objective`] of the maps
//!    cropped and despeckled as the merge prepares them, [`MergeOptions::prepared_pair`]);
//! 2. **chamfer**: maximising the fraction of b's occupied cells that land within one cell of
//!    an occupied cell of a (a Euclidean [`DistanceMap`] of a's occupied cells).
//!
//! Each runs a grid search on the maps downsampled to [`COARSE_RESOLUTION`] (steps of 0.2 m and
//! 0.5°) and then a compass search at 0.05 m (steps from 0.1 m and 0.25° halved down to
//! 1.25 cm and 0.03°). A pair is kept when the two poses agree — b's known centre lands within
//! [`AGREE_M`] and the rotations are within [`AGREE_DEGREES`] — neither pose ends on the edge of
//! the search window, and the ψ pose overlaps enough: the cells known in both maps are at least
//! [`MIN_OVERLAP`] of the smaller map's known cells. The truth is the ψ pose.

use crate::geometry::Pose2;
use crate::grid::{BeliefGrid, CellClass, ros};
use crate::io::{OutputError, write_bytes};
use crate::merge::MergeOptions;
use crate::metric::distance::{DistanceKind, DistanceMap};
use crate::metric::{FastPsi, MetricError, Objective};
use crate::search::cases::{known_centre, moved_view, real_case, rotation_about};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;
use thiserror::Error;

/// Every family, in the order they are built.
pub const FAMILIES: [&str; 9] = [
    "carpin-0.1",
    "carpin-0.2",
    "e5-0.05",
    "e5-0.1",
    "e5-0.2",
    "decline-crops",
    "decline-buildings",
    "decline-corridor",
    "decline-mirror",
];

/// An E5 pair is a candidate only with at least this many keypoint associations …
pub const MIN_ASSOCIATIONS: usize = 8;
/// … and a keypoint RMS of at most this, metres.
pub const MAX_KEYPOINT_RMS_M: f64 = 1.5;
/// The refinement searches within this many metres of where the annotation puts b's centre …
pub const REFINE_M: f64 = 1.5;
/// … and this many degrees of its rotation.
pub const REFINE_DEGREES: f64 = 3.0;
/// The cell size of the refinement's grid search, metres.
pub const COARSE_RESOLUTION: f64 = 0.2;
/// The step of the refinement's grid search, metres …
pub const GRID_STEP_M: f64 = 0.2;
/// … and degrees.
pub const GRID_STEP_DEG: f64 = 0.5;
/// The two refined poses agree when b's known centre lands within this many metres …
pub const AGREE_M: f64 = 0.3;
/// … and their rotations are within this many degrees.
pub const AGREE_DEGREES: f64 = 1.0;
/// A kept pair shares at least this fraction of the smaller map's known cells at its truth.
pub const MIN_OVERLAP: f64 = 0.10;
/// The gap between the two crops of a `decline-crops` case, metres.
pub const CROP_GAP_M: f64 = 3.0;
/// The largest shift of a random move, metres (each of x and y).
pub const MAX_SHIFT_M: f64 = 3.0;
/// The E5 maps of `decline-crops`, `decline-buildings` and `decline-mirror`.
pub const E5_DECLINE_MAPS: [&str; 4] = ["E5_01", "E5_05", "E5_09", "E5_13"];
/// The corridor window of E5_01, metres in its frame `[x0, y0, x1, y1]`: the corridor running
/// south from the west end of the main hall, below the junction (6 m × 16.5 m, corridor only).
pub const E5_CORRIDOR: [f64; 4] = [12.5, 18.0, 18.5, 34.5];
/// The corridor windows of carpin runs, metres `[x0, y0, x1, y1]` in the run's frame: the long
/// east–west corridor in the north-west (in `robot0` 18 m × 2.7 m, with a few wall stubs of
/// the rooms below it; `robot2` saw 13 m of it, about 1 m further south).
pub const CARPIN_CORRIDOR: [(usize, [f64; 4]); 2] =
    [(0, [5.0, 18.8, 23.0, 21.5]), (2, [11.0, 17.8, 24.0, 20.8])];

/// Errors building or reading the development set; each names the file (and key) at fault.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum DevsetError {
    /// A map file is missing or bad.
    #[error(transparent)]
    Map(#[from] ros::RosMapError),
    /// A case's `truth.json` or maps could not be read.
    #[error(transparent)]
    Case(#[from] crate::eval::EvalError),
    /// An output could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// A file could not be read.
    #[error("cannot read {}: {source}", .file.display())]
    Read {
        /// The file.
        file: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A JSON file is not what was expected.
    #[error("{}: {source}", .file.display())]
    Json {
        /// The file.
        file: PathBuf,
        /// What the parser said (with the key, line and column).
        source: serde_json::Error,
    },
    /// A key of a JSON file is missing or has the wrong type.
    #[error("{}: key `{key}`: expected {expected}", .file.display())]
    Key {
        /// The file.
        file: PathBuf,
        /// The key.
        key: String,
        /// What its value should be.
        expected: &'static str,
    },
    /// A family name that is not one of [`FAMILIES`].
    #[error("unknown family `{0}` (expected some of {families})", families = FAMILIES.join(","))]
    UnknownFamily(String),
    /// Two maps of a case cannot be compared.
    #[error("case {case}: {source}")]
    Metric {
        /// The case.
        case: String,
        /// Why.
        source: MetricError,
    },
    /// A map holds nothing where a case needs something (a crop or window without known cells).
    #[error("{}: {message}", .file.display())]
    Empty {
        /// The map's file.
        file: PathBuf,
        /// What is empty.
        message: String,
    },
}

/// Whether a case's maps should be merged or the merge should decline them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Expect {
    /// The maps overlap; `relative[1]` is the truth.
    Merge,
    /// The maps do not show one place (or show it mirrored): no pose is right.
    Decline,
}

/// Where a case's maps come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// The carpin runs.
    Carpin,
    /// The Halmstad E5 maps.
    E5,
    /// One map of each.
    Mixed,
}

/// One case of the set: two maps and, for [`Expect::Merge`], the pose of b's frame in a's.
#[derive(Debug, Clone, PartialEq)]
pub struct DevCase {
    /// The family (a directory of the output).
    pub family: String,
    /// The case's directory name inside its family.
    pub name: String,
    /// Where the maps come from.
    pub source: Source,
    /// Merge or decline.
    pub expect: Expect,
    /// Map a, the reference frame.
    pub a: BeliefGrid,
    /// Map b.
    pub b: BeliefGrid,
    /// The pose of b's frame in a's (`None` for a decline case).
    pub truth: Option<Pose2>,
    /// How the case was made.
    pub note: String,
}

impl DevCase {
    /// `family/name`, the case's id in `truth.json` and `index.json`.
    pub fn id(&self) -> String {
        format!("{}/{}", self.family, self.name)
    }
}

/// What to build.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DevsetOptions {
    /// Seed of the random moves (default 0).
    pub seed: u64,
    /// The families to build, names of [`FAMILIES`] (empty: all).
    pub families: Vec<String>,
}

/// One line of `index.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IndexEntry {
    /// The case's directory relative to the output, `family/name`.
    pub dir: String,
    /// Its family.
    pub family: String,
    /// Its source.
    pub source: Source,
    /// Merge or decline.
    pub expect: Expect,
    /// For merge cases, ψ, ω and overlap of the merge's objective at the truth.
    pub at_truth: Option<Check>,
    /// The same with b turned by 90° about its known centre from the truth (a wrong pose).
    pub at_truth_turned: Option<Check>,
}

/// ψ, ω and overlap (cells) of the merge's objective at a pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Check {
    /// ψ, cells (lower is better).
    pub psi: f64,
    /// ω, agreement over the shared known cells (higher is better).
    pub omega: f64,
    /// Cells known in both maps.
    pub overlap: usize,
}

/// How one annotated E5 pair was refined, and whether it was kept.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct E5Pair {
    /// Map a's name (`E5_01`).
    pub a: String,
    /// Map b's name.
    pub b: String,
    /// Keypoint associations of the annotation.
    pub associations: usize,
    /// RMS of the annotation's keypoint fit, metres.
    pub keypoint_rms_m: f64,
    /// The annotated pose of b in a.
    pub annotated: Pose2,
    /// The pose refined by criterion 1 (ψ); `None` for pairs that are not candidates.
    pub psi_pose: Option<Pose2>,
    /// The pose refined by criterion 2 (chamfer).
    pub chamfer_pose: Option<Pose2>,
    /// How far apart the two poses put b's known centre, metres.
    pub disagreement_m: Option<f64>,
    /// How far apart their rotations are, degrees.
    pub disagreement_deg: Option<f64>,
    /// How far the ψ pose moved b's known centre from the annotation, metres.
    pub moved_m: Option<f64>,
    /// Cells known in both maps at the ψ pose, as a fraction of the smaller map's known cells.
    pub overlap: Option<f64>,
    /// ω at the ψ pose.
    pub omega: Option<f64>,
    /// The chamfer score at the chamfer pose.
    pub chamfer: Option<f64>,
    /// Whether the pair is in the e5 families.
    pub kept: bool,
    /// Why it was kept or rejected.
    pub reason: String,
}

/// What a build produced.
#[derive(Debug, Clone, PartialEq)]
pub struct DevsetSummary {
    /// The families built and their case counts, in build order.
    pub families: Vec<(String, usize)>,
    /// Every case written.
    pub index: Vec<IndexEntry>,
    /// Every annotated E5 pair (empty when no e5 family was built).
    pub e5_pairs: Vec<E5Pair>,
    /// Wall time, seconds.
    pub seconds: f64,
}

/// Builds the families of `options` from `data` (holding `carpin/robot0.yaml` … and
/// `halmstad-e5/`) into `out`: one directory per case, `index.json`, and with an e5 family
/// `e5-pairs.json` and `e5-pairs.md`. See the module docs.
pub fn build(
    data: &Path,
    out: &Path,
    options: &DevsetOptions,
) -> Result<DevsetSummary, DevsetError> {
    let start = Instant::now();
    for f in &options.families {
        if !FAMILIES.contains(&f.as_str()) {
            return Err(DevsetError::UnknownFamily(f.clone()));
        }
    }
    let wanted = |f: &str| options.families.is_empty() || options.families.iter().any(|g| g == f);
    let mut src = Sources::new(data);
    let mut summary = DevsetSummary {
        families: Vec::new(),
        index: Vec::new(),
        e5_pairs: Vec::new(),
        seconds: 0.0,
    };
    let e5_wanted = FAMILIES[2..5].iter().any(|f| wanted(f));
    let mut e5_cases = Vec::new();
    if e5_wanted {
        summary.e5_pairs = refine_e5_pairs(&mut src)?;
        let resolutions: Vec<(&str, f64)> = [("e5-0.05", 0.05), ("e5-0.1", 0.1), ("e5-0.2", 0.2)]
            .into_iter()
            .filter(|(f, _)| wanted(f))
            .collect();
        e5_cases = e5_families(&mut src, &summary.e5_pairs, options.seed, &resolutions)?;
    }
    create_dir(out)?;
    for family in FAMILIES.into_iter().filter(|f| wanted(f)) {
        let mut rng = family_rng(options.seed, family);
        let cases = match family {
            "carpin-0.1" => carpin_family(&mut src, family, 0.1, &mut rng)?,
            "carpin-0.2" => carpin_family(&mut src, family, 0.2, &mut rng)?,
            "decline-crops" => decline_crops(&mut src, &mut rng)?,
            "decline-buildings" => decline_buildings(&mut src, &mut rng)?,
            "decline-corridor" => decline_corridor(&mut src, &mut rng)?,
            "decline-mirror" => decline_mirror(&mut src, &mut rng)?,
            _ => e5_cases
                .iter()
                .filter(|c| c.family == family)
                .cloned()
                .collect(),
        };
        let entries: Vec<IndexEntry> = cases
            .par_iter()
            .map(|case| -> Result<IndexEntry, DevsetError> {
                write_case(case, out)?;
                index_entry(case)
            })
            .collect::<Result<_, _>>()?;
        summary.families.push((family.to_string(), entries.len()));
        summary.index.extend(entries);
    }
    let counts: serde_json::Map<String, serde_json::Value> = summary
        .families
        .iter()
        .map(|(f, n)| (f.clone(), (*n).into()))
        .collect();
    write_json(
        &out.join("index.json"),
        &serde_json::json!({
            "seed": options.seed,
            "families": counts,
            "cases": summary.index,
        }),
    )?;
    if e5_wanted {
        write_json(
            &out.join("e5-pairs.json"),
            &serde_json::json!({
                "criteria": {
                    "candidates": format!("associations >= {MIN_ASSOCIATIONS}, keypoint RMS <= {MAX_KEYPOINT_RMS_M} m"),
                    "window": format!("±{REFINE_M} m, ±{REFINE_DEGREES}° about b's known centre"),
                    "psi": "minimum of MergeOptions::default().objective on the prepared pair",
                    "chamfer": "maximum fraction of b's occupied cells within one cell of a's",
                    "agreement": format!("b's centre within {AGREE_M} m, rotations within {AGREE_DEGREES}°"),
                    "overlap": format!(">= {MIN_OVERLAP} of the smaller map's known cells at the ψ pose"),
                },
                "pairs": summary.e5_pairs,
            }),
        )?;
        write_text(&out.join("e5-pairs.md"), &e5_table(&summary.e5_pairs))?;
    }
    summary.seconds = start.elapsed().as_secs_f64();
    Ok(summary)
}

/// Writes `case` to `out/<family>/<name>/` (`a.yaml`, `b.yaml` with their images, and
/// `truth.json`); returns the directory.
pub fn write_case(case: &DevCase, out: &Path) -> Result<PathBuf, DevsetError> {
    let dir = out.join(&case.family).join(&case.name);
    create_dir(&dir)?;
    ros::save_map(&case.a, &dir.join("a.yaml"))?;
    ros::save_map(&case.b, &dir.join("b.yaml"))?;
    let pose = |p: &Pose2| serde_json::json!({"x": p.x, "y": p.y, "theta": p.theta});
    let v = serde_json::json!({
        "case": case.id(),
        "family": case.family,
        "source": case.source,
        "expect": case.expect,
        "resolution": case.a.resolution(),
        "maps": [{"name": "a", "file": "a.yaml"}, {"name": "b", "file": "b.yaml"}],
        "relative": [pose(&Pose2::IDENTITY), case.truth.as_ref().map(pose)],
        "note": case.note,
    });
    write_json(&dir.join("truth.json"), &v)?;
    Ok(dir)
}

/// Reads a case directory written by [`write_case`]: the maps and their poses as every
/// `truth.json` is read ([`crate::eval::load_case`]), then the development set's own keys.
pub fn read_case(dir: &Path) -> Result<DevCase, DevsetError> {
    let file = dir.join("truth.json");
    let mut read = crate::eval::load_case(dir, "")?;
    let v: serde_json::Value = std::fs::read_to_string(&file)
        .ok()
        .and_then(|text| serde_json::from_str(&text).ok())
        .unwrap_or_default();
    let key = |k: &str, expected: &'static str| DevsetError::Key {
        file: file.clone(),
        key: k.to_string(),
        expected,
    };
    let string = |k: &str| {
        v[k].as_str()
            .map(str::to_string)
            .ok_or_else(|| key(k, "a string"))
    };
    let source: Source = serde_json::from_value(v["source"].clone())
        .map_err(|_| key("source", "\"carpin\", \"e5\" or \"mixed\""))?;
    let expect: Expect = serde_json::from_value(v["expect"].clone())
        .map_err(|_| key("expect", "\"merge\" or \"decline\""))?;
    let (family, id) = (string("family")?, string("case")?);
    let name = id
        .strip_prefix(&format!("{family}/"))
        .ok_or_else(|| key("case", "\"<family>/<name>\""))?
        .to_string();
    let note = string("note")?;
    if read.maps.len() != 2 {
        return Err(key("maps", "two maps"));
    }
    let truth = match (read.truth[1], expect) {
        (None, Expect::Decline) => None,
        (Some(t), Expect::Merge) => Some(t),
        (None, Expect::Merge) => return Err(key("relative[1]", "{x, y, theta} for a merge case")),
        (Some(_), Expect::Decline) => return Err(key("relative[1]", "null for a decline case")),
    };
    let b = read.maps.pop().expect("two maps");
    let a = read.maps.pop().expect("two maps");
    Ok(DevCase {
        family,
        name,
        source,
        expect,
        a,
        b,
        truth,
        note,
    })
}

/// The merge's objective at the truth and at the truth turned by 90° about b's known centre
/// (`None` for a decline case).
pub fn truth_checks(case: &DevCase) -> Result<Option<(Check, Check)>, DevsetError> {
    let Some(truth) = case.truth else {
        return Ok(None);
    };
    let (_, b, fast) = MergeOptions::default()
        .prepared_pair(&case.a, &case.b)
        .map_err(|source| DevsetError::Metric {
            case: case.id(),
            source,
        })?;
    let turned = truth.compose(&rotation_about(
        known_centre(&b),
        std::f64::consts::FRAC_PI_2,
        [0.0, 0.0],
    ));
    let check = |p: &Pose2| {
        let e = fast.evaluate(p);
        Check {
            psi: e.psi,
            omega: e.omega,
            overlap: e.overlap,
        }
    };
    Ok(Some((check(&truth), check(&turned))))
}

fn index_entry(case: &DevCase) -> Result<IndexEntry, DevsetError> {
    let checks = truth_checks(case)?;
    Ok(IndexEntry {
        dir: case.id(),
        family: case.family.clone(),
        source: case.source,
        expect: case.expect,
        at_truth: checks.map(|c| c.0),
        at_truth_turned: checks.map(|c| c.1),
    })
}

fn create_dir(dir: &Path) -> Result<(), DevsetError> {
    Ok(crate::io::create_dir(dir)?)
}

fn write_text(path: &Path, text: &str) -> Result<(), DevsetError> {
    Ok(write_bytes(path, text.as_bytes())?)
}

fn write_json(path: &Path, v: &serde_json::Value) -> Result<(), DevsetError> {
    let mut text = serde_json::to_string_pretty(v).unwrap_or_default();
    text.push('\n');
    write_text(path, &text)
}

/// The generator of a family's moves: ChaCha8 seeded by `seed` mixed with the family's name
/// (FNV-1a), so a family's cases do not depend on which other families are built.
fn family_rng(seed: u64, family: &str) -> ChaCha8Rng {
    let h = family.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    });
    ChaCha8Rng::seed_from_u64(seed ^ h)
}

/// A random rotation (full circle) and shift (±[`MAX_SHIFT_M`] each axis).
fn random_move(rng: &mut ChaCha8Rng) -> (f64, [f64; 2]) {
    let theta = rng.random_range(0.0..std::f64::consts::TAU);
    let shift = [
        rng.random_range(-MAX_SHIFT_M..MAX_SHIFT_M),
        rng.random_range(-MAX_SHIFT_M..MAX_SHIFT_M),
    ];
    (theta, shift)
}

/// `grid` moved by a random move about its known centre: the moved view and its pose in
/// `grid`'s frame, with a note.
fn moved(grid: &BeliefGrid, rng: &mut ChaCha8Rng) -> (BeliefGrid, Pose2, String) {
    let (theta, shift) = random_move(rng);
    let pose = rotation_about(known_centre(grid), theta, shift);
    let note = move_note(theta, shift);
    (moved_view(grid, &pose), pose, note)
}

fn move_note(theta: f64, shift: [f64; 2]) -> String {
    format!(
        "moved by {:.1}° about its known centre and ({:.2}, {:.2}) m",
        theta.to_degrees(),
        shift[0],
        shift[1]
    )
}

/// `grid` mirrored: columns reversed, same origin and size.
fn mirrored(grid: &BeliefGrid) -> BeliefGrid {
    let w = grid.width();
    let cells: Vec<i16> = grid
        .cells()
        .chunks(w)
        .flat_map(|row| row.iter().rev().copied())
        .collect();
    BeliefGrid::from_cells(w, grid.height(), grid.resolution(), grid.origin(), cells)
        .expect("a mirrored valid grid is valid")
}

/// The maps, loaded once each.
struct Sources {
    data: PathBuf,
    carpin: Option<Vec<BeliefGrid>>,
    e5: HashMap<String, BeliefGrid>,
}

impl Sources {
    fn new(data: &Path) -> Sources {
        Sources {
            data: data.to_path_buf(),
            carpin: None,
            e5: HashMap::new(),
        }
    }

    fn carpin_file(&self, k: usize) -> PathBuf {
        self.data.join(format!("carpin/robot{k}.yaml"))
    }

    fn e5_file(&self, name: &str) -> PathBuf {
        self.data.join("halmstad-e5").join(format!("{name}.yaml"))
    }

    /// The four carpin runs at 0.1 m, as stored.
    fn carpin(&mut self) -> Result<&[BeliefGrid], DevsetError> {
        if self.carpin.is_none() {
            let runs = (0..4)
                .map(|k| ros::load_map(&self.carpin_file(k)))
                .collect::<Result<Vec<_>, _>>()?;
            self.carpin = Some(runs);
        }
        Ok(self.carpin.as_deref().expect("loaded"))
    }

    /// E5 map `name` (e.g. `E5_01`) at 0.05 m, cropped to its known cells (same frame).
    fn e5(&mut self, name: &str) -> Result<&BeliefGrid, DevsetError> {
        if !self.e5.contains_key(name) {
            let file = self.e5_file(name);
            let map = ros::load_map(&file)?
                .crop_to_known(0)
                .ok_or_else(|| DevsetError::Empty {
                    file,
                    message: "no known cell".into(),
                })?;
            self.e5.insert(name.to_string(), map);
        }
        Ok(&self.e5[name])
    }
}

fn carpin_family(
    src: &mut Sources,
    family: &str,
    resolution: f64,
    rng: &mut ChaCha8Rng,
) -> Result<Vec<DevCase>, DevsetError> {
    let runs: Vec<BeliefGrid> = src
        .carpin()?
        .iter()
        .map(|r| r.resampled(resolution))
        .collect();
    let mut out = Vec::new();
    for a in 0..4 {
        for b in a..4 {
            let (theta, shift) = random_move(rng);
            let case = real_case(&runs, a, b, theta, shift);
            out.push(DevCase {
                family: family.to_string(),
                name: format!("robot{a}-robot{b}"),
                source: Source::Carpin,
                expect: Expect::Merge,
                a: case.m1,
                b: case.m2,
                truth: Some(case.truth),
                note: format!(
                    "carpin robot{a} against robot{b}{}, {}; truth = alignment(robot{a})⁻¹ ∘ \
                     alignment(robot{b}) ∘ move (search::cases::real_alignment)",
                    if resolution == 0.1 {
                        String::new()
                    } else {
                        format!(" (both downsampled to {resolution} m first)")
                    },
                    move_note(theta, shift)
                ),
            });
        }
    }
    Ok(out)
}

#[derive(Deserialize)]
struct Annotations {
    pairs: Vec<Annotation>,
}

#[derive(Deserialize)]
struct Annotation {
    a: String,
    b: String,
    associations: usize,
    pose: Pose2,
    keypoint_rms_m: f64,
}

/// Refines every annotated E5 pair of `halmstad-e5/pairs_annotated.json` (see the module
/// docs) and says which are kept.
fn refine_e5_pairs(src: &mut Sources) -> Result<Vec<E5Pair>, DevsetError> {
    let file = src.data.join("halmstad-e5/pairs_annotated.json");
    let text = std::fs::read_to_string(&file).map_err(|source| DevsetError::Read {
        file: file.clone(),
        source,
    })?;
    let ann: Annotations = serde_json::from_str(&text).map_err(|source| DevsetError::Json {
        file: file.clone(),
        source,
    })?;
    let stem = |f: &str| f.strip_suffix(".yaml").unwrap_or(f).to_string();
    let candidate = |p: &Annotation| {
        p.associations >= MIN_ASSOCIATIONS && p.keypoint_rms_m <= MAX_KEYPOINT_RMS_M
    };
    for p in ann.pairs.iter().filter(|p| candidate(p)) {
        src.e5(&stem(&p.a))?;
        src.e5(&stem(&p.b))?;
    }
    let maps = &src.e5;
    ann.pairs
        .par_iter()
        .map(|p| {
            let (a, b) = (stem(&p.a), stem(&p.b));
            let mut pair = E5Pair {
                a: a.clone(),
                b: b.clone(),
                associations: p.associations,
                keypoint_rms_m: p.keypoint_rms_m,
                annotated: p.pose,
                psi_pose: None,
                chamfer_pose: None,
                disagreement_m: None,
                disagreement_deg: None,
                moved_m: None,
                overlap: None,
                omega: None,
                chamfer: None,
                kept: false,
                reason: String::new(),
            };
            if !candidate(p) {
                pair.reason = format!(
                    "not a candidate: {} associations (need {MIN_ASSOCIATIONS}), keypoint RMS {:.2} m (at most {MAX_KEYPOINT_RMS_M})",
                    p.associations, p.keypoint_rms_m
                );
                return Ok(pair);
            }
            refine_pair(&maps[&a], &maps[&b], &mut pair).map_err(|source| DevsetError::Metric {
                case: format!("{a}-{b}"),
                source,
            })?;
            Ok(pair)
        })
        .collect()
}

/// One scored criterion: the score of a pose, higher is better.
type Score<'a> = Box<dyn Fn(&Pose2) -> f64 + Sync + 'a>;

/// The two criteria at one resolution.
struct Criteria<'a> {
    psi: Score<'a>,
    chamfer: Score<'a>,
}

/// The chamfer score: the fraction of `b`'s occupied cells landing within one cell of an
/// occupied cell of `a`, with `b` at the pose in `a`'s frame.
fn chamfer<'a>(a: &'a BeliefGrid, b: &BeliefGrid) -> Score<'a> {
    let dist = DistanceMap::of_grid(a, CellClass::Occupied, DistanceKind::Euclidean);
    let points: Vec<[f64; 2]> = (0..b.height())
        .flat_map(|j| (0..b.width()).map(move |i| (i, j)))
        .filter(|&(i, j)| b.get(i, j) < 0)
        .map(|(i, j)| b.cell_center(i, j))
        .collect();
    let (o, r) = (a.origin(), a.resolution());
    Box::new(move |pose: &Pose2| {
        let near = points
            .iter()
            .filter(|&&p| {
                let q = pose.apply(p);
                let i = ((q[0] - o[0]) / r).floor() as i64;
                let j = ((q[1] - o[1]) / r).floor() as i64;
                dist.get_extended(i, j) <= 1.0
            })
            .count();
        near as f64 / points.len().max(1) as f64
    })
}

fn criteria<'a>(a: &'a BeliefGrid, b: &'a BeliefGrid, fast: &'a FastPsi) -> Criteria<'a> {
    Criteria {
        psi: Box::new(move |p: &Pose2| -fast.psi_only(p)),
        chamfer: chamfer(a, b),
    }
}

/// An offset from the annotation: b's known centre moved by (dx, dy) metres and b turned by
/// dθ radians about it.
#[derive(Debug, Clone, Copy)]
struct Offset([f64; 3]);

impl Offset {
    fn pose(&self, annotated: &Pose2, centre: [f64; 2]) -> Pose2 {
        let [dx, dy, dt] = self.0;
        Pose2::new(dx, dy, 0.0)
            .compose(annotated)
            .compose(&rotation_about(centre, dt, [0.0, 0.0]))
    }

    /// On the edge of the window: at or beyond the grid search's outermost offsets (1.4 m,
    /// 3°), where the optimum may lie outside.
    fn at_edge(&self) -> bool {
        let [dx, dy, dt] = self.0;
        let edge_m = (REFINE_M / GRID_STEP_M).floor() * GRID_STEP_M - 1e-6;
        let edge_deg = (REFINE_DEGREES / GRID_STEP_DEG).floor() * GRID_STEP_DEG - 1e-6;
        dx.abs() >= edge_m || dy.abs() >= edge_m || dt.to_degrees().abs() >= edge_deg
    }
}

/// Grid search over the window at 0.2 m × 0.5°, then compass search at full resolution.
fn refine_offset(coarse: &Score, fine: &Score, pose: &dyn Fn(&Offset) -> Pose2) -> (Offset, f64) {
    let steps_m = (REFINE_M / GRID_STEP_M).floor() as i32;
    let steps_t = (REFINE_DEGREES / GRID_STEP_DEG).floor() as i32;
    let mut best = (Offset([0.0; 3]), f64::NEG_INFINITY, f64::INFINITY);
    for a in -steps_m..=steps_m {
        for b in -steps_m..=steps_m {
            for t in -steps_t..=steps_t {
                let o = Offset([
                    a as f64 * GRID_STEP_M,
                    b as f64 * GRID_STEP_M,
                    (t as f64 * GRID_STEP_DEG).to_radians(),
                ]);
                let s = coarse(&pose(&o));
                // Ties go to the offset nearest the annotation.
                let d = (a * a + b * b + t * t) as f64;
                if s > best.1 || (s == best.1 && d < best.2) {
                    best = (o, s, d);
                }
            }
        }
    }
    let mut score = fine(&pose(&best.0));
    let step = [0.1, 0.1, 0.25f64.to_radians()];
    let limits = [REFINE_M, REFINE_M, REFINE_DEGREES.to_radians()];
    let at = crate::search::compass::compass(best.0.0, step, 0.0125 - 1e-9, |o| {
        if (0..3).any(|k| o[k].abs() > limits[k] + 1e-9) {
            return Some(false);
        }
        let s = fine(&pose(&Offset(o)));
        let taken = s > score;
        if taken {
            score = s;
        }
        Some(taken)
    });
    (Offset(at), score)
}

pub use crate::real_data::real_data_dir;

/// The annotated pose `annotated` of `b` in `a` refined by both criteria (see the module
/// docs), with the verdict: kept when they agree and the maps overlap enough.
pub fn refine(a: &BeliefGrid, b: &BeliefGrid, annotated: Pose2) -> Result<E5Pair, MetricError> {
    let mut pair = E5Pair {
        a: String::new(),
        b: String::new(),
        associations: 0,
        keypoint_rms_m: 0.0,
        annotated,
        psi_pose: None,
        chamfer_pose: None,
        disagreement_m: None,
        disagreement_deg: None,
        moved_m: None,
        overlap: None,
        omega: None,
        chamfer: None,
        kept: false,
        reason: String::new(),
    };
    refine_pair(a, b, &mut pair)?;
    Ok(pair)
}

/// Refines one candidate pair into `pair` (poses, agreement, overlap, verdict).
fn refine_pair(a: &BeliefGrid, b: &BeliefGrid, pair: &mut E5Pair) -> Result<(), MetricError> {
    let opts = MergeOptions::default();
    let (fa, fb, fast) = opts.prepared_pair(a, b)?;
    let (ca, cb, coarse_fast) = opts.prepared_pair(
        &a.resampled(COARSE_RESOLUTION),
        &b.resampled(COARSE_RESOLUTION),
    )?;
    let fine = criteria(&fa, &fb, &fast);
    let coarse = criteria(&ca, &cb, &coarse_fast);
    let centre = known_centre(&fb);
    let annotated = pair.annotated;
    let pose = |o: &Offset| o.pose(&annotated, centre);
    let (o1, _) = refine_offset(&coarse.psi, &fine.psi, &pose);
    let (o2, s2) = refine_offset(&coarse.chamfer, &fine.chamfer, &pose);
    let (p1, p2) = (pose(&o1), pose(&o2));
    let apart_m = p1.distance_at(&p2, centre);
    let apart_deg = p1.rotation_distance(&p2).to_degrees();
    let e = fast.evaluate(&p1);
    let smaller = fa.counts().known().min(fb.counts().known()).max(1);
    let overlap = e.overlap as f64 / smaller as f64;
    pair.psi_pose = Some(p1.normalized());
    pair.chamfer_pose = Some(p2.normalized());
    pair.disagreement_m = Some(apart_m);
    pair.disagreement_deg = Some(apart_deg);
    pair.moved_m = Some(p1.distance_at(&annotated, centre));
    pair.overlap = Some(overlap);
    pair.omega = Some(e.omega);
    pair.chamfer = Some(s2);
    let mut why = Vec::new();
    if apart_m > AGREE_M || apart_deg > AGREE_DEGREES {
        why.push(format!(
            "criteria disagree by {apart_m:.2} m and {apart_deg:.2}° (at most {AGREE_M} m, {AGREE_DEGREES}°)"
        ));
    }
    if o1.at_edge() || o2.at_edge() {
        why.push("a refined pose is on the edge of the search window".to_string());
    }
    if overlap < MIN_OVERLAP {
        why.push(format!(
            "overlap {:.1} % of the smaller map (at least {:.0} %)",
            overlap * 100.0,
            MIN_OVERLAP * 100.0
        ));
    }
    pair.kept = why.is_empty();
    pair.reason = if pair.kept {
        format!(
            "kept: criteria agree within {apart_m:.2} m and {apart_deg:.2}°, overlap {:.1} %",
            overlap * 100.0
        )
    } else {
        format!("rejected: {}", why.join("; "))
    };
    Ok(())
}

/// The cases of the three e5 families from the kept pairs; one move per pair, shared.
fn e5_families(
    src: &mut Sources,
    pairs: &[E5Pair],
    seed: u64,
    resolutions: &[(&str, f64)],
) -> Result<Vec<DevCase>, DevsetError> {
    let mut rng = family_rng(seed, "e5");
    let mut out = Vec::new();
    for p in pairs.iter().filter(|p| p.kept) {
        let truth = p.psi_pose.expect("a kept pair was refined");
        let a = src.e5(&p.a)?.clone();
        let b = src.e5(&p.b)?;
        let (theta, shift) = random_move(&mut rng);
        let mv = rotation_about(known_centre(b), theta, shift);
        for &(family, res) in resolutions {
            let note = format!(
                "Halmstad E5 {} against {}{}, {}; truth = refined pose (ψ criterion, see \
                 e5-pairs.json; annotated ({:.2}, {:.2}, {:.2}°)) ∘ move",
                p.a,
                p.b,
                if res == 0.05 {
                    String::new()
                } else {
                    format!(" (both downsampled to {res} m)")
                },
                move_note(theta, shift),
                p.annotated.x,
                p.annotated.y,
                p.annotated.theta.to_degrees()
            );
            out.push(DevCase {
                family: family.to_string(),
                name: format!("{}-{}", p.a, p.b),
                source: Source::E5,
                expect: Expect::Merge,
                a: a.resampled(res),
                b: moved_view(&b.resampled(res), &mv),
                truth: Some(truth.compose(&mv).normalized()),
                note,
            });
        }
    }
    Ok(out)
}

/// The carpin runs at 0.1 m and the E5 maps of [`E5_DECLINE_MAPS`] downsampled to 0.1 m, with
/// their names and files.
fn decline_maps(
    src: &mut Sources,
) -> Result<Vec<(String, PathBuf, Source, BeliefGrid)>, DevsetError> {
    let runs = src.carpin()?.to_vec();
    let mut maps: Vec<_> = runs
        .into_iter()
        .enumerate()
        .map(|(k, m)| (format!("robot{k}"), src.carpin_file(k), Source::Carpin, m))
        .collect();
    for name in E5_DECLINE_MAPS {
        let m = src.e5(name)?.resampled(0.1);
        maps.push((name.to_string(), src.e5_file(name), Source::E5, m));
    }
    Ok(maps)
}

fn decline(
    family: &str,
    name: String,
    source: Source,
    a: BeliefGrid,
    b: BeliefGrid,
    note: String,
) -> DevCase {
    DevCase {
        family: family.to_string(),
        name,
        source,
        expect: Expect::Decline,
        a,
        b,
        truth: None,
        note,
    }
}

fn decline_crops(src: &mut Sources, rng: &mut ChaCha8Rng) -> Result<Vec<DevCase>, DevsetError> {
    let mut out = Vec::new();
    for (name, file, source, map) in decline_maps(src)? {
        let empty = |what: &str| DevsetError::Empty {
            file: file.clone(),
            message: format!("{what} of the crops has no known cell"),
        };
        let (i0, j0, i1, j1) = map.known_bounds().ok_or_else(|| empty("either"))?;
        let gap = (CROP_GAP_M / map.resolution()).round() as usize;
        let along_x = i1 - i0 >= j1 - j0;
        let (lo, hi) = if along_x { (i0, i1) } else { (j0, j1) };
        let mid = (lo + hi) / 2;
        let (end1, start2) = (mid - gap / 2, mid + gap - gap / 2);
        let (first, second) = if along_x {
            (
                map.window(i0, j0, end1 - i0, j1 - j0 + 1),
                map.window(start2, j0, i1 + 1 - start2, j1 - j0 + 1),
            )
        } else {
            (
                map.window(i0, j0, i1 - i0 + 1, end1 - j0),
                map.window(i0, start2, i1 - i0 + 1, j1 + 1 - start2),
            )
        };
        let first = first
            .and_then(|g| g.crop_to_known(0))
            .ok_or_else(|| empty("the first"))?;
        let second = second
            .and_then(|g| g.crop_to_known(0))
            .ok_or_else(|| empty("the second"))?;
        let (b, _, how) = moved(&second, rng);
        let side = if along_x {
            "west and east"
        } else {
            "south and north"
        };
        out.push(decline(
            "decline-crops",
            name.clone(),
            source,
            first,
            b,
            format!(
                "{name} at 0.1 m cut into its {side} parts with a {CROP_GAP_M} m gap between \
                 them (cells {lo}..{end1} and {start2}..={hi} along {}); the second {how}",
                if along_x { "x" } else { "y" }
            ),
        ));
    }
    Ok(out)
}

fn decline_buildings(src: &mut Sources, rng: &mut ChaCha8Rng) -> Result<Vec<DevCase>, DevsetError> {
    let runs = src.carpin()?.to_vec();
    let mut out = Vec::new();
    for (k, e5) in E5_DECLINE_MAPS.iter().enumerate() {
        let m = src.e5(e5)?.resampled(0.1);
        let (b, _, how) = moved(&m, rng);
        out.push(decline(
            "decline-buildings",
            format!("robot{k}-{e5}"),
            Source::Mixed,
            runs[k].clone(),
            b,
            format!(
                "carpin robot{k} against Halmstad {e5} downsampled to 0.1 m, {how}: two buildings"
            ),
        ));
    }
    Ok(out)
}

/// The cells of `grid` inside `[x0, y0, x1, y1]` (metres), cropped to the known ones.
fn metric_window(grid: &BeliefGrid, w: [f64; 4], file: &Path) -> Result<BeliefGrid, DevsetError> {
    let (o, r) = (grid.origin(), grid.resolution());
    let index = |v: f64, o: f64, n: usize| (((v - o) / r).round().max(0.0) as usize).min(n);
    let (i0, i1) = (
        index(w[0], o[0], grid.width()),
        index(w[2], o[0], grid.width()),
    );
    let (j0, j1) = (
        index(w[1], o[1], grid.height()),
        index(w[3], o[1], grid.height()),
    );
    grid.window(i0, j0, i1.saturating_sub(i0), j1.saturating_sub(j0))
        .and_then(|g| g.crop_to_known(0))
        .ok_or_else(|| DevsetError::Empty {
            file: file.to_path_buf(),
            message: format!("the window {w:?} m has no known cell"),
        })
}

fn decline_corridor(src: &mut Sources, rng: &mut ChaCha8Rng) -> Result<Vec<DevCase>, DevsetError> {
    let runs = src.carpin()?.to_vec();
    let e5_file = src.e5_file("E5_01");
    let e5 = metric_window(&src.e5("E5_01")?.resampled(0.1), E5_CORRIDOR, &e5_file)?;
    let mut out = Vec::new();
    for (k, window) in CARPIN_CORRIDOR {
        let a = metric_window(&runs[k], window, &src.carpin_file(k))?;
        let (b, _, how) = moved(&e5, rng);
        out.push(decline(
            "decline-corridor",
            format!("robot{k}-E5_01"),
            Source::Mixed,
            a,
            b,
            format!(
                "corridor window {window:?} m of carpin robot{k} against the corridor \
                 window {E5_CORRIDOR:?} m of Halmstad E5_01 downsampled to 0.1 m, {how}"
            ),
        ));
    }
    Ok(out)
}

fn decline_mirror(src: &mut Sources, rng: &mut ChaCha8Rng) -> Result<Vec<DevCase>, DevsetError> {
    let mut out = Vec::new();
    for (name, _, source, map) in decline_maps(src)? {
        for res in [0.1, 0.2] {
            let m = map.resampled(res);
            let (b, _, how) = moved(&mirrored(&m), rng);
            out.push(decline(
                "decline-mirror",
                format!("{name}-{res}"),
                source,
                m,
                b,
                format!("{name} at {res} m against its mirror image (columns reversed), {how}"),
            ));
        }
    }
    Ok(out)
}

/// The table of `e5-pairs.md`.
fn e5_table(pairs: &[E5Pair]) -> String {
    let mut s = String::from(
        "# Annotated Halmstad E5 pairs\n\n\
         Written by `mapmerge devset` (see `src/devset.rs`). Poses are b's frame in a's: x, y \
         metres, θ degrees. ψ pose: minimum of the merge's fast ψ; chamfer pose: most of b's \
         walls within one cell of a's; Δ: where the two put b's known centre, and their \
         rotations; overlap: cells known in both at the ψ pose over the smaller map's known \
         cells.\n\n\
         | a | b | assoc. | RMS m | annotated | ψ pose | chamfer pose | Δ m | Δ° | overlap | ω | kept | reason |\n\
         |---|---|---:|---:|---|---|---|---:|---:|---:|---:|---|---|\n",
    );
    let pose = |p: &Option<Pose2>| {
        p.map(|p| format!("({:.2}, {:.2}, {:.2})", p.x, p.y, p.theta.to_degrees()))
            .unwrap_or_else(|| "—".into())
    };
    let num =
        |v: Option<f64>, d: usize| v.map(|v| format!("{v:.d$}")).unwrap_or_else(|| "—".into());
    for p in pairs {
        s.push_str(&format!(
            "| {} | {} | {} | {:.2} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            p.a,
            p.b,
            p.associations,
            p.keypoint_rms_m,
            pose(&Some(p.annotated)),
            pose(&p.psi_pose),
            pose(&p.chamfer_pose),
            num(p.disagreement_m, 2),
            num(p.disagreement_deg, 2),
            p.overlap
                .map(|o| format!("{:.1} %", o * 100.0))
                .unwrap_or_else(|| "—".into()),
            num(p.omega, 3),
            if p.kept { "yes" } else { "no" },
            p.reason
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn devset_case(expect: Expect) -> DevCase {
        let world = crate::synthetic::rooms(60, 50, 0.1, 5);
        let a = world.window(0, 0, 40, 50).unwrap();
        let b = world.window(20, 0, 40, 50).unwrap();
        DevCase {
            family: "test-family".into(),
            name: "rooms".into(),
            source: Source::Carpin,
            expect,
            a,
            b,
            truth: (expect == Expect::Merge).then(|| Pose2::new(2.0, 0.0, 0.0)),
            note: "two windows of a rooms world".into(),
        }
    }

    #[test]
    fn devset_case_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        for expect in [Expect::Merge, Expect::Decline] {
            let case = devset_case(expect);
            let written = write_case(&case, dir.path()).unwrap();
            assert_eq!(written, dir.path().join("test-family/rooms"));
            let back = read_case(&written).unwrap();
            assert_eq!(back, case);
            let v: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(written.join("truth.json")).unwrap())
                    .unwrap();
            assert_eq!(v["case"], "test-family/rooms");
            assert_eq!(v["resolution"], 0.1);
            assert_eq!(v["relative"][1].is_null(), expect == Expect::Decline);
        }
        // A broken truth names the file and the key.
        let file = dir.path().join("test-family/rooms/truth.json");
        let text = std::fs::read_to_string(&file)
            .unwrap()
            .replace("\"decline\"", "\"maybe\"");
        std::fs::write(&file, text).unwrap();
        let e = read_case(file.parent().unwrap()).unwrap_err().to_string();
        assert!(e.contains("truth.json") && e.contains("`expect`"), "{e}");
    }

    #[test]
    fn devset_mirror_and_unknown_family() {
        let g = crate::synthetic::rooms(30, 20, 0.1, 1);
        let m = mirrored(&g);
        assert_eq!(m.get(0, 2), g.get(29, 2));
        assert_eq!(mirrored(&m), g);
        let dir = tempfile::tempdir().unwrap();
        let options = DevsetOptions {
            families: vec!["nope".into()],
            ..DevsetOptions::default()
        };
        let e = build(dir.path(), dir.path(), &options).unwrap_err();
        assert!(matches!(e, DevsetError::UnknownFamily(_)));
    }

    #[test]
    fn devset_builds_from_real_data() {
        let Some(data) = real_data_dir() else { return };
        let out = tempfile::tempdir().unwrap();
        let options = DevsetOptions {
            seed: 3,
            families: vec!["carpin-0.2".into(), "decline-mirror".into()],
        };
        let summary = build(&data, out.path(), &options).unwrap();
        assert_eq!(
            summary.families,
            vec![
                ("carpin-0.2".to_string(), 10),
                ("decline-mirror".to_string(), 16)
            ]
        );
        let index: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.path().join("index.json")).unwrap())
                .unwrap();
        let cases = index["cases"].as_array().unwrap();
        assert_eq!(cases.len(), 26);
        for entry in cases {
            let dir = out.path().join(entry["dir"].as_str().unwrap());
            let v: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap())
                    .unwrap();
            for key in [
                "case",
                "family",
                "source",
                "expect",
                "resolution",
                "maps",
                "relative",
                "note",
            ] {
                assert!(!v[key].is_null(), "{}: no `{key}`", dir.display());
            }
            let case = read_case(&dir).unwrap();
            assert_eq!(case.id(), entry["dir"].as_str().unwrap());
            assert_eq!(case.a.resolution(), case.b.resolution());
            if case.expect == Expect::Merge {
                let (at, turned) = truth_checks(&case).unwrap().unwrap();
                assert!(
                    at.psi < turned.psi && at.omega > turned.omega && at.omega > 0.8,
                    "{}: at the truth {at:?}, turned {turned:?}",
                    case.id()
                );
            }
        }
    }
}
