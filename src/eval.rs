//! Evaluating the merge on cases with a known answer (`mapmerge eval`): per case the found
//! pose, its error, the decision, the confidence and the time; per family the confusion
//! table of right and wrong matches against accepted and declined, and the median time.
//!
//! A **case** is a folder holding a `truth.json` and the ROS maps it names:
//!
//! ```json
//! { "family": "e5-0.05", "source": "e5", "expect": "merge",
//!   "maps": [{"file": "a.yaml"}, {"file": "b.yaml"}],
//!   "relative": [{"x": 0, "y": 0, "theta": 0}, {"x": 1.2, "y": -0.4, "theta": 2.1}] }
//! ```
//!
//! `relative[k]` is the pose of map k's frame in map 0's frame, or `null` where map k must be
//! declined (it shares nothing with the others). `family`, `source` and `expect` are
//! optional (`mapmerge simulate` writes the same file without them: the family is then the
//! folder's name, every map with a pose is expected to merge). `mapmerge devset` builds the
//! development set in this format.
//!
//! A merged map's match is **right** when its pose is within [`RIGHT_METRES`] (where the
//! map's known centre lands) and [`RIGHT_DEGREES`] of the truth, else **wrong**; a map whose
//! truth is `null` has only wrong matches.

use crate::geometry::Pose2;
use crate::grid::ros;
use crate::grid::{BeliefGrid, ros::RosMapError};
use crate::merge::evidence::Evidence;
use crate::merge::{MergeError, MergeOptions, merge_maps};
use crate::score::PoseError;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// A match is right within this distance of the truth, metres, where the map's known centre
/// lands, or [`RIGHT_FRACTION`] of the map's size if that is more …
pub const RIGHT_METRES: f64 = 0.5;
/// … (the diagonal of its known cells' box: real maps bend, and a truth measured on a
/// 60 m floor is itself uncertain by decimetres) …
pub const RIGHT_FRACTION: f64 = 0.015;
/// … and within this rotation, degrees.
pub const RIGHT_DEGREES: f64 = 2.0;

/// How far from the truth a pose of `map` may be and still be right, metres (see
/// [`RIGHT_METRES`]).
pub fn right_tolerance_m(map: &BeliefGrid) -> f64 {
    let (i0, j0, i1, j1) = map.known_bounds().unwrap_or((0, 0, 0, 0));
    let diagonal = ((i1 - i0 + 1) as f64).hypot((j1 - j0 + 1) as f64) * map.resolution();
    RIGHT_METRES.max(RIGHT_FRACTION * diagonal)
}

/// Why a case cannot be evaluated.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum EvalError {
    /// The truth file is missing or malformed.
    #[error("{file}: {message}")]
    Truth {
        /// The truth file.
        file: PathBuf,
        /// What is wrong (names the key).
        message: String,
    },
    /// A map cannot be read.
    #[error(transparent)]
    Map(#[from] RosMapError),
    /// The merge refused the maps.
    #[error("{dir}: {source}")]
    Merge {
        /// The case.
        dir: PathBuf,
        /// Why.
        source: MergeError,
    },
    /// No case was found under a path.
    #[error("{0}: no truth.json in it or in any folder below it")]
    NoCases(PathBuf),
    /// A case argument is not a folder.
    #[error("{0}: not a folder (expected a case folder holding truth.json, or a folder of them)")]
    NotAFolder(PathBuf),
}

/// One case: maps and the truth.
#[derive(Debug, Clone)]
pub struct EvalCase {
    /// Its folder.
    pub dir: PathBuf,
    /// Its name (the folder's path below the argument it was found from).
    pub name: String,
    /// Its family (rows of the confusion table).
    pub family: String,
    /// Its source (`carpin`, `e5`, `sim`, `mixed`, …).
    pub source: String,
    /// The maps, map 0 first.
    pub maps: Vec<BeliefGrid>,
    /// Per map, its pose in map 0's frame, `None` where it must be declined.
    pub truth: Vec<Option<Pose2>>,
}

/// Reads the case in `dir` (named `name`): its `truth.json` and the maps it names.
pub fn load_case(dir: &Path, name: &str) -> Result<EvalCase, EvalError> {
    load_truth_file(&dir.join("truth.json"), name)
}

/// Reads a truth file (the format of the module docs; its maps relative to its folder) as a
/// case named `name`.
pub fn load_truth_file(file: &Path, name: &str) -> Result<EvalCase, EvalError> {
    let dir = file.parent().unwrap_or(Path::new("."));
    let file = file.to_path_buf();
    let bad = |message: String| EvalError::Truth {
        file: file.clone(),
        message,
    };
    let text = std::fs::read_to_string(&file).map_err(|e| bad(format!("cannot read: {e}")))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad(format!("not JSON: {e}")))?;
    let maps = v["maps"]
        .as_array()
        .ok_or_else(|| bad("key `maps`: expected an array of {\"file\": …}".into()))?;
    let relative = v["relative"]
        .as_array()
        .ok_or_else(|| bad("key `relative`: expected an array of {x, y, theta} or null".into()))?;
    if maps.len() < 2 || relative.len() != maps.len() {
        return Err(bad(format!(
            "expected at least 2 maps and one `relative` entry per map, got {} and {}",
            maps.len(),
            relative.len()
        )));
    }
    let mut grids = Vec::new();
    for (k, m) in maps.iter().enumerate() {
        let f = m["file"]
            .as_str()
            .ok_or_else(|| bad(format!("key `maps[{k}].file`: expected a string")))?;
        grids.push(ros::load_map(&dir.join(f))?);
    }
    let mut truth = Vec::new();
    for (k, r) in relative.iter().enumerate() {
        if r.is_null() {
            truth.push(None);
            continue;
        }
        let num = |key: &str| {
            r[key].as_f64().ok_or_else(|| {
                bad(format!(
                    "key `relative[{k}].{key}`: expected a number (or the entry null)"
                ))
            })
        };
        truth.push(Some(Pose2::new(num("x")?, num("y")?, num("theta")?)));
    }
    if truth[0].is_none() {
        return Err(bad(
            "key `relative[0]`: map 0 is the reference, it needs a pose".into(),
        ));
    }
    let text_of = |key: &str| v[key].as_str().map(str::to_string);
    let folder = dir
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_else(|| name.to_string());
    Ok(EvalCase {
        dir: dir.to_path_buf(),
        name: name.to_string(),
        family: text_of("family").unwrap_or_else(|| folder.clone()),
        source: text_of("source").unwrap_or_else(|| {
            // `mapmerge simulate` names the scenario it ran.
            if v["scenario"].is_string() {
                "sim"
            } else {
                "unknown"
            }
            .to_string()
        }),
        maps: grids,
        truth,
    })
}

/// The case folders at or below `path` (a folder holding `truth.json`, or one with such
/// folders somewhere below it), sorted, each with its name relative to `path`.
pub fn find_cases(path: &Path) -> Result<Vec<(PathBuf, String)>, EvalError> {
    if !path.is_dir() {
        return Err(EvalError::NotAFolder(path.to_path_buf()));
    }
    let mut out = Vec::new();
    let mut stack = vec![path.to_path_buf()];
    while let Some(d) = stack.pop() {
        if d.join("truth.json").is_file() {
            let name = d
                .strip_prefix(path)
                .ok()
                .filter(|p| !p.as_os_str().is_empty())
                .map(|p| p.display().to_string())
                .unwrap_or_else(|| d.display().to_string());
            out.push((d, name));
            continue;
        }
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                stack.push(e.path());
            }
        }
    }
    if out.is_empty() {
        return Err(EvalError::NoCases(path.to_path_buf()));
    }
    out.sort();
    Ok(out)
}

/// What the merge did with one map of a case.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MapResult {
    /// The case.
    pub case: String,
    /// Its family.
    pub family: String,
    /// Its source.
    pub source: String,
    /// The map's index in the case.
    pub map: usize,
    /// The cell size the maps were merged at (map 0's), metres.
    #[serde(default)]
    pub resolution: f64,
    /// The pose found (in map 0's frame).
    pub found: Pose2,
    /// The truth, if the map can be merged.
    pub truth: Option<Pose2>,
    /// Error where the map's known centre lands, metres (`None` without a truth).
    pub error_m: Option<f64>,
    /// Rotation error, degrees.
    pub error_deg: Option<f64>,
    /// Whether the found pose is right (see the module docs).
    pub right: bool,
    /// Whether the merge accepted the map.
    pub accepted: bool,
    /// The merge's confidence in it.
    pub confidence: f64,
    /// The merge's reason.
    pub reason: String,
    /// The evidence of the match that decided (for 2-map cases the one match).
    pub evidence: Option<Evidence>,
    /// The confidence model's features of that evidence ([`Evidence::features`], named by
    /// [`crate::merge::evidence::FEATURES`]).
    pub features: Option<[f64; 6]>,
    /// Wall time of the case's merge, seconds.
    pub seconds: f64,
}

/// Merges the case's maps with `options` and scores every map but map 0.
pub fn evaluate(case: &EvalCase, options: &MergeOptions) -> Result<Vec<MapResult>, EvalError> {
    let outcome = merge_maps(&case.maps, options, None).map_err(|source| EvalError::Merge {
        dir: case.dir.clone(),
        source,
    })?;
    let mut out = Vec::new();
    for k in 1..case.maps.len() {
        let m = &outcome.maps[k];
        let truth = case.truth[k];
        let centre = crate::search::cases::known_centre(&case.maps[k]);
        let errors = truth.map(|t| {
            let e = PoseError::at(&m.transform, &t, centre);
            (e.translation_m, e.rotation_deg)
        });
        let tolerance = right_tolerance_m(&case.maps[k]);
        let right = errors.is_some_and(|(d, a)| d <= tolerance && a <= RIGHT_DEGREES);
        // The match that placed or would have placed it: with map 0 for two maps.
        let evidence = outcome.deciding_pair(k).map(|p| p.evidence);
        out.push(MapResult {
            case: case.name.clone(),
            family: case.family.clone(),
            source: case.source.clone(),
            map: k,
            resolution: case.maps[0].resolution(),
            found: m.transform,
            truth,
            error_m: errors.map(|e| e.0),
            error_deg: errors.map(|e| e.1),
            right,
            accepted: m.accepted,
            confidence: m.confidence,
            reason: m.reason.clone(),
            features: evidence.map(|e| e.features()),
            evidence,
            seconds: outcome.seconds,
        });
    }
    Ok(out)
}

/// One family's confusion table and median time.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct FamilySummary {
    /// The family.
    pub family: String,
    /// Right matches accepted.
    pub right_accepted: usize,
    /// Right matches declined.
    pub right_declined: usize,
    /// Wrong matches accepted.
    pub wrong_accepted: usize,
    /// Wrong matches declined.
    pub wrong_declined: usize,
    /// Median merge time of its cases, seconds.
    pub median_seconds: f64,
}

/// The confusion table per family of `results`, families in first-seen order.
pub fn summarise(results: &[MapResult]) -> Vec<FamilySummary> {
    let mut families: Vec<(FamilySummary, Vec<f64>)> = Vec::new();
    for r in results {
        let at = match families.iter().position(|(f, _)| f.family == r.family) {
            Some(i) => i,
            None => {
                families.push((
                    FamilySummary {
                        family: r.family.clone(),
                        ..FamilySummary::default()
                    },
                    Vec::new(),
                ));
                families.len() - 1
            }
        };
        let (f, times) = &mut families[at];
        match (r.right, r.accepted) {
            (true, true) => f.right_accepted += 1,
            (true, false) => f.right_declined += 1,
            (false, true) => f.wrong_accepted += 1,
            (false, false) => f.wrong_declined += 1,
        }
        if r.map == 1 {
            times.push(r.seconds);
        }
    }
    families
        .into_iter()
        .map(|(mut f, t)| {
            f.median_seconds = crate::score::median(&t).unwrap_or(0.0);
            f
        })
        .collect()
}

/// The per-family table as Markdown.
pub fn markdown(summary: &[FamilySummary]) -> String {
    let mut s = String::from(
        "| family | right accepted | right declined | wrong accepted | wrong declined | median time (s) |\n| --- | --- | --- | --- | --- | --- |\n",
    );
    for f in summary {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.2} |\n",
            f.family,
            f.right_accepted,
            f.right_declined,
            f.wrong_accepted,
            f.wrong_declined,
            f.median_seconds
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bad cases name the file and the key; a path that is not a folder, or holds no case,
    /// says so.
    #[test]
    fn bad_cases_name_the_file_and_the_key() {
        let dir = tempfile::tempdir().unwrap();
        let e = find_cases(&dir.path().join("nope"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("nope") && e.contains("not a folder"), "{e}");
        let e = find_cases(dir.path()).unwrap_err().to_string();
        assert!(e.contains("no truth.json"), "{e}");
        let truth = dir.path().join("truth.json");
        std::fs::write(
            &truth,
            r#"{"maps": [{"file": "a.yaml"}], "relative": [null]}"#,
        )
        .unwrap();
        let e = load_case(dir.path(), "x").unwrap_err().to_string();
        assert!(
            e.contains("truth.json") && e.contains("at least 2 maps"),
            "{e}"
        );
        let m = crate::synthetic::rooms(40, 30, 0.1, 1);
        crate::grid::ros::save_map(&m, &dir.path().join("a.yaml")).unwrap();
        std::fs::write(
            &truth,
            r#"{"maps": [{"file": "a.yaml"}, {"file": "a.yaml"}], "relative": [null, {"x": 0, "y": 0, "theta": 0}]}"#,
        )
        .unwrap();
        let e = load_case(dir.path(), "x").unwrap_err().to_string();
        assert!(e.contains("relative[0]"), "{e}");
        std::fs::write(
            &truth,
            r#"{"maps": [{"file": "a.yaml"}, {"file": "a.yaml"}], "relative": [{"x": 0, "y": 0, "theta": 0}, {"x": "far"}]}"#,
        )
        .unwrap();
        let e = load_case(dir.path(), "x").unwrap_err().to_string();
        assert!(e.contains("relative[1].x"), "{e}");
        // A good case evaluates: a map against itself is right and accepted.
        std::fs::write(
            &truth,
            r#"{"maps": [{"file": "a.yaml"}, {"file": "a.yaml"}], "relative": [{"x": 0, "y": 0, "theta": 0}, {"x": 0, "y": 0, "theta": 0}]}"#,
        )
        .unwrap();
        let case = load_case(dir.path(), "x").unwrap();
        let rows = evaluate(&case, &MergeOptions::default()).unwrap();
        assert!(rows[0].right && rows[0].accepted, "{}", rows[0].reason);
        assert_eq!(rows[0].resolution, case.maps[0].resolution());
        let summary = summarise(&rows);
        assert_eq!(summary[0].right_accepted, 1);
        assert!(markdown(&summary).contains("| 1 | 0 | 0 | 0 |"));
    }
}
