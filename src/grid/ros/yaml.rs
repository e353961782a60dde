//! The map YAML: read, checked key by key, before any image is opened.
//!
//! Like `map_server`, [`read_map_yaml`] (and so [`load_map`](super::load_map)) requires
//! every key but `mode`, and refuses keys it does not know. The origin may have two or
//! three numbers; a non-zero yaw is refused (it would need a rotated grid), with an error
//! that says so.

use super::RosMapError;
use serde::Deserialize;
use serde_yaml_ng::Value;
use std::io::ErrorKind;
use std::path::{Path, PathBuf};

/// The keys map_server knows.
const KEYS: [&str; 7] = [
    "image",
    "resolution",
    "origin",
    "negate",
    "occupied_thresh",
    "free_thresh",
    "mode",
];

/// How pixels become beliefs: the YAML's `mode` key (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MapMode {
    /// Three classes by the thresholds (map_server's default).
    #[default]
    Trinary,
    /// The classes of `Trinary`, with beliefs graded by the occupancy probability.
    Scale,
    /// Pixel values are occupancy values 0–100; anything else is unknown.
    Raw,
}

/// A validated map YAML.
#[derive(Debug, Clone, PartialEq)]
pub struct MapYaml {
    /// The image, resolved against the YAML's directory.
    pub image: PathBuf,
    /// Metres per cell.
    pub resolution: f64,
    /// The lower-left corner of the map, metres (the yaw, if given, is 0).
    pub origin: [f64; 2],
    /// Whether white means occupied.
    pub negate: bool,
    /// Occupancy probability above which a cell is occupied.
    pub occupied_thresh: f64,
    /// Occupancy probability below which a cell is free.
    pub free_thresh: f64,
    /// How pixels become beliefs.
    pub mode: MapMode,
}

/// The YAML as written, before validation. Keys that are present but `null` count as missing.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct YamlFile {
    image: Option<String>,
    resolution: Option<f64>,
    origin: Option<Value>,
    negate: Option<Value>,
    occupied_thresh: Option<f64>,
    free_thresh: Option<f64>,
    mode: Option<String>,
}

/// A YAML value on one line (flow style), for error messages.
fn show(v: &Value) -> String {
    let list = |items: Vec<String>| items.join(", ");
    match v {
        Value::Null => "nothing".to_string(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => n.to_string(),
        Value::String(s) => format!("{s:?}"),
        Value::Sequence(s) => format!("[{}]", list(s.iter().map(show).collect())),
        Value::Mapping(m) => format!(
            "{{{}}}",
            list(
                m.iter()
                    .map(|(k, v)| format!("{}: {}", show(k), show(v)))
                    .collect()
            )
        ),
        Value::Tagged(t) => format!("{} {}", t.tag, show(&t.value)),
    }
}

/// Reads and validates a map YAML without loading its image.
pub fn read_map_yaml(yaml: &Path) -> Result<MapYaml, RosMapError> {
    let path = || yaml.to_path_buf();
    let text = std::fs::read_to_string(yaml).map_err(|source| {
        if source.kind() == ErrorKind::NotFound {
            RosMapError::YamlNotFound { path: path() }
        } else {
            RosMapError::YamlRead {
                path: path(),
                source,
            }
        }
    })?;
    let malformed = |reason: String| RosMapError::Malformed {
        path: path(),
        reason,
    };
    // First as a generic value, to name unknown keys precisely; then into the schema.
    let value: Value = serde_yaml_ng::from_str(&text).map_err(|e| malformed(e.to_string()))?;
    let Value::Mapping(map) = &value else {
        return Err(malformed(format!(
            "expected a mapping of keys (image, resolution, origin, …), got {}",
            show(&value)
        )));
    };
    for key in map.keys() {
        if !key.as_str().is_some_and(|k| KEYS.contains(&k)) {
            return Err(RosMapError::UnknownKey {
                path: path(),
                key: key.as_str().map_or_else(|| show(key), str::to_string),
            });
        }
    }
    let raw: YamlFile = serde_yaml_ng::from_str(&text).map_err(|e| malformed(e.to_string()))?;
    let missing = |key, expected| RosMapError::MissingKey {
        path: path(),
        key,
        expected,
    };

    let image = raw
        .image
        .filter(|s| !s.is_empty())
        .ok_or_else(|| missing("image", "the image file name"))?;
    let image = Path::new(&image);
    let image = if image.is_absolute() {
        image.to_path_buf()
    } else {
        yaml.parent().unwrap_or(Path::new("")).join(image)
    };

    let resolution = raw
        .resolution
        .ok_or_else(|| missing("resolution", "metres per cell"))?;
    if !(resolution.is_finite() && resolution > 0.0) {
        return Err(RosMapError::Resolution {
            path: path(),
            value: resolution,
        });
    }

    let origin = raw.origin.ok_or_else(|| missing("origin", "[x, y, yaw]"))?;
    let bad_origin = || RosMapError::Origin {
        path: path(),
        found: show(&origin),
    };
    let numbers: Vec<f64> = match &origin {
        Value::Sequence(s) if (2..=3).contains(&s.len()) => s
            .iter()
            .map(|v| v.as_f64().filter(|x| x.is_finite()))
            .collect::<Option<_>>()
            .ok_or_else(bad_origin)?,
        _ => return Err(bad_origin()),
    };
    if let Some(&yaw) = numbers.get(2)
        && yaw != 0.0
    {
        return Err(RosMapError::Yaw { path: path(), yaw });
    }

    let negate = raw.negate.ok_or_else(|| missing("negate", "0 or 1"))?;
    let negate = match &negate {
        Value::Bool(b) => *b,
        Value::Number(n) if n.as_i64() == Some(0) => false,
        Value::Number(n) if n.as_i64() == Some(1) => true,
        other => {
            return Err(RosMapError::Negate {
                path: path(),
                found: show(other),
            });
        }
    };

    let occupied_thresh = raw
        .occupied_thresh
        .ok_or_else(|| missing("occupied_thresh", "a probability such as 0.65"))?;
    let free_thresh = raw
        .free_thresh
        .ok_or_else(|| missing("free_thresh", "a probability such as 0.196"))?;
    for (key, value) in [
        ("occupied_thresh", occupied_thresh),
        ("free_thresh", free_thresh),
    ] {
        if !(0.0..=1.0).contains(&value) {
            return Err(RosMapError::Threshold {
                path: path(),
                key,
                value,
            });
        }
    }
    if free_thresh >= occupied_thresh {
        return Err(RosMapError::ThresholdOrder {
            path: path(),
            free: free_thresh,
            occupied: occupied_thresh,
        });
    }

    let mode = match raw.mode.as_deref() {
        None | Some("trinary") => MapMode::Trinary,
        Some("scale") => MapMode::Scale,
        Some("raw") => MapMode::Raw,
        Some(other) => {
            return Err(RosMapError::UnknownMode {
                path: path(),
                mode: other.to_string(),
            });
        }
    };

    Ok(MapYaml {
        image,
        resolution,
        origin: [numbers[0], numbers[1]],
        negate,
        occupied_thresh,
        free_thresh,
        mode,
    })
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::*;
    use super::super::{RosMapError, load_map};

    #[test]
    fn missing_yaml() {
        let dir = tempfile::tempdir().unwrap();
        let e = load_map(&dir.path().join("absent.yaml")).unwrap_err();
        assert!(matches!(e, RosMapError::YamlNotFound { .. }), "{e:?}");
        assert_names(&e.to_string(), "absent.yaml");
    }

    #[test]
    fn malformed_yaml() {
        let (e, msg) = err("image: [m.pgm\nresolution: 0.1\n", &small_pgm());
        assert!(matches!(e, RosMapError::Malformed { .. }), "{e:?}");
        assert_names(&msg, "m.yaml");
    }

    #[test]
    fn yaml_that_is_not_a_mapping() {
        for text in ["- 1\n- 2\n", "", "just words\n"] {
            let (e, msg) = err(text, &small_pgm());
            assert!(
                matches!(e, RosMapError::Malformed { .. }),
                "{text:?}: {e:?}"
            );
            assert_names(&msg, "m.yaml");
            assert_names(&msg, "mapping");
        }
    }

    #[test]
    fn value_of_the_wrong_type() {
        let (e, msg) = err_with(&[("resolution", Some("fine"))]);
        assert!(matches!(e, RosMapError::Malformed { .. }), "{e:?}");
        assert_names(&msg, "m.yaml");
        assert_names(&msg, "resolution");
    }

    #[test]
    fn missing_keys() {
        for (key, _) in DEFAULT_KEYS {
            for change in [None, Some("")] {
                let (e, msg) = err_with(&[(key, change)]);
                assert!(
                    matches!(e, RosMapError::MissingKey { key: k, .. } if k == key),
                    "{key}: {e:?}"
                );
                assert_names(&msg, "m.yaml");
                assert_names(&msg, key);
            }
        }
    }

    #[test]
    fn unknown_key() {
        let (e, msg) = err_with(&[("colour", Some("red"))]);
        assert!(
            matches!(&e, RosMapError::UnknownKey { key, .. } if key == "colour"),
            "{e:?}"
        );
        assert_names(&msg, "m.yaml");
        assert_names(&msg, "colour");
    }

    #[test]
    fn unknown_mode() {
        let (e, msg) = err_with(&[("mode", Some("ternary"))]);
        assert!(matches!(e, RosMapError::UnknownMode { .. }), "{e:?}");
        assert_names(&msg, "m.yaml");
        assert_names(&msg, "ternary");
        assert_names(&msg, "trinary, scale or raw");
    }

    #[test]
    fn bad_resolution() {
        for r in ["0", "-0.1", ".nan", ".inf"] {
            let (e, msg) = err_with(&[("resolution", Some(r))]);
            assert!(matches!(e, RosMapError::Resolution { .. }), "{r}: {e:?}");
            assert_names(&msg, "m.yaml");
            assert_names(&msg, "resolution");
        }
    }

    #[test]
    fn bad_origin() {
        for o in [
            "[1.0]",
            "[1, 2, 0, 4]",
            "here",
            "[1, x]",
            "[.nan, 0]",
            "{x: 1, y: 2}",
        ] {
            let (e, msg) = err_with(&[("origin", Some(o))]);
            assert!(matches!(e, RosMapError::Origin { .. }), "{o}: {e:?}");
            assert_names(&msg, "m.yaml");
            assert_names(&msg, "origin");
        }
    }

    #[test]
    fn two_number_origin_is_accepted() {
        let g = load(&yaml_text(&[("origin", Some("[3, -4]"))]), &small_pgm());
        assert_eq!(g.origin(), [3.0, -4.0]);
    }

    #[test]
    fn non_zero_yaw() {
        let (e, msg) = err_with(&[("origin", Some("[0.0, 0.0, 0.5]"))]);
        assert!(matches!(e, RosMapError::Yaw { yaw: 0.5, .. }), "{e:?}");
        assert_names(&msg, "m.yaml");
        assert_names(&msg, "origin");
        assert_names(&msg, "yaw");
    }

    #[test]
    fn bad_negate() {
        for n in ["2", "yes", "0.5"] {
            let (e, msg) = err_with(&[("negate", Some(n))]);
            assert!(matches!(e, RosMapError::Negate { .. }), "{n}: {e:?}");
            assert_names(&msg, "m.yaml");
            assert_names(&msg, "negate");
        }
    }

    #[test]
    fn threshold_outside_unit_interval() {
        for (key, v) in [
            ("occupied_thresh", "1.5"),
            ("free_thresh", "-0.1"),
            ("free_thresh", ".nan"),
        ] {
            let (e, msg) = err_with(&[(key, Some(v))]);
            assert!(
                matches!(e, RosMapError::Threshold { key: k, .. } if k == key),
                "{key} {v}: {e:?}"
            );
            assert_names(&msg, "m.yaml");
            assert_names(&msg, key);
        }
    }

    #[test]
    fn free_threshold_not_below_occupied() {
        for free in ["0.7", "0.65"] {
            let (e, msg) = err_with(&[("free_thresh", Some(free))]);
            assert!(matches!(e, RosMapError::ThresholdOrder { .. }), "{e:?}");
            assert_names(&msg, "m.yaml");
            assert_names(&msg, "free_thresh");
        }
    }

    #[test]
    fn absolute_image_path() {
        let images = tempfile::tempdir().unwrap();
        let image = images.path().join("elsewhere.pgm");
        std::fs::write(&image, small_pgm()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let y = dir.path().join("m.yaml");
        let text = yaml_text(&[("image", Some(&format!("{:?}", image.display().to_string())))]);
        std::fs::write(&y, text).unwrap();
        let g = load_map(&y).unwrap();
        assert_eq!(cells(&g), [0, -255, 255, -255, 255, 0]);
    }
}
